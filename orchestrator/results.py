"""Recorded trajectories of one run (co-simulation or reference) and the summary derived from them.

A ``Results`` is what a ``Recorder`` (``observers/recorder.py``) hands back at the end of a run.
It holds the records kept in memory (all of them by default; for a run streamed to disk, every
``stride``-th one plus the last, enough for plots), and for every record its time and spread, so
the summary (final values, ``t_rendezvous_s``) is exact whatever was kept.  The full records of a
streamed run are in its file.  Columns are in the mission's drifter order.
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
    t: np.ndarray  #: times of the kept records
    data: dict[str, np.ndarray]  #: signal -> (kept records, drifters)
    history_t: np.ndarray  #: time of every record made
    history_spread: np.ndarray  #: spread of every record made [m]
    final: dict[str, np.ndarray] | None = None  #: signal -> values of the last record
    stride: int = 1  #: kept records are every stride-th record (and the last)
    wall_s: float = 0.0
    fmu_steps: int = 0
    error: str | None = None  #: why the run stopped early, if it did
    interrupted: bool = False  #: stopped by KeyboardInterrupt (Ctrl-C)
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
        """First record time from which the spread stays below the mission's tolerance."""
        if self.rows == 0:
            return None
        above = np.nonzero(self.history_spread >= self.mission.simulation.tolerance)[0]
        if above.size == 0:
            return float(self.history_t[0])
        if above[-1] == self.rows - 1:
            return None
        return float(self.history_t[above[-1] + 1])

    def summary(self) -> dict:
        sim = self.mission.simulation
        final = self.final if self.rows else None
        steps = self.fmu_steps
        return {
            "mission": self.mission.name,
            "source": self.source,
            "model": self.mission.drifter.model,
            "completed": self.error is None,
            "error": self.error,
            "interrupted": self.interrupted,
            "records": self.rows,
            "drifters": [{s: float(final[s][i]) for s in ("x", "z", "v")}
                         for i in range(len(self.mission.drifters))] if final else [],
            "meeting_point": ({"x": float(np.mean(final["x"])), "z": float(np.mean(final["z"]))}
                              if final else None),
            "spread_m": float(self.history_spread[-1]) if self.rows else None,
            "t_rendezvous_s": self.t_rendezvous(),
            "t_end_s": float(self.history_t[-1]) if self.rows else 0.0,
            "step_s": sim.step,
            "stop_time_s": sim.stop_time,
            "fmu_steps": steps,
            "wall_s": self.wall_s,
            "us_per_fmu_step": (1e6 * self.wall_s / steps) if steps else None,
            **self.extra,
        }
