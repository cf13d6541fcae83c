"""Monolithic closed loop (no FMI): the independent check on the co-simulation.

The same physics functions, but the continuous-time loop: the controller acts at every RK4 stage
(not once per communication step with the inputs held), integrated with a fixed step of
``step / reference_substeps``.  The co-simulation converges to this as its step shrinks.
"""
from __future__ import annotations

import time

import numpy as np

from . import physics
from .mission import Mission
from .observers.recorder import Recorder
from .results import Results


class _Loop:
    """The closed loop of all drifters, vectorised, in line-graph order."""

    def __init__(self, mission: Mission):
        w, dm, c = mission.wave, mission.drifter, mission.controller
        self.mission = mission
        self.model = dm.model_id
        n = len(mission.drifters)
        self.has_left = np.ones(n)
        self.has_left[0] = 0.0
        self.has_right = np.ones(n)
        self.has_right[-1] = 0.0
        self.wave = (w.H, w.alpha, w.k, w.omega, w.phi)
        self.gains = (c.A, c.C, c.M)
        self.c = dm.cd_over_m
        self.left = np.maximum(np.arange(n) - 1, 0)  # line ends point at themselves (weight 0)
        self.right = np.minimum(np.arange(n) + 1, n - 1)

    def _neighbours(self, y):
        return y[self.left], y[self.right]

    def signals(self, t, x, z, v_state):
        """Everything a drifter and its controller see at (t, state): v, a, fx, fz, u, w, e."""
        H, alpha, k, omega, phi = self.wave
        fx, fz = physics.flow(x, z, t, *self.wave)
        v = physics.drifter_velocity(self.model, v_state, fx)
        a = (physics.drag_acceleration(v, fx, self.c) if self.model == physics.DRAG
             else np.zeros_like(x))
        (xl, xr), (vl, vr), (al, ar) = self._neighbours(x), self._neighbours(v), self._neighbours(a)
        A, C, M = self.gains
        u, w, e = physics.controller_outputs(
            self.model, A, C, M, H, alpha, k, omega, phi, self.c, t,
            x, z, v, a, fz, xl, vl, al, xr, vr, ar, self.has_left, self.has_right)
        return v, a, fx, fz, u, w, e

    def rhs(self, t, x, z, v_state):
        v, a, fx, fz, u, _, _ = self.signals(t, x, z, v_state)
        dz = fz + u
        held = ((z >= 0.0) & (dz > 0.0)) | ((z <= -self.wave[0]) & (dz < 0.0))
        if held.any():  # held in the water column
            dz = np.where(held, 0.0, dz)
        return v, dz, a

    def rk4(self, t, h, x, z, v):
        H = self.wave[0]
        k1 = self.rhs(t, x, z, v)
        k2 = self.rhs(t + h / 2, x + h / 2 * k1[0], np.clip(z + h / 2 * k1[1], -H, 0), v + h / 2 * k1[2])
        k3 = self.rhs(t + h / 2, x + h / 2 * k2[0], np.clip(z + h / 2 * k2[1], -H, 0), v + h / 2 * k2[2])
        k4 = self.rhs(t + h, x + h * k3[0], np.clip(z + h * k3[1], -H, 0), v + h * k3[2])
        return tuple(s + h / 6 * (a + 2 * b + 2 * c + d)
                     for s, a, b, c, d in zip((x, z, v), k1, k2, k3, k4))


def simulate(mission: Mission, progress=None, recorder: Recorder | None = None) -> Results:
    """Integrate the mission's closed loop monolithically; records as the co-simulation does.

    Like ``cosim.simulate``: ``recorder`` is closed however the run ends; a KeyboardInterrupt
    ends the run early with ``interrupted`` set.
    """
    started = time.perf_counter()
    order = np.array(mission.order)
    loop = _Loop(mission)
    sim = mission.simulation
    x = np.array([mission.drifters[i].x for i in order], float)
    z = np.array([mission.drifters[i].z for i in order], float)
    v = np.array([mission.drifters[i].v for i in order], float)
    recorder = recorder or Recorder(mission, "reference")
    h = sim.step / sim.reference_substeps
    H = mission.wave.H
    inverse = np.argsort(order)

    def record(t):
        vv, _, _, _, u, w, e = loop.signals(t, x, z, v)
        recorder.append(t, *(q[inverse] for q in (x, z, vv, u, w, e)))

    error, interrupted = "stopped by an unexpected error", False
    try:
        record(0.0)
        for n in range(sim.n_steps):
            t0 = n * sim.step
            for j in range(sim.reference_substeps):
                x, z, v = loop.rk4(t0 + j * h, h, x, z, v)
                z = np.clip(z, -H, 0.0)
            if (n + 1) % sim.record_every == 0 or n + 1 == sim.n_steps:
                record((n + 1) * sim.step)
            if progress is not None:
                progress(n + 1)
        error = None
    except KeyboardInterrupt:
        error, interrupted = "interrupted (KeyboardInterrupt)", True
    finally:
        recorder.close(error, interrupted)
    return recorder.results(wall_s=time.perf_counter() - started, error=error,
                            interrupted=interrupted)
