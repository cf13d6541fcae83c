"""Recorded trajectories of one run (co-simulation or reference) and the summary derived from them.

Rows are preallocated for the whole run, so recording on the master's hot path is one row copy.
Columns are in the mission's drifter order.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .mission import Mission

SIGNALS = ("x", "z", "v", "u", "w", "e")
UNITS = {"x": "m", "z": "m", "v": "m/s", "u": "m/s", "w": "1", "e": "1"}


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
                   {s: np.zeros((capacity, n)) for s in SIGNALS})

    def append(self, t, x, z, v, u, w, e) -> None:
        r = self.rows
        self.t[r] = t
        for name, values in zip(SIGNALS, (x, z, v, u, w, e)):
            self.data[name][r] = values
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
        above = np.nonzero(self.spread >= self.mission.simulation.tolerance)[0]
        if self.rows == 0:
            return None
        if above.size == 0:
            return float(self.times[0])
        if above[-1] == self.rows - 1:
            return None
        return float(self.times[above[-1] + 1])

    def summary(self) -> dict:
        sim = self.mission.simulation
        final = {s: self[s][-1] for s in ("x", "z", "v")} if self.rows else {}
        steps = self.fmu_steps
        return {
            "mission": self.mission.name,
            "source": self.source,
            "model": self.mission.drifter.model,
            "completed": self.error is None,
            "error": self.error,
            "drifters": [{s: float(final[s][i]) for s in ("x", "z", "v")}
                         for i in range(len(self.mission.drifters))] if self.rows else [],
            "meeting_point": ({"x": float(np.mean(final["x"])), "z": float(np.mean(final["z"]))}
                              if self.rows else None),
            "spread_m": float(self.spread[-1]) if self.rows else None,
            "t_rendezvous_s": self.t_rendezvous(),
            "t_end_s": float(self.times[-1]) if self.rows else 0.0,
            "step_s": sim.step,
            "stop_time_s": sim.stop_time,
            "fmu_steps": steps,
            "wall_s": self.wall_s,
            "us_per_fmu_step": (1e6 * self.wall_s / steps) if steps else None,
            **self.extra,
        }
