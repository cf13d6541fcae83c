"""Files a run leaves behind: trajectories.csv and summary.json."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..results import SIGNALS, Results


def csv_header(n_drifters: int) -> list[str]:
    return ["t"] + [f"{s}{i}" for i in range(n_drifters) for s in SIGNALS]


def write_csv(results: Results, path: Path) -> Path:
    """One row per record time: t, then x, z, v, u, w, e of drifter 0, 1, ... (mission order)."""
    n = len(results.mission.drifters)
    table = np.empty((results.rows, 1 + len(SIGNALS) * n))
    table[:, 0] = results.times
    for i in range(n):
        for j, s in enumerate(SIGNALS):
            table[:, 1 + i * len(SIGNALS) + j] = results[s][:, i]
    np.savetxt(path, table, delimiter=",", header=",".join(csv_header(n)), comments="",
               fmt="%.10g")
    return path


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """trajectories.csv -> column name -> values (the inverse of write_csv)."""
    with open(path) as f:
        names = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(names)}


def write_summary(summary: dict, path: Path) -> Path:
    path.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    return path
