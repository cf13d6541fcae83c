"""Recorded trajectories of one run (co-simulation or reference) and the summary derived from them.

Rows are preallocated for the whole run, so recording on the master's hot path is one row copy.
Columns are in the mission's drifter order.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .autonomy import DONE, FAILED, PHASES, SURFACE
from .mission import Mission

SIGNALS = ("x", "z", "v", "u", "w", "e", "phase")  #: per drifter, in trajectories.csv
ESTIMATES = ("alpha_hat", "k_hat", "omega_hat", "phi_hat")  #: per drifter, summary only
RECORDED = SIGNALS + ESTIMATES
UNITS = {"x": "m", "z": "m", "v": "m/s", "u": "m/s", "w": "1", "e": "1", "phase": "1"}


@dataclass
class Results:
    mission: Mission
    source: str
    t: np.ndarray
    data: dict[str, np.ndarray]  # signal -> (rows, drifters)
    rows: int = 0
    wall_s: float = 0.0
    fmu_steps: int = 0
    error: str | None = None  #: why the run stopped early, if it did
    extra: dict = field(default_factory=dict)

    @classmethod
    def empty(cls, mission: Mission, source: str) -> "Results":
        sim = mission.simulation
        capacity = sim.n_steps // sim.record_every + 2
        n = len(mission.drifters)
        return cls(mission, source, np.zeros(capacity),
                   {s: np.full((capacity, n), math.nan) for s in RECORDED})

    def append(self, t: float, values: dict) -> None:
        r = self.rows
        self.t[r] = t
        for name, column in self.data.items():
            if name in values:
                column[r] = values[name]
        self.rows = r + 1

    def finish(self, wall_s: float, fmu_steps: int, error: str | None = None) -> None:
        self.wall_s, self.fmu_steps, self.error = wall_s, fmu_steps, error

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name][: self.rows]

    @property
    def times(self) -> np.ndarray:
        return self.t[: self.rows]

    @property
    def spread(self) -> np.ndarray:
        """max - min of x over the drifters at each record time [m]."""
        x = self["x"]
        return x.max(axis=1) - x.min(axis=1)

    def t_rendezvous(self) -> float | None:
        """First record time from which the spread stays below the mission's tolerance."""
        if self.rows == 0:
            return None
        above = np.nonzero(self.spread >= self.mission.simulation.tolerance)[0]
        if above.size == 0:
            return float(self.times[0])
        if above[-1] == self.rows - 1:
            return None
        return float(self.times[above[-1] + 1])

    def phase_ends(self) -> dict:
        """Per phase: the record time at which the last drifter had left it (None if none did)."""
        phase = self["phase"]
        out = {}
        for p, name in PHASES.items():
            if p in (DONE, FAILED):
                continue
            ends = []
            for i in range(phase.shape[1]):
                was = np.nonzero(phase[:, i] == p)[0]
                after = np.nonzero((phase[:, i] > p) | (phase[:, i] == FAILED))[0]
                if was.size and after.size:
                    ends.append(float(self.times[after[0]]))
                elif was.size:
                    ends = None
                    break
            out[name] = max(ends) if ends else None
        return out

    def surfacing(self) -> tuple[bool, float | None, float | None]:
        """(all surfaced, spread in x when the last one reached the surface, that time)."""
        done = np.all(self["phase"] == DONE, axis=1)
        if not done.any():
            return False, None, None
        first = int(np.argmax(done))
        return True, float(self.spread[first]), float(self.times[first])

    def meeting_row(self) -> int:
        """The record where the drifters met: the last one still rendezvousing before surfacing
        (the rise moves them with the surface flow), else the final record."""
        rising = np.nonzero(np.all(self["phase"] >= SURFACE, axis=1))[0]
        return int(rising[0]) - 1 if rising.size and rising[0] > 0 else self.rows - 1

    def estimates(self) -> list[dict]:
        w = self.mission.wave
        truth = {"alpha": w.alpha, "k": w.k, "omega": w.omega}
        out = []
        for i in range(len(self.mission.drifters)):
            est = {p: float(self[f"{p}_hat"][-1, i]) for p in ("alpha", "k", "omega", "phi")}
            if not all(math.isfinite(v) for v in est.values()):
                out.append(None)
                continue
            err = {f"{p}_rel_error": abs(est[p] - v) / abs(v) for p, v in truth.items()}
            err["phi_error_rad"] = abs(math.remainder(est["phi"] - w.phi, 2 * math.pi))
            out.append({**est, **err})
        return out

    def _point(self, row: int) -> dict:
        return {"t": float(self.times[row]), "x": float(np.mean(self["x"][row])),
                "z": float(np.mean(self["z"][row])), "spread_m": float(self.spread[row])}

    def summary(self) -> dict:
        sim = self.mission.simulation
        final = {s: self[s][-1] for s in ("x", "z", "v", "phase")} if self.rows else {}
        steps = self.fmu_steps
        surfaced, surface_spread, t_surfaced = self.surfacing() if self.rows else (False, None, None)
        return {
            "mission": self.mission.name,
            "source": self.source,
            "model": self.mission.drifter.model,
            "completed": self.error is None,
            "error": self.error,
            "drifters": [{**{s: float(final[s][i]) for s in ("x", "z", "v")},
                          "phase": PHASES.get(int(final["phase"][i]), "?")
                          if math.isfinite(final["phase"][i]) else None}
                         for i in range(len(self.mission.drifters))] if self.rows else [],
            "meeting_point": self._point(self.meeting_row()) if self.rows else None,
            "surface_point": self._point(self.rows - 1) if surfaced else None,
            "spread_m": float(self.spread[-1]) if self.rows else None,
            "t_rendezvous_s": self.t_rendezvous(),
            "phase_end_s": self.phase_ends() if self.rows else {},
            "estimates": self.estimates() if self.rows else [],
            "surfaced": surfaced,
            "surface_spread_m": surface_spread,
            "t_surfaced_s": t_surfaced,
            "t_end_s": float(self.times[-1]) if self.rows else 0.0,
            "step_s": sim.step,
            "stop_time_s": sim.stop_time,
            "fmu_steps": steps,
            "wall_s": self.wall_s,
            "us_per_fmu_step": (1e6 * self.wall_s / steps) if steps else None,
            **self.extra,
        }
