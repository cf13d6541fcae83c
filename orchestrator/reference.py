"""Monolithic closed loop (no FMI): the independent check on the co-simulation.

The same physics and the same mission logic (autonomy.DrifterLogic, one per drifter) in one
vectorised loop, with the plant integrated by fixed-step RK4 at ``step / reference_substeps``: the
flow is evaluated along the path at every stage (the co-simulation holds it over the step).  The
logic's decisions (estimator samples, consensus, readiness) are taken at the communication points,
as in the co-simulation.  The commands are either held over the step (``reference_control =
"sampled"``, the default: the digital controller the controller FMU is, so the difference to the
co-simulation is its coupling error alone) or re-evaluated at every stage from the current state
(``"continuous"``: the paper's continuous-time loop, so the difference also holds the sampling of
the controller).
"""
from __future__ import annotations

import math
import time

import numpy as np

from . import autonomy, estimation, physics
from .cosim import mission_over
from .mission import Mission
from .observers.recorder import Recorder
from .results import Results


class _Loop:
    """All drifters' closed loop in line-graph order (index 0 = smallest initial x)."""

    def __init__(self, mission: Mission):
        w, dm = mission.wave, mission.drifter
        self.model, self.c, self.H = dm.model_id, dm.cd_over_m, w.H
        self.wave = (w.H, w.alpha, w.k, w.omega, w.phi)
        n = len(mission.drifters)
        self.n = n
        self.logic = [autonomy.DrifterLogic(autonomy.settings_for(mission, i, n)) for i in range(n)]
        self.left = np.maximum(np.arange(n) - 1, 0)  # line ends point at themselves (weight 0)
        self.right = np.minimum(np.arange(n) + 1, n - 1)
        self.has_left = (np.arange(n) > 0) * 1.0
        self.has_right = (np.arange(n) < n - 1) * 1.0
        self.sampled = mission.simulation.reference_control == "sampled"
        self.held_u = None  # the depth commands of the step (sampled control)
        self.take_snapshot()

    def measure(self, t, x, z, vs):
        """Per drifter: v, a, fz as its sensors see them at (t, state)."""
        fx, fz = physics.flow(x, z, t, *self.wave)
        v = physics.drifter_velocity(self.model, vs, fx)
        a = (physics.drag_acceleration(v, fx, self.c) if self.model == physics.DRAG
             else np.zeros_like(x))
        return v, a, fx, fz

    def commands(self, t, x, z, v, a, fz):
        """(u, w, e) of every drifter, vectorised per phase (what DrifterLogic.command computes)."""
        phase, params, target, s = self.snapshot
        l, r = self.left, self.right
        out = np.zeros((3, self.n))
        rv = phase == autonomy.RENDEZVOUS
        if rv.any():
            alpha, k, omega, phi = params
            out[:, rv] = np.array(physics.controller_outputs(
                self.model, s.A, s.C, s.M, s.H, alpha, k, omega, phi, s.cd_over_m, t,
                x, z, v, a, fz, x[l], v[l], a[l], x[r], v[r], a[r],
                self.has_left, self.has_right))[:, rv]
        keep = (phase == autonomy.ESTIMATE) | (phase == autonomy.CONSENSUS)
        if keep.any():
            held = np.where(np.isnan(target), z, target)
            out[0, keep] = estimation.depth_keeping_command(z, held, fz, s.keep_gain, s.M)[keep]
        out[0, phase == autonomy.SURFACE] = (-fz + s.M)[phase == autonomy.SURFACE]
        stay = (phase == autonomy.DONE) | (phase == autonomy.FAILED)
        out[0, stay] = -fz[stay]
        return out

    def take_snapshot(self):
        """The logic's state that the commands depend on, as arrays (fixed within a step)."""
        phase = np.array([lg.phase for lg in self.logic])
        params = np.array([lg.params if lg.params is not None else (0.0, 0.0, 0.0, 0.0)
                           for lg in self.logic]).T
        target = np.array([np.nan if (t := (lg.estimator.target_depth() if lg.phase == autonomy.ESTIMATE
                                            else lg.z_hold)) is None else t for lg in self.logic])
        self.snapshot = (phase, params, target, self.logic[0].s)

    def rhs(self, t, x, z, vs):
        v, a, fx, fz = self.measure(t, x, z, vs)
        u = self.held_u if self.sampled else self.commands(t, x, z, v, a, fz)[0]
        dz = fz + u
        held = ((z >= 0.0) & (dz > 0.0)) | ((z <= -self.H) & (dz < 0.0))
        if held.any():  # held in the water column
            dz = np.where(held, 0.0, dz)
        return v, dz, a

    def rk4(self, t, h, x, z, v):
        clip = lambda q: np.clip(q, -self.H, 0.0)  # noqa: E731
        k1 = self.rhs(t, x, z, v)
        k2 = self.rhs(t + h / 2, x + h / 2 * k1[0], clip(z + h / 2 * k1[1]), v + h / 2 * k1[2])
        k3 = self.rhs(t + h / 2, x + h / 2 * k2[0], clip(z + h / 2 * k2[1]), v + h / 2 * k2[2])
        k4 = self.rhs(t + h, x + h * k3[0], clip(z + h * k3[1]), v + h * k3[2])
        x, z, v = (s + h / 6 * (a + 2 * b + 2 * c + d)
                   for s, a, b, c, d in zip((x, z, v), k1, k2, k3, k4))
        return x, clip(z), v

    def decide(self, t, h, x, z, v, a, fz):
        """Every drifter's logic takes its samples at t; neighbours' broadcasts are one step old."""
        before = [autonomy.Broadcast(**vars(lg.broadcast)) for lg in self.logic]
        n = self.n
        for i, logic in enumerate(self.logic):
            l, r = max(i - 1, 0), min(i + 1, n - 1)
            logic.advance(t, h, x[i], z[i], v[i], a[i], fz[i], x[l], x[r], before[l], before[r])
        self.take_snapshot()
        if self.sampled:
            self.held_u = self.commands(t, x, z, v, a, fz)[0]


def source(mission: Mission) -> str:
    """How the records and summary name this run: which loop the reference closed."""
    return f"reference, {mission.simulation.reference_control} control"


def simulate(mission: Mission, progress=None, recorder: Recorder | None = None) -> Results:
    """Integrate the mission's closed loop monolithically; records as the co-simulation does.

    Like ``cosim.simulate``: ``recorder`` is closed however the run ends; a KeyboardInterrupt
    ends the run early with ``interrupted`` set.
    """
    started = time.perf_counter()
    order = np.array(mission.order)
    inverse = np.argsort(order)
    loop = _Loop(mission)
    sim = mission.simulation
    x = np.array([mission.drifters[i].x for i in order], float)
    z = np.clip(np.array([mission.drifters[i].z for i in order], float), -mission.wave.H, 0.0)
    vs = np.array([mission.drifters[i].v for i in order], float)
    recorder = recorder or Recorder(mission, source(mission))
    h = sim.step / sim.reference_substeps
    error, interrupted = "stopped by an unexpected error", False
    try:
        error = None
        for n in range(sim.n_steps + 1):
            t = n * sim.step
            v, a, _, fz = loop.measure(t, x, z, vs)
            if n % sim.record_every == 0 or n == sim.n_steps:
                u, w, e = loop.commands(t, x, z, v, a, fz)
                b = [lg.broadcast for lg in loop.logic]
                values = {"x": x, "z": z, "v": v, "u": u, "w": w, "e": e,
                          "phase": np.array([q.phase for q in b], float),
                          **{f"{p}_hat": np.array([getattr(q, f"{p}_hat") if q.has_estimate
                                                   else math.nan for q in b])
                             for p in ("alpha", "k", "omega", "phi")}}
                recorder(t, {k: np.asarray(q)[inverse] for k, q in values.items()})
                why = mission_over(values["phase"])
                if why == "failed":
                    error = "estimation failed at t=%g s: " % t + "; ".join(
                        f"drifter {order[i]}: {lg.failure}" for i, lg in enumerate(loop.logic)
                        if lg.phase == autonomy.FAILED)
                if why:
                    break
            if n == sim.n_steps:
                break
            loop.decide(t, sim.step, x, z, v, a, fz)
            for j in range(sim.reference_substeps):
                x, z, vs = loop.rk4(t + j * h, h, x, z, vs)
            if progress is not None:
                progress(n + 1)
    except KeyboardInterrupt:
        error, interrupted = f"interrupted by the user at t={t:g} s", True
    finally:
        recorder.close(error, interrupted)
    return recorder.results(wall_s=time.perf_counter() - started, error=error,
                            interrupted=interrupted)


from .api import make_callable  # noqa: E402 - orchestrator.reference(...) is api.reference

make_callable(__name__)
