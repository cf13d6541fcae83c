"""Monolithic closed loop (no FMI): the independent check on the co-simulation.

The same physics and the same mission logic (autonomy.DrifterLogic, one per drifter: its phase
dispatch gives each drifter's command) in one loop over arrays, with the plant integrated by fixed-step RK4 at ``step / reference_substeps``: the
flow is evaluated along the path at every stage (the co-simulation holds it over the step).  The
logic's decisions (estimator samples, consensus, readiness) are taken at the communication points,
as in the co-simulation.  The commands are either held over the step (``reference_control =
"sampled"``, the default: the digital controller the controller FMU is, so the difference to the
co-simulation is its coupling error alone) or re-evaluated at every stage from the current state
(``"continuous"``: the paper's continuous-time loop, so the difference also holds the sampling of
the controller).

With ``[link]`` the neighbours' signals go through the same link model as the link FMU
(fmus/model/link.py), one per directed pair with the same stream numbers, so the same messages are
lost, delayed and measured (the range errors are the same draws).

A drifter on a relative law (``[controller] law``, fmus/model/relative.py) gets the signed ranges
to its neighbours at t (exact: ``x_neighbour - x_self``, sent at t; with ``[link]`` the held
messages' ranges) and, once its estimation is over, NaN for every absolute signal (its own x, v,
a and the neighbours', direct or held): a single read of a position would poison its command, so
a finite run shows the law never reads one.
"""
from __future__ import annotations

import math
import operator

import numpy as np


from fmus.model import autonomy, link, relative, sampling, vehicle
from .block_models import mission_ocean, require_models, vehicle_block
from .mission import Mission, MissionError
from .system import controller_settings, link_parameters
from .observers.recorder import Recorder
from .results import Results
from .lockstep import lockstep
from .driver import drive


_BROADCAST_VALUES = operator.attrgetter(*autonomy.BROADCAST)  # a Broadcast's fields, in order
_NOTHING_HEARD = autonomy.Broadcast()  # what a controller holds before a message arrives (read only)


RK4_STABLE = 2.78  #: RK4's stability interval on the negative real axis is [-2.785, 0]


#: per vehicle block, the mission key that sets how fast its speed relaxes to the water's
_RATE_KEYS = {"drifter": "drifter.cd_over_m", "quadratic_drifter": "blocks.vehicle.parameters.cq_over_m"}


def plant(mission: Mission) -> vehicle.Vehicle:
    """The vehicle the mission's vehicle block simulates, with the block's parameters over the
    mission's ``[drifter]`` (as the co-simulation sets them)."""
    dm = mission.drifter
    spec = dict(mission.blocks).get("vehicle")
    p = {"model": dm.model_id, "cd_over_m": dm.cd_over_m,
         "u_max": vehicle.NO_LIMIT if dm.u_max is None else dm.u_max, "tau": dm.tau,
         "pump_rate": dm.pump_rate, "volume": dm.volume, "pump_efficiency": dm.pump_efficiency,
         **({} if spec is None else dict(spec.parameters))}
    return vehicle.from_block(vehicle_block(mission), p, vehicle.Engine(
        p["u_max"], p["tau"], p["pump_rate"], p["volume"], p["pump_efficiency"]))


def check_stable(mission: Mission, vehicle_=None, lag=0.0) -> None:
    """MissionError if the reference's RK4 substep cannot resolve the closed loop's fastest decay
    (the vehicle's speed relaxing to the water's at ``decay_rate(lag)``, lag: the largest
    |v - fx|; the engine's 1/tau): beyond it the reference gives NaN, not an answer."""
    sim = mission.simulation
    plant_ = plant(mission) if vehicle_ is None else vehicle_
    tau = plant_.engine.tau
    h = sim.step / sim.reference_substeps
    for key, rate in ((_RATE_KEYS[vehicle_block(mission)], plant_.decay_rate(lag)),
                      ("drifter.tau", 1.0 / tau if tau > 0.0 else 0.0)):
        if rate * h > RK4_STABLE:
            need = math.ceil(rate * sim.step / RK4_STABLE)
            raise MissionError(
                f"simulation.reference_substeps: {sim.reference_substeps} leaves the reference's "
                f"RK4 unstable ({key} decays at {rate:g} 1/s: rate x substep = {rate * h:.3g} > "
                f"{RK4_STABLE}); use reference_substeps >= {need} (the co-simulation's drifter "
                f"step is exact and needs none)")


class ReferenceStepper:
    """All drifters' closed loop in line-graph order (index 0 = smallest initial x), as the run
    driver's stepper; ``values()`` and ``failures()`` report in mission order."""

    steps_done = 0  # no FMU steps

    def __init__(self, mission: Mission):
        require_models(mission)
        w, sim = mission.wave, mission.simulation
        self.vehicle = plant(mission)
        self.H = w.H
        self.ocean = mission_ocean(mission)  # the water the mission's ocean blocks compute
        self.order = np.array(mission.order)
        self.inverse = np.argsort(self.order)
        n = self.n = len(mission.drifters)
        self.logic = [autonomy.DrifterLogic(controller_settings(mission, pos, i))
                      for pos, i in enumerate(mission.order)]
        self.left = np.maximum(np.arange(n) - 1, 0)  # line ends point at themselves (weight 0)
        self.right = np.minimum(np.arange(n) + 1, n - 1)
        self.sampled = sim.reference_control == "sampled"
        self.substeps, self.h = sim.reference_substeps, sim.step / sim.reference_substeps
        self.held_u = None  # the depth commands of the step (sampled control)
        start = [mission.drifters[i] for i in self.order]
        self.x = np.array([d.x for d in start], float)
        self.z = np.clip(np.array([d.z for d in start], float), -w.H, 0.0)
        self.vs = np.array([d.v for d in start], float)
        # the buoyancy engine (vehicle.Engine): its speed through the water is a state when tau > 0
        self.engine = self.vehicle.engine
        self.uw = np.zeros(n) if self.engine.tau > 0.0 else None
        # the pump model: the set point ramps at the slew rate towards the held command, in
        # closed form within each substep (from us at t0); the energy per drifter [J], volume [m^3]
        self.pumped = self.engine.pumped
        self.us, self.us_t0 = np.zeros(n), 0.0
        self.energy, self.volume = np.zeros(n), np.zeros(n)
        self.t = 0.0
        self.recovered = np.zeros(n, bool)  # taken out of the water (the recovery model)
        _, _, fx0, _ = self.measure(0.0, self.x, self.z, self.vs)  # the lag at release
        check_stable(mission, self.vehicle, float(np.max(np.abs(self.vs - fx0), initial=0.0)))
        self.sensed = None
        # [link]: per line position, the links from its left and right neighbours (None: none)
        self.links = None if mission.link is None else [
            [link.from_parameters(**link_parameters(mission, i, side))
             if 0 <= npos < n else None
             for side, npos in (("left", pos - 1), ("right", pos + 1))]
            for pos, i in enumerate(mission.order)]
        self.held = self.sent = None  # per position and side: the held message, what was sent
        #: sensors.neighbours = "navigated": a neighbour's x, v, a are what its logic last said
        #: (its filter's for now, published at the step before, as the controller FMU's x_nav,
        #: v_nav, a_nav)
        self.navigated = mission.sensors.neighbours == "navigated"
        self._heard_cache = {}  # held message -> the Broadcast it carries

    # -- the run driver's stepper interface --------------------------------------------------
    def setup(self) -> None:
        pass

    def run(self, step: float, n_steps: int, record_every: int, on_record, on_progress=None):
        return lockstep(self, step, n_steps, record_every, on_record, on_progress)

    def sample(self, t: float, check: bool) -> None:
        self.t = t
        self.sensed = self.measure(t, self.x, self.z, self.vs)
        if self.recovered.any():  # out of the water: a recovered drifter reports no motion
            v, a, fx, fz = self.sensed
            self.sensed = (np.where(self.recovered, 0.0, v), np.where(self.recovered, 0.0, a),
                           fx, fz)
        if self.links is not None:
            self.listen(t)

    def values(self) -> dict[str, np.ndarray]:
        v, a, _, fz = self.sensed
        u, w, e = self.commands(self.t, self.x, self.z, v, a, fz)
        b = [lg.broadcast for lg in self.logic]
        values = {"x": self.x, "z": self.z, "v": v, "u": u, "w": w, "e": e,
                  "phase": np.array([q.phase for q in b], float),
                  **{f"{p}_hat": np.array([getattr(q, f"{p}_hat") if q.has_estimate else math.nan
                                           for q in b])
                     for p in ("alpha", "k", "omega", "phi")}}
        if self.pumped:
            values["energy"], values["pumped"] = self.energy, self.volume
        return {k: np.asarray(q)[self.inverse] for k, q in values.items()}

    def advance(self, t: float) -> None:
        v, a, _, fz = self.sensed
        # the recovery model (fmus/model/sampling.recovered), as the vehicle blocks run it: the
        # flag the vehicle reads at t is the controller's of the step before (its decisions of t
        # come after), and a recovered drifter stays where it surfaced
        recover = np.array([lg.recover for lg in self.logic], float)
        self.recovered |= sampling.recovered(recover, self.z)
        self.decide(t, self.h * self.substeps, self.x, self.z, v, a, fz)
        if self.recovered.any():
            kept = self.recovered.copy(), self.x.copy(), self.z.copy(), self.energy.copy(), \
                self.volume.copy()
        else:
            kept = None
        self._integrate(t)
        if kept is not None:
            held, x, z, energy, volume = kept
            self.x, self.z = np.where(held, x, self.x), np.where(held, z, self.z)
            self.vs = np.where(held, 0.0, self.vs)
            self.energy, self.volume = np.where(held, energy, self.energy), \
                np.where(held, volume, self.volume)
            if self.uw is not None:
                self.uw = np.where(held, 0.0, self.uw)
            if self.pumped:
                self.us = np.where(held, 0.0, self.us)

    def _integrate(self, t: float) -> None:
        """The plant over one communication step: RK4 substeps."""
        for j in range(self.substeps):
            if self.pumped:
                self._pump_substep(t + j * self.h)
                continue
            if self.uw is None:
                self.x, self.z, self.vs = self.rk4(t + j * self.h, self.h, self.x, self.z, self.vs)
            else:
                self.x, self.z, self.vs, self.uw = self.rk4(t + j * self.h, self.h, self.x,
                                                            self.z, self.vs, self.uw)

    def _pump_substep(self, t0) -> None:
        """One RK4 substep with the pump model: the lag by RK4, the set point's ramp in closed
        form (the command held), the energy from the volume pushed out at the mean height."""
        self.us_t0 = t0
        z0 = self.z
        if self.uw is None:
            self.x, self.z, self.vs = self.rk4(t0, self.h, self.x, self.z, self.vs)
        else:
            self.x, self.z, self.vs, self.uw = self.rk4(t0, self.h, self.x, self.z, self.vs,
                                                        self.uw)
        u = None
        if not self.sampled:  # continuous control: the command at the end of the substep
            v, a, _, fz = self.measure(t0 + self.h, self.x, self.z, self.vs)
            u = self.commands(t0 + self.h, self.x, self.z, v, a, fz)[0]
        s1 = self.set_point(t0 + self.h, u)
        e = self.engine
        dv = np.maximum(s1 - self.us, 0.0) * (e.volume / e.u_max)
        if e.efficiency > 0.0:
            depth = np.maximum(-0.5 * (z0 + self.z), 0.0)
            self.energy = self.energy + dv * (vehicle.P_ATM + vehicle.RHO_SEA * vehicle.G * depth) \
                / e.efficiency
        self.volume = self.volume + dv
        self.us = s1

    def set_point(self, t, u=None):
        """The pump's set point at t within the current substep (from us at us_t0)."""
        u_c = self.engine.command(self.held_u if u is None else u)
        if self.engine.slew <= 0.0:
            return u_c
        reach = self.engine.slew * (t - self.us_t0)
        return self.us + np.clip(u_c - self.us, -reach, reach)

    def failures(self) -> dict[int, str]:
        return {int(self.order[i]): lg.failure for i, lg in enumerate(self.logic)
                if lg.phase == autonomy.FAILED}

    def close(self) -> None:
        pass

    # -- the closed loop ---------------------------------------------------------------------
    def measure(self, t, x, z, vs):
        """Per drifter: v, a, fx, fz as its sensors see them at (t, state)."""
        fx, fz = self.ocean.flow(x, z, t)
        v = self.vehicle.velocity(vs, fx)
        return v, self.vehicle.acceleration(vs, fx), fx, fz

    def said(self, x, v, a):
        """The neighbours' (x, v, a) as the controllers hear them: the true ones (lists), or
        with sensors.neighbours = "navigated" each logic's navigated x, v, a."""
        if self.navigated:
            lg = self.logic
            return ([g.navigated_x for g in lg], [g.navigated_v for g in lg],
                    [g.navigated_a for g in lg])
        return x, v, a

    def listen(self, t) -> None:
        """What every link holds at t: the senders' x, v, a at t (or what they say of them) and
        their broadcasts (as the links see them in the co-simulation: decided one step before)."""
        v, a = self.sensed[0].tolist(), self.sensed[1].tolist()
        x = self.x.tolist()
        said, v, a = self.said(x, v, a)
        told = [_BROADCAST_VALUES(lg.broadcast) for lg in self.logic]
        self.sent = [[None, None] for _ in range(self.n)]
        self.held = [[None, None] for _ in range(self.n)]
        for pos, pair in enumerate(self.links):
            for k, (lk, j) in enumerate(zip(pair, (pos - 1, pos + 1))):
                if lk is not None:
                    values = (said[j], v[j], a[j], *told[j])
                    self.sent[pos][k] = values
                    self.held[pos][k] = lk.outputs(t, values, said[j], x[pos])

    def _broadcast(self, msg):
        """The broadcast a held message carries (one object per message, made once)."""
        if msg is None:
            return _NOTHING_HEARD
        cache = self._heard_cache
        if msg not in cache:
            if len(cache) > 4 * self.n + 16:  # only the messages held now are needed
                cache.clear()
            cache[msg] = autonomy.Broadcast(*msg.values[3:])
        return cache[msg]

    @staticmethod
    def _neighbour(msg):
        """(x, v, a, t_sent) of a held message (start values before the first)."""
        if msg is None:
            return 0.0, 0.0, 0.0, link.NOT_SENT
        return msg.values[0], msg.values[1], msg.values[2], msg.t_sent

    def commands(self, t, x, z, v, a, fz):
        """(u, w, e) of every drifter: each drifter's own DrifterLogic.command."""
        if self.links is not None:
            return self._linked_commands(t, x, z, v, a, fz)
        x, z, v, a, fz = (q.tolist() for q in (x, z, v, a, fz))
        xn, vn, an = self.said(x, v, a)
        out = np.empty((3, self.n))
        for i, (logic, l, r) in enumerate(zip(self.logic, self.left.tolist(), self.right.tolist())):
            if logic.observer is None:
                out[:, i] = logic.command(t, x[i], z[i], v[i], a[i], fz[i], xn[l], vn[l], an[l],
                                          xn[r], vn[r], an[r])
            else:
                out[:, i] = logic.command(t, *self.relative_view(logic, i, t, x, z, v, a, fz),
                                          ranges=self.ranges(t, x, i))
        return out

    def _linked_commands(self, t, x, z, v, a, fz):
        """commands() over links: the neighbours' signals are the held messages."""
        x, z, v, a, fz = (q.tolist() for q in (x, z, v, a, fz))
        out = np.empty((3, self.n))
        for i, (logic, (ml, mr)) in enumerate(zip(self.logic, self.held)):
            xl, vl, al, tl = self._neighbour(ml)
            xr, vr, ar, tr = self._neighbour(mr)
            xi, vi, ai = x[i], v[i], a[i]
            if self.blind(logic):
                xi = vi = ai = xl = vl = al = xr = vr = ar = math.nan
            out[:, i] = logic.command(t, xi, z[i], vi, ai, fz[i], xl, vl, al, xr, vr, ar,
                                      tl, tr, ranges=self._ranges(ml, tl, mr, tr))
        return out

    @staticmethod
    def blind(logic) -> bool:
        """A relative-law drifter past its estimation: handed NaN for every absolute signal."""
        return logic.observer is not None and logic.phase != autonomy.ESTIMATE

    @staticmethod
    def relative_view(logic, i, t, x, z, v, a, fz):
        """What a relative-law drifter is handed besides its ranges: z and fz, and NaN for every
        absolute signal (own x, v, a; the neighbours' x, v, a) once its estimation is over."""
        if logic.phase == autonomy.ESTIMATE:  # Lemma 4.2 times displacements: it needs x
            return x[i], z[i], v[i], a[i], fz[i], *(math.nan,) * 6
        return math.nan, z[i], math.nan, math.nan, fz[i], *(math.nan,) * 6

    def ranges(self, t, x, i):
        """(range_left, t_sent_left, range_right, t_sent_right) of line position i at t: the
        signed offsets x_neighbour - x_i, measured now (no link)."""
        l, r = max(i - 1, 0), min(i + 1, self.n - 1)
        return x[l] - x[i], t, x[r] - x[i], t

    @staticmethod
    def _ranges(ml, tl, mr, tr):
        """(range_left, t_sent_left, range_right, t_sent_right) of the held messages."""
        return (0.0 if ml is None else ml.range, tl, 0.0 if mr is None else mr.range, tr)

    def rhs(self, t, x, z, vs, uw=None):
        """Rates of (x, z, v), and of the engine's speed uw when tau > 0."""
        v, a, fx, fz = self.measure(t, x, z, vs)
        u = self.held_u if self.sampled else self.commands(t, x, z, v, a, fz)[0]
        if self.pumped:  # the speed the pump's set point drives (lagged when tau > 0)
            s = self.set_point(t, u)
            dz = fz + (s if uw is None else uw)
        else:
            dz = fz + (self.engine.command(u) if uw is None else uw)
        held = ((z >= 0.0) & (dz > 0.0)) | ((z <= -self.H) & (dz < 0.0))
        if held.any():  # held in the water column
            dz = np.where(held, 0.0, dz)
        if uw is None:
            return v, dz, a
        if self.pumped:
            return v, dz, a, (s - uw) / self.engine.tau
        return v, dz, a, self.engine.rate(uw, u)

    def rk4(self, t, h, x, z, v, *engine):
        """One RK4 step of (x, z, v) and, when given, the engine's speed."""
        clip = lambda q: np.clip(q, -self.H, 0.0)  # noqa: E731

        def at(k, f):  # the state advanced by f along the rates k, z held in the column
            return (x + f * k[0], clip(z + f * k[1]), v + f * k[2],
                    *(e + f * ke for e, ke in zip(engine, k[3:])))

        k1 = self.rhs(t, x, z, v, *engine)
        k2 = self.rhs(t + h / 2, *at(k1, h / 2))
        k3 = self.rhs(t + h / 2, *at(k2, h / 2))
        k4 = self.rhs(t + h, *at(k3, h))
        out = [s + h / 6 * (a + 2 * b + 2 * c + d)
               for s, a, b, c, d in zip((x, z, v, *engine), k1, k2, k3, k4)]
        out[1] = clip(out[1])
        return tuple(out)

    def decide(self, t, h, x, z, v, a, fz):
        """Every drifter's logic takes its samples at t; neighbours' broadcasts are one step old.

        The command held over the step (sampled control) is the one of the logic before it takes
        the samples of t, as in the co-simulation: the master gets the controller's command at t
        (computed from the inputs of t) before it steps the controller, whose step takes the
        decisions of t (a phase change, the estimator's next depth) that act from t + h."""
        if self.sampled:
            self.held_u = self.commands(t, x, z, v, a, fz)[0]
        if self.links is not None:
            return self._linked_decide(t, h, x, z, v, a, fz)
        before = [autonomy.Broadcast(**vars(lg.broadcast)) for lg in self.logic]
        n = self.n
        xs = x.tolist()
        xn = self.said(x, None, None)[0]  # (taken before any logic says where it is after t)
        for i, logic in enumerate(self.logic):
            l, r = max(i - 1, 0), min(i + 1, n - 1)
            if logic.observer is None:
                logic.advance(t, h, x[i], z[i], v[i], a[i], fz[i], xn[l], xn[r], before[l],
                              before[r])
            else:
                xi, zi, vi, ai, fzi, xl, _, _, xr, _, _ = self.relative_view(
                    logic, i, t, xs, z.tolist(), v.tolist(), a.tolist(), fz.tolist())
                logic.advance(t, h, xi, zi, vi, ai, fzi, xl, xr, before[l], before[r],
                              ranges=self.ranges(t, xs, i))

    def _linked_decide(self, t, h, x, z, v, a, fz):
        """decide() over links: the held messages, then each link commits t."""
        heard = [[self._broadcast(m) for m in pair] for pair in self.held]
        x_ = x.tolist()
        said = self.said(x_, None, None)[0]
        for pos, (pair, sent) in enumerate(zip(self.links, self.sent)):
            for k, (lk, j) in enumerate(zip(pair, (pos - 1, pos + 1))):
                if lk is not None:
                    lk.advance(t, sent[k], said[j], x_[pos])
        for i, logic in enumerate(self.logic):
            ml, mr = self.held[i]
            xl, vl, al, tl = self._neighbour(ml)
            xr, vr, ar, tr = self._neighbour(mr)
            xi, vi, ai = x[i], v[i], a[i]
            if self.blind(logic):
                xi = vi = ai = xl = vl = al = xr = vr = ar = math.nan
            logic.advance(t, h, xi, z[i], vi, ai, fz[i], xl, xr, heard[i][0], heard[i][1],
                          ranges=self._ranges(ml, tl, mr, tr), stamps=(tl, vl, al, tr, vr, ar))


def source(mission: Mission) -> str:
    """How the records and summary name this run: which loop the reference closed."""
    return f"reference, {mission.simulation.reference_control} control"


def simulate(mission: Mission, progress=None, recorder: Recorder | None = None) -> Results:
    """Integrate the mission's closed loop monolithically; records, stop rule and errors are the
    co-simulation's (one run driver, orchestrator/driver.py)."""
    return drive(mission, ReferenceStepper(mission), recorder or Recorder(mission, source(mission)),
                 progress)

