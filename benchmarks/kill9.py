"""kill -9 mid-run: how much wall time of records is lost, and do the files still read?

Each repeat starts `drifters run` (every step recorded), kills it with SIGKILL at a random moment,
and measures the loss as the wall time between the kill and the file's last write (the run records
continuously, so everything after that write is what was lost).  Then it reads the file (pandas for
CSV, xarray for NetCDF) and summary.json.  Usage: python benchmarks/kill9.py [repeats] [csv|netcdf]
"""
from __future__ import annotations

import json
import os
import pathlib
import random
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
FIG2 = ROOT / "examples" / "fig2_rendezvous.toml"


def once(fmt: str, rnd: random.Random) -> dict:
    out = pathlib.Path(tempfile.mkdtemp(prefix="kill9-"))
    name = "trajectories.csv" if fmt == "csv" else "trajectories.nc"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", str(FIG2), "--out",
                             str(out), "--format", fmt, "--allow-long", "--set",
                             "simulation.stop_time=100000", "--set",
                             "simulation.record_interval=0.1"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    while not (out / "summary.json").exists():
        time.sleep(0.01)
    time.sleep(rnd.uniform(1.0, 4.0))
    proc.send_signal(signal.SIGKILL)
    killed = time.time()
    proc.wait()
    lost = killed - (out / name).stat().st_mtime
    summary = json.loads((out / "summary.json").read_text())
    if fmt == "csv":
        import pandas as pd

        rows = len(pd.read_csv(out / name))
    else:
        import xarray as xr

        with xr.open_dataset(out / name) as ds:
            rows = ds.sizes["obs"]
    shutil.rmtree(out)
    return {"lost_s": lost, "rows": rows, "summary_records": summary["records"],
            "completed": summary["completed"]}


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    fmt = sys.argv[2] if len(sys.argv) > 2 else "csv"
    rnd = random.Random(9)
    runs = [once(fmt, rnd) for _ in range(repeats)]
    lost = [r["lost_s"] for r in runs]
    print(f"{fmt}: {repeats} kills; wall time of records lost: median {statistics.median(lost):.3f} s, "
          f"max {max(lost):.3f} s; every file read "
          f"({min(r['rows'] for r in runs)}-{max(r['rows'] for r in runs)} records); summary "
          f"completed=false in {sum(not r['completed'] for r in runs)}/{repeats}, "
          f"its records <= the file's in {sum(r['summary_records'] <= r['rows'] for r in runs)}/{repeats}")


if __name__ == "__main__":
    os.environ.setdefault("PYTHONWARNINGS", "ignore")
    main()
