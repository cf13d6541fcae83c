"""One mission over 2 processes vs 1: the sharding speed-up at 64 and 256 drifters (issue 13).

    python benchmarks/shard_speedup.py [--sizes 64 256] [--processes 2] [--repeats 3]
        [--steps 64:1500,256:400] [--no-write]

Each size runs the benchmark fleet (``benchmarks/run.py``'s ``fleet_mission``: x every 20 m, z
alternating -95 / -5 m, Fig. 2's wave given) for a fixed number of steps, in one process and
sharded, alternately (1, N, 1, N, ...), so that the load of the shared machine hits both alike; the
figure is the median of the per-repeat ratios. Each repeat also measures the machine's lockstep
ceiling (``ceiling.lockstep``: two plain Python loops swapping a few bytes every ~20 ms step, 2
processes / 1) right after the pair, so that the speed-up can be read against what this machine
gave any lockstep in the same minute (``efficiency`` = speed-up / ceiling). Timed: the whole
``cosim.simulate`` call (processes started, FMUs set up, stepped, records merged, everything
closed) and, apart, the stepping (``Results.wall_s``). The sharded records must equal the
one-process ones exactly. ``make bench`` runs it; it writes ``shards`` into
``benchmarks/results.json`` and a line per size in ``checks``. Never run by the tests.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import statistics
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator import build, cosim, mission  # noqa: E402
from orchestrator.results import SIGNALS  # noqa: E402

import ceiling  # noqa: E402  (benchmarks/ceiling.py)

TARGETS = {64: 1.7, 256: 1.8}  #: issue 13, 2 processes on this 2-core machine
FIG2 = ROOT / "examples" / "fig2_rendezvous.toml"


def fleet(n: int, steps: int) -> mission.Mission:
    m = mission.load(FIG2)
    drifters = tuple(mission.Start(x=20.0 * i, z=-95.0 if i % 2 == 0 else -5.0) for i in range(n))
    sim = dataclasses.replace(m.simulation, stop_time=steps * m.simulation.step)
    return dataclasses.replace(m, drifters=drifters, simulation=sim, name=f"fleet{n}")


def timed(m, fmus, processes):
    started = time.perf_counter()
    run = cosim.simulate(m, fmus, processes=processes)
    return time.perf_counter() - started, run


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", type=int, nargs="+", default=[64, 256])
    p.add_argument("--processes", type=int, default=2)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--steps", default="64:1500,256:400", help="steps per size, SIZE:STEPS,...")
    p.add_argument("--no-write", action="store_true", help="print only, keep results.json")
    a = p.parse_args()
    steps = {int(k): int(v) for k, v in (kv.split(":") for kv in a.steps.split(","))}
    fmus = build.ensure_built()
    out = {"processes": a.processes, "cores": os.cpu_count(), "sizes": {}}
    for n in a.sizes:
        m = fleet(n, steps.get(n, 400))
        timed(dataclasses.replace(m, simulation=dataclasses.replace(
            m.simulation, stop_time=10 * m.simulation.step)), fmus, a.processes)  # warm caches
        load_before = os.getloadavg()
        runs = []
        for i in range(a.repeats):
            wall_1, one = timed(m, fmus, 1)
            wall_n, many = timed(m, fmus, a.processes)
            same = all(np.array_equal(one[s], many[s], equal_nan=True) for s in SIGNALS)
            bound = ceiling.lockstep(100) if a.processes == 2 else None
            runs.append({"one_s": wall_1, "sharded_s": wall_n, "speedup": wall_1 / wall_n,
                         "one_stepping_s": one.wall_s, "sharded_stepping_s": many.wall_s,
                         "stepping_speedup": one.wall_s / many.wall_s, "same_records": same,
                         "lockstep_ceiling": bound})
            print(f"  {n} drifters, {m.simulation.n_steps} steps, repeat {i + 1}/{a.repeats}: "
                  f"1 process {wall_1:.2f} s, {a.processes} processes {wall_n:.2f} s: "
                  f"{wall_1 / wall_n:.2f}x (stepping {one.wall_s / many.wall_s:.2f}x); "
                  f"same records: {same}"
                  + (f"; machine's lockstep ceiling {bound:.2f}x" if bound else ""), flush=True)
        speedup = statistics.median(r["speedup"] for r in runs)
        stepping = statistics.median(r["stepping_speedup"] for r in runs)
        bound = (statistics.median(r["lockstep_ceiling"] for r in runs)
                 if a.processes == 2 else None)
        efficiency = (statistics.median(r["speedup"] / r["lockstep_ceiling"] for r in runs)
                      if bound else None)
        load_after = os.getloadavg()
        out["sizes"][str(n)] = {"steps": m.simulation.n_steps, "repeats": runs,
                                "speedup": speedup, "stepping_speedup": stepping,
                                "same_records": all(r["same_records"] for r in runs),
                                "lockstep_ceiling": bound, "efficiency": efficiency,
                                "load_average_before": load_before,
                                "load_average_after": load_after}
        target = TARGETS.get(n)
        print(f"{n} drifters, median of {a.repeats}: {a.processes} processes / 1 = "
              f"{speedup:.2f}x whole run, {stepping:.2f}x stepping"
              + (f" (machine's lockstep ceiling {bound:.2f}x: efficiency {efficiency:.2f})"
                 if bound else "") + "; load average "
              f"{load_before[0]:.2f} -> {load_after[0]:.2f} on {os.cpu_count()} cores"
              + (f"; target >= {target}: {'holds' if speedup >= target else 'MISSED'}"
                 if target else ""), flush=True)
    if not a.no_write:
        path = ROOT / "benchmarks" / "results.json"
        result = json.loads(path.read_text()) if path.exists() else {}
        result["shards"] = out
        for n, target in TARGETS.items():
            if str(n) in out["sizes"]:
                result.setdefault("checks", {})[
                    f"{n} drifters, {a.processes} processes / 1 >= {target}"] = {
                    "value": out["sizes"][str(n)]["speedup"],
                    "holds": out["sizes"][str(n)]["speedup"] >= target}
        path.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
