"""Peak memory of a long, wide run: N drifters, S steps, streamed to disk by `drifters run`.

Writes a mission of N drifters spread along x, runs it through the CLI in a child process and
prints the child's peak RSS (ru_maxrss).  Slow at the full size (256 drifters x 1e5 steps is
about 8e7 FMU steps); never run by the tests.

    python benchmarks/memory.py [--drifters 256] [--steps 100000] [--format csv|netcdf]
"""
from __future__ import annotations

import argparse
import json
import pathlib
import resource
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def mission(n: int) -> str:
    """The Fig. 2 rendezvous (wave given, no surfacing: it runs to stop_time) with n drifters."""
    base = (ROOT / "examples" / "fig2_rendezvous.toml").read_text().split("[[drifters]]")[0]
    rows = [f"[[drifters]]\nx = {i * 0.5!r}\nz = {-5.0 - 90.0 * (i % 7) / 6!r}\n" for i in range(n)]
    return base + "\n".join(rows)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--drifters", type=int, default=256)
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--record-interval", type=float, default=1.0)
    p.add_argument("--format", default="csv")
    p.add_argument("--out", default=None)
    a = p.parse_args()
    out = pathlib.Path(a.out or tempfile.mkdtemp(prefix="drifters-memory-"))
    out.mkdir(parents=True, exist_ok=True)
    path = out / "wide.toml"
    path.write_text(mission(a.drifters))
    step = 0.1
    started = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(path), "--out",
                          str(out), "--format", a.format,
                          "--set", f"simulation.step={step!r}",
                          "--set", f"simulation.stop_time={a.steps * step!r}",
                          "--set", f"simulation.record_interval={a.record_interval!r}"], cwd=ROOT)
    wall = time.perf_counter() - started
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024  # KiB -> MiB (Linux)
    files = {f.name: f.stat().st_size for f in out.iterdir() if f.name.startswith("trajectories")}
    summary = json.loads((out / "summary.json").read_text())
    print(f"{a.drifters} drifters x {a.steps} steps, record every {a.record_interval:g} s, "
          f"{a.format}: exit {res.returncode}, ran to t = {summary['t_end_s']:g} s "
          f"({summary['records']} records, {summary['fmu_steps']} FMU steps), wall {wall:.0f} s, "
          f"peak RSS {peak:.0f} MiB, files {files}")


if __name__ == "__main__":
    main()
