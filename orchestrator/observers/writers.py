"""Files a run leaves behind: trajectories.csv (streamed as the run goes) and summary.json."""
from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from ..results import SIGNALS, Results


def csv_header(n_drifters: int) -> list[str]:
    return ["t"] + [f"{s}{i}" for i in range(n_drifters) for s in SIGNALS]


CSV_FORMAT = "%.10g"


class CSVSink:
    """trajectories.csv appended chunk by chunk (a Recorder sink): the header at once, then each
    chunk formatted whole and handed to the OS in one write, so even a killed process (SIGKILL)
    leaves the chunks before the last one readable."""

    def __init__(self, path: Path, n_drifters: int):
        self.path = Path(path)
        self._file = open(self.path, "w")
        self._file.write(",".join(csv_header(n_drifters)) + "\n")
        self._file.flush()

    def write(self, block: np.ndarray) -> None:
        text = io.StringIO()
        np.savetxt(text, block, delimiter=",", fmt=CSV_FORMAT)
        self._file.write(text.getvalue())
        self._file.flush()

    def close(self, status: dict | None = None) -> None:
        self._file.close()


def records_table(results: Results) -> np.ndarray:
    """The kept records of a Results as the recorder's chunks hold them (t, then x, z, v, u, w, e,
    phase of drifter 0, 1, ... in mission order)."""
    n = len(results.mission.drifters)
    table = np.empty((len(results.times), 1 + len(SIGNALS) * n))
    table[:, 0] = results.times
    for i in range(n):
        for j, s in enumerate(SIGNALS):
            table[:, 1 + i * len(SIGNALS) + j] = results[s][:, i]
    return table


def write_csv(results: Results, path: Path) -> Path:
    """The kept records of a Results, in the streamed file's layout."""
    n = len(results.mission.drifters)
    table = records_table(results)
    np.savetxt(path, table, delimiter=",", header=",".join(csv_header(n)), comments="",
               fmt=CSV_FORMAT)
    return path


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """trajectories.csv -> column name -> values (the inverse of write_csv)."""
    with open(path) as f:
        names = f.readline().strip().split(",")
    with open(path) as f:
        f.readline()
        if not f.readline().strip():  # a run stopped before its first record
            return {name: np.zeros(0) for name in names}
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(names)}


def write_summary(summary: dict, path: Path) -> Path:
    path.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    return path
