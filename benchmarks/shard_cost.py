"""The sharding cost model, measured: per-step exchange latency against per-shard work.

    python benchmarks/shard_cost.py [--per-shard 1 2 4 8 16 32 64] [--steps 400] [--repeats 3]
        [--no-write]

1. Latency: two processes swapping one step's boundary message (``SocketTransport.exchange``,
   the real message size) many times: ``L`` [us per exchange].
2. Work: the one-process stepping cost per drifter and step, ``c`` [us] (3 FMU steps).
3. The curve: 2 shards of d drifters each against the same 2 d drifters in one process, for
   each d (stepping wall, median of interleaved repeats), next to the model

       speed-up(d) = 2 d c / (d c + L')      (L' = the measured per-step overhead of a shard)

   which pays (> 1) once d c > L', i.e. from d* = L' / c drifters per shard.

Writes ``shard_cost`` into ``benchmarks/results.json`` and the plot ``docs/img/shard_cost.png``.
Never run by the tests.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import pathlib
import statistics
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from orchestrator import build, cosim  # noqa: E402
from orchestrator.transport import SocketTransport, socket_links  # noqa: E402
from shard_speedup import fleet  # noqa: E402


def _message_floats() -> int:
    """status, step, then what a boundary drifter's neighbour reads of it (x, v, a, broadcast)."""
    from orchestrator import system

    s = system.build(fleet(2, 1))
    first = set(system.names(s.order[0]))
    return 2 + len({c.src for c in s.connections
                    if c.src[0] in first and c.dst[0] not in first})


MESSAGE_FLOATS = _message_floats()


def _echo(ends, rounds):
    transport = SocketTransport(1, 2, ends[1], timeout=60)
    for sock in ends[0].values():
        sock.close()
    out, into = np.zeros(MESSAGE_FLOATS), np.zeros(MESSAGE_FLOATS)
    for _ in range(rounds):
        transport.exchange([(0, out)], [(0, into)])
    transport.close()


def exchange_latency(rounds: int = 20000) -> float:
    """us per exchange between two processes (both send, then both receive)."""
    ends = socket_links(2)
    ctx = multiprocessing.get_context("fork")
    child = ctx.Process(target=_echo, args=(ends, rounds))
    child.start()
    for sock in ends[1].values():
        sock.close()
    transport = SocketTransport(0, 2, ends[0], timeout=60)
    out, into = np.zeros(MESSAGE_FLOATS), np.zeros(MESSAGE_FLOATS)
    transport.exchange([(1, out)], [(1, into)])
    started = time.perf_counter()
    for _ in range(rounds - 1):
        transport.exchange([(1, out)], [(1, into)])
    wall = time.perf_counter() - started
    child.join()
    transport.close()
    return 1e6 * wall / (rounds - 1)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--per-shard", type=int, nargs="+", default=[1, 2, 4, 8, 16, 32, 64])
    p.add_argument("--steps", type=int, default=400)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--no-write", action="store_true")
    a = p.parse_args()
    fmus = build.ensure_built()
    load_before = os.getloadavg()
    latency = statistics.median(exchange_latency() for _ in range(a.repeats))
    print(f"exchange latency between 2 processes: {latency:.1f} us", flush=True)
    rows = []
    for d in a.per_shard:
        m = fleet(2 * d, a.steps)
        ones, twos = [], []
        for _ in range(a.repeats):  # interleaved
            ones.append(cosim.simulate(m, fmus).wall_s)
            twos.append(cosim.simulate(m, fmus, processes=2).wall_s)
        steps = m.simulation.n_steps
        one, two = statistics.median(ones), statistics.median(twos)
        c = 1e6 * one / (steps * 2 * d)  # us per drifter and step, one process
        overhead = 1e6 * two / steps - d * c  # us per step a shard spends beyond its work
        rows.append({"per_shard": d, "drifters": 2 * d, "steps": steps, "one_s": one,
                     "two_s": two, "speedup": one / two, "us_per_drifter_step": c,
                     "shard_overhead_us_per_step": overhead})
        print(f"  d = {d:3d} per shard: 1 process {one:.3f} s, 2 processes {two:.3f} s, "
              f"speed-up {one / two:.2f}x; c = {c:.1f} us/drifter/step, shard overhead "
              f"{overhead:.0f} us/step", flush=True)
    c = statistics.median(r["us_per_drifter_step"] for r in rows)
    overhead = statistics.median(r["shard_overhead_us_per_step"] for r in rows)
    pays_from = overhead / c
    for r in rows:
        r["model_speedup"] = 2 * r["per_shard"] * c / (r["per_shard"] * c + overhead)
    load_after = os.getloadavg()
    print(f"model: c = {c:.1f} us per drifter and step, shard overhead L' = {overhead:.0f} us "
          f"per step (exchange alone {latency:.1f} us): 2 shards pay from d* = L'/c = "
          f"{pays_from:.1f} drifters per shard; load average {load_before[0]:.2f} -> "
          f"{load_after[0]:.2f} on {os.cpu_count()} cores")
    if a.no_write:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.8))
    d = np.array([r["per_shard"] for r in rows])
    ax.semilogx(d, [r["speedup"] for r in rows], "o-", label="measured (stepping, median)")
    fine = np.geomspace(d.min(), d.max(), 100)
    ax.semilogx(fine, 2 * fine * c / (fine * c + overhead), "--",
                label=f"model 2dc/(dc+L'), c={c:.0f} us, L'={overhead:.0f} us")
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.axhline(2.0, color="0.6", lw=0.8, ls=":")
    ax.set_xlabel("drifters per shard d")
    ax.set_ylabel("speed-up, 2 processes / 1")
    ax.set_title(f"sharding pays from d* = {pays_from:.1f} (load {load_before[0]:.1f}, "
                 f"{os.cpu_count()} cores)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(ROOT / "docs" / "img" / "shard_cost.png", dpi=100)
    path = ROOT / "benchmarks" / "results.json"
    result = json.loads(path.read_text()) if path.exists() else {}
    result["shard_cost"] = {"exchange_latency_us": latency, "us_per_drifter_step": c,
                            "shard_overhead_us_per_step": overhead,
                            "pays_from_drifters_per_shard": pays_from, "rows": rows,
                            "load_average_before": load_before, "load_average_after": load_after}
    path.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
