"""Recorded trajectories of one run (co-simulation or reference) and the summary derived from them.

A ``Results`` is what a ``Recorder`` (``observers/recorder.py``) hands back at the end of a run.
It holds the records kept in memory (all of them by default; for a run streamed to disk, every
``stride``-th one plus the last, enough for plots), and for every record its time and spread, so
``t_rendezvous_s`` is exact whatever was kept.  Phase times and the meeting point are read from
the kept records (exact while ``stride`` is 1, i.e. below the recorder's memory budget).  The full
records of a streamed run are in its file.  Columns are in the mission's drifter order.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fmus.model.autonomy import DONE, FAILED, PHASES, SURFACE
from .mission import Mission

SIGNALS = ("x", "z", "v", "u", "w", "e", "phase")  #: per drifter, in trajectories.csv / .nc
ESTIMATES = ("alpha_hat", "k_hat", "omega_hat", "phi_hat")  #: per drifter, last values only
ENERGY = ("energy", "pumped")  #: per drifter, last values only: the buoyancy pump's budget
RECORDED = SIGNALS + ESTIMATES
UNITS = {"x": "m", "z": "m", "v": "m/s", "u": "m/s", "w": "1", "e": "1", "phase": "1"}


@dataclass
class Results:
    mission: Mission
    source: str
    t: np.ndarray  #: times of the kept records
    data: dict[str, np.ndarray]  #: signal -> (kept records, drifters)
    history_t: np.ndarray  #: time of every record made
    history_spread: np.ndarray  #: spread of every record made [m]
    final: dict[str, np.ndarray] | None = None  #: signal -> values of the last record (+ estimates)
    stride: int = 1  #: kept records are every stride-th record (and the last)
    wall_s: float = 0.0
    fmu_steps: int = 0
    error: str | None = None  #: why the run stopped early, if it did
    interrupted: bool = False  #: stopped by KeyboardInterrupt (Ctrl-C)
    track: "PhaseTracker | None" = None  #: phase times and meeting point, from every record
    extra: dict = field(default_factory=dict)

    @property
    def rows(self) -> int:
        """Records made (not only kept)."""
        return len(self.history_t)

    def finish(self, wall_s: float, fmu_steps: int, error: str | None = None,
               interrupted: bool = False) -> None:
        self.wall_s, self.fmu_steps = wall_s, fmu_steps
        self.error, self.interrupted = error, interrupted

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    @property
    def times(self) -> np.ndarray:
        return self.t

    @property
    def spread(self) -> np.ndarray:
        """max - min of x over the drifters at each kept record time [m]."""
        x = self["x"]
        return x.max(axis=1) - x.min(axis=1) if len(x) else np.zeros(0)

    def t_rendezvous(self) -> float | None:
        """When the fleet met: the first record time from which the spread stays below the
        mission's tolerance until the fleet begins to rise (or the run ends underwater); None
        if it never did.  The meeting point is the fleet at that time (``PhaseTracker``)."""
        if self.track is not None:
            return self.track.meeting["t"] if self.track.meeting else None
        if self.rows == 0:
            return None
        above = np.nonzero(~(self.history_spread < self.mission.simulation.tolerance))[0]
        if above.size == 0:
            return float(self.history_t[0])
        if above[-1] == self.rows - 1:
            return None
        return float(self.history_t[above[-1] + 1])

    def phase_ends(self) -> dict:
        return self.track.phase_ends() if self.track else {}

    def surfacing(self) -> tuple[bool, float | None, float | None]:
        """(all surfaced, spread in x when the last one reached the surface, that time)."""
        if not self.track or self.track.surfaced is None:
            return False, None, None
        return True, self.track.surfaced["spread_m"], self.track.surfaced["t"]

    def estimates(self) -> list[dict | None]:
        m = self.mission
        w = m.wave
        truth = {"alpha": w.alpha, "k": w.k, "omega": w.omega}
        if m.controller.law == "layered" and m.plan.estimate:
            # alpha_hat carries the upper layer's speed U_u (autonomy.layer_waves); [wave] gives
            # the layered water as its mode-1 equivalent, alpha pi / H = U_u (docs/layered.md)
            truth["alpha"] = w.alpha * math.pi / w.H
        out = []
        for i in range(len(self.mission.drifters)):
            est = {p: float(self.final[f"{p}_hat"][i]) if f"{p}_hat" in self.final else math.nan
                   for p in ("alpha", "k", "omega", "phi")}
            if not all(math.isfinite(v) for v in est.values()):
                out.append(None)
                continue
            err = {f"{p}_rel_error": abs(est[p] - v) / abs(v) for p, v in truth.items()}
            err["phi_error_rad"] = abs(math.remainder(est["phi"] - w.phi, 2 * math.pi))
            out.append({**est, **err})
        return out

    def energy(self) -> dict | None:
        """The buoyancy pump's budget (None: the vehicles carry no pump model): energy [J] and
        pushed-out volume [m^3] per drifter and for the fleet."""
        if not self.final or "energy" not in self.final:
            return None
        e = [float(q) for q in self.final["energy"]]
        v = [float(q) for q in self.final["pumped"]]
        return {"energy_J": e, "total_energy_J": float(sum(e)), "pumped_m3": v,
                "total_pumped_m3": float(sum(v))}

    def summary(self) -> dict:
        sim = self.mission.simulation
        final = self.final if self.rows else None
        surfaced, surface_spread, t_surfaced = self.surfacing()
        steps = self.fmu_steps
        return {
            "mission": self.mission.name,
            "source": self.source,
            "model": self.mission.drifter.model,
            "completed": self.error is None,
            "error": self.error,
            "interrupted": self.interrupted,
            "records": self.rows,
            "drifters": [{**{s: float(final[s][i]) for s in ("x", "z", "v")},
                          "phase": PHASES.get(int(final["phase"][i]), "?")
                          if math.isfinite(final["phase"][i]) else None}
                         for i in range(len(self.mission.drifters))] if final else [],
            "meeting_point": self.track.meeting if self.track else None,
            "surface_point": self.track.surfaced if surfaced else None,
            "spread_m": float(self.history_spread[-1]) if self.rows else None,
            "tolerance_m": sim.tolerance,
            "t_rendezvous_s": self.t_rendezvous(),
            "phase_end_s": self.phase_ends(),
            "estimates": self.estimates() if final else [],
            **({"pump": self.energy()} if self.energy() is not None else {}),
            "surfaced": surfaced,
            "surface_spread_m": surface_spread,
            "t_surfaced_s": t_surfaced,
            "t_end_s": float(self.history_t[-1]) if self.rows else 0.0,
            "step_s": sim.step,
            "stop_time_s": sim.stop_time,
            "fmu_steps": steps,
            "wall_s": self.wall_s,
            "us_per_fmu_step": (1e6 * self.wall_s / steps) if steps else None,
            **self.extra,
        }


class PhaseTracker:
    """Phase times, the meeting point and the surfacing, updated a block of records at a time.

    O(drifters) memory whatever the run's length, so a streamed run (or a sweep that keeps no
    records) reports them exactly.  ``meeting`` is the fleet (mean x, z and spread) at the first
    record from which the spread stays below ``tolerance`` until every drifter has begun to rise
    (the rise moves them with the surface flow) or the run ends; None while the fleet has not
    met.  Its ``t`` is the run's ``t_rendezvous_s``.  The recorder hands it each chunk of
    records as it flushes them (``update``): a few numpy calls per chunk, not per record.
    """

    def __init__(self, n: int, tolerance: float):
        self.left = {p: np.full(n, np.nan) for p in PHASES if p not in (DONE, FAILED)}
        self.entered = {p: np.zeros(n, bool) for p in self.left}
        self.tolerance = tolerance
        self.meeting = None
        self.surfaced = None
        self._rising = False

    @staticmethod
    def _point(t, x, z) -> dict:
        x, z = np.ascontiguousarray(x), np.ascontiguousarray(z)  # a record's row, as recorded
        return {"t": float(t), "x": float(np.mean(x)), "z": float(np.mean(z)),
                "spread_m": float(np.max(x) - np.min(x))}

    def __call__(self, t: float, x, z, phase) -> None:
        """One record: its time, then x, z and phase per drifter."""
        self.update(np.array([t], dtype=float), np.asarray(x)[None], np.asarray(z)[None],
                    np.asarray(phase)[None])

    def update(self, t, x, z, phase) -> None:
        """Records in order: ``t`` (records,), ``x``, ``z``, ``phase`` (records, drifters)."""
        if not len(t):
            return
        # a record whose phases equal the record's before changes neither `entered` nor `left`
        # (both were brought up to date for those phases then): only the changes are looked at
        changes = np.concatenate(([True], (phase[1:] != phase[:-1]).any(axis=1)))
        for r in np.flatnonzero(changes).tolist():
            row = phase[r]
            for p, entered in self.entered.items():
                entered |= row == p
                gone = entered & np.isnan(self.left[p]) & ((row > p) | (row == FAILED))
                self.left[p][gone] = t[r]
        if not self._rising:
            self._meet(t, x, z, phase)
        if self.surfaced is None:
            done = np.flatnonzero((phase == DONE).all(axis=1))
            if done.size:
                r = done[0]
                self.surfaced = self._point(t[r], x[r], z[r])

    def _meet(self, t, x, z, phase) -> None:
        """Record by record until the fleet rises: every drifter rising (having met) -> rising;
        apart (or NaN) -> not met; close while not met -> met there.  From one change to the
        next, not through every record."""
        close = (x.max(axis=1) - x.min(axis=1)) < self.tolerance
        risen = (phase >= SURFACE).all(axis=1)
        r, m = 0, len(t)
        while r < m:
            if self.meeting is None:  # (rising does not count before a meeting)
                ahead = np.flatnonzero(close[r:])
                if not ahead.size:
                    return
                r += int(ahead[0])
                self.meeting = self._point(t[r], x[r], z[r])
            else:
                ahead = np.flatnonzero(risen[r:] | ~close[r:])
                if not ahead.size:
                    return
                r += int(ahead[0])
                if risen[r]:
                    self._rising = True
                    return
                self.meeting = None
            r += 1

    def phase_ends(self) -> dict:
        """Per phase: when the last drifter that was in it left it (None if one never left)."""
        out = {}
        for p, entered in self.entered.items():
            left = self.left[p][entered]
            out[PHASES[p]] = float(left.max()) if left.size and not np.isnan(left).any() else None
        return out
