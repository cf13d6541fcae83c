"""Before/after per change: the same measurements on several commits, interleaved, in one run.

    python benchmarks/compare_commits.py REV [REV ...] [--repeats 3] [--n256-stop 20]

Each revision is exported (``git archive``) to a temporary folder and its FMUs are built there;
then, repeat by repeat, every revision runs in a fresh process (after a 2-drifter warm-up): the
whole Fig. 2 mission (recording off), the set-up of a 64-drifter fleet and a 256-drifter fleet
for a short time.  Prints medians of wall and process CPU time.  This is how the per-commit table
in docs/performance.md was made; not part of ``make bench``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve()
ROOT = HERE.parents[1]


def worker(n256_stop: float) -> dict:
    """Runs inside the exported revision (its orchestrator first on sys.path)."""
    from orchestrator import build, mission, system
    from orchestrator.master import Master

    fmus = build.ensure_built()
    fig2 = Path.cwd() / "examples" / "fig2.toml"

    def fleet(n, stop):
        m = mission.load(fig2)
        ds = tuple(mission.Start(x=20.0 * i, z=-95.0 if i % 2 == 0 else -5.0) for i in range(n))
        return dataclasses.replace(m, drifters=ds,
                                   simulation=dataclasses.replace(m.simulation, stop_time=stop))

    def once(m, run=True):
        s = system.build(m)
        master, sim = Master(s, fmus), m.simulation
        w0, c0 = time.perf_counter(), time.process_time()
        master.setup(0.0, sim.n_steps * sim.step)
        w1, c1 = time.perf_counter(), time.process_time()
        out = {"setup_ms": 1e3 * (w1 - w0) / len(s.instances),
               "setup_cpu_ms": 1e3 * (c1 - c0) / len(s.instances)}
        if run:
            master.run(sim.step, sim.n_steps, sim.record_every, lambda t, v: None)
            w2, c2 = time.perf_counter(), time.process_time()
            out.update(us=1e6 * (w2 - w1) / master.steps_done,
                       us_cpu=1e6 * (c2 - c1) / master.steps_done)
        master.close()
        return out

    once(fleet(2, 1.0))  # warm-up
    return {"fig2": once(mission.load(fig2)), "n64": once(fleet(64, 1.0), run=False),
            "n256": once(fleet(256, n256_stop))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("revs", nargs="*")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--n256-stop", type=float, default=20.0)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        sys.path.insert(0, os.getcwd())
        print(json.dumps(worker(args.n256_stop)))
        return
    with tempfile.TemporaryDirectory(prefix="drifters_commits_") as tmp:
        trees = {}
        for rev in args.revs:
            tree = Path(tmp) / rev.replace("/", "_")
            tree.mkdir()
            archive = subprocess.run(["git", "archive", rev], cwd=ROOT, check=True,
                                     capture_output=True).stdout
            subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
            subprocess.run([sys.executable, "-m", "orchestrator.cli", "build"], cwd=tree,
                           check=True, capture_output=True,
                           env={**os.environ, "PYTHONPATH": str(tree)})
            trees[rev] = tree
        rows = {rev: [] for rev in trees}
        for rep in range(args.repeats):
            for rev, tree in trees.items():
                res = subprocess.run([sys.executable, str(HERE), "--worker", "--n256-stop",
                                      str(args.n256_stop)], cwd=tree, check=True,
                                     capture_output=True, text=True,
                                     env={**os.environ, "PYTHONPATH": str(tree)})
                rows[rev].append(json.loads(res.stdout.strip().splitlines()[-1]))
                print(f"repeat {rep + 1} {rev}: {rows[rev][-1]}", flush=True)
    med = statistics.median
    print("rev: Fig. 2 us/FMU step cpu (wall) | N=256 us cpu (wall) | set-up ms/inst cpu: "
          "Fig. 2, N=64, N=256")
    for rev, rs in rows.items():
        m = lambda a, b: med(r[a][b] for r in rs)  # noqa: E731
        print(f"{rev}: {m('fig2', 'us_cpu'):.2f} ({m('fig2', 'us'):.2f}) | "
              f"{m('n256', 'us_cpu'):.2f} ({m('n256', 'us'):.2f}) | "
              f"{m('fig2', 'setup_cpu_ms'):.2f}, {m('n64', 'setup_cpu_ms'):.2f}, "
              f"{m('n256', 'setup_cpu_ms'):.2f}")


if __name__ == "__main__":
    main()
