"""The slaves' floor before and after the slimming (issue 13): one instance of each FMU, per step
set its inputs, doStep, get its outputs through a ctypes.PyDLL view (our master's calling
convention; benchmarks/run.py's ``floor_fig2``), on the FMUs built from a baseline revision and
from this tree, in alternating fresh processes (same-named modules of two builds cannot share one
process).  Process CPU time per FMU step, median of the repeats; the ratio after / before is
measured in this one run.

    python benchmarks/floor_before_after.py [--baseline 767d95a] [--repeats 9] [--no-write]

``make bench`` runs it and writes ``floor_before_after`` into benchmarks/results.json.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve()
ROOT = HERE.parents[1]
BASELINE = "767d95a"  #: the last commit before the slaves were slimmed


def worker(fmu_dir: Path) -> dict:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    sys.path.insert(0, str(ROOT))
    import run as bench
    from orchestrator import mission

    fmus = {r: fmu_dir / f"{r}.fmu" for r in ("wave_field", "drifter", "controller")}
    m = mission.load(ROOT / "examples" / "fig2_rendezvous.toml", ["simulation.stop_time=300"])
    r = bench.floor_fig2(m, fmus)
    return {"us_cpu": r["pydll"]["us_cpu"], "us": r["pydll"]["us"]}


def build_baseline(rev: str, tmp: Path) -> Path:
    tree = tmp / "tree"
    tree.mkdir()
    archive = subprocess.run(["git", "archive", rev], cwd=ROOT, check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    subprocess.run([sys.executable, "-m", "orchestrator.cli", "build"], cwd=tree, check=True,
                   capture_output=True, env={**os.environ, "PYTHONPATH": str(tree)})
    return tree / "build" / "fmus"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--baseline", default=BASELINE)
    p.add_argument("--repeats", type=int, default=9)  # the machine is noisy: 9 pairs
    p.add_argument("--no-write", action="store_true", help="print only, keep results.json")
    p.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        print(json.dumps(worker(args.worker)))
        return
    subprocess.run([sys.executable, "-m", "orchestrator.cli", "build"], cwd=ROOT, check=True,
                   capture_output=True)
    with tempfile.TemporaryDirectory(prefix="drifters_floor_") as tmp:
        dirs = {"before": build_baseline(args.baseline, Path(tmp)),
                "after": ROOT / "build" / "fmus"}
        rows = {k: [] for k in dirs}
        for rep in range(args.repeats):
            for name, d in dirs.items():
                out = subprocess.run([sys.executable, str(HERE), "--worker", str(d)], check=True,
                                     capture_output=True, text=True, cwd=ROOT).stdout
                rows[name].append(json.loads(out.strip().splitlines()[-1]))
                print(f"repeat {rep + 1} {name}: {rows[name][-1]}", flush=True)
    med = statistics.median
    result = {"baseline": args.baseline, "repeats": args.repeats,
              "before_us_cpu": med(r["us_cpu"] for r in rows["before"]),
              "after_us_cpu": med(r["us_cpu"] for r in rows["after"]),
              "after_over_before_cpu": med(a["us_cpu"] / b["us_cpu"]
                                           for a, b in zip(rows["after"], rows["before"])),
              "after_over_before_wall": med(a["us"] / b["us"]
                                            for a, b in zip(rows["after"], rows["before"])),
              "load_1min": os.getloadavg()[0]}
    print(json.dumps(result, indent=1))
    if not args.no_write:
        path = ROOT / "benchmarks" / "results.json"
        data = json.loads(path.read_text()) if path.exists() else {}
        data["floor_before_after"] = result
        path.write_text(json.dumps(data, indent=1) + "\n")


if __name__ == "__main__":
    main()
