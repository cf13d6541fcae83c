"""What the wave field's and the drifter's own Python costs per step, for this checkout and others.

    python benchmarks/plant_step_cost.py [--steps 5000] [--repeat 5] [--code-dir DIR ...]

Fig. 2's four drifters (examples/fig2_rendezvous.toml) in its wave, each a wave-field slave and a
drifter slave made from the checkout's fmus/ (no FMU, no master, no C library: the methods the
library calls), stepped in our master's order: the ocean's ``refresh`` at the drifter's position,
its eight outputs and three stamps into the drifter with a command, the drifter's ``refresh``
(v, a), its ``advance``.  Each checkout runs in fresh processes pinned with ``taskset -c 0``,
interleaved; inside a process the best of five rounds, across processes the median.  Prints
nanoseconds per call of each method (a perf_counter pair around each, the same in every
checkout) and the CPU time of the whole loop per drifter and step; the last column is each
checkout's against the first (this one).  docs/performance.md records it; not run by the tests.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]

WORKER = r'''
import json, sys, time
sys.path.insert(0, __CODE__)
from fmus.drifter.drifters_drifter import Drifter
from fmus.wave_field.drifters_wave_field import WaveField
from orchestrator import mission

m = mission.load(__MISSION__)
w, dt = m.wave, m.simulation.step

def made(cls, **parameters):
    s = cls(instance_name="bench")
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    for name, value in parameters.items():
        setattr(s, name, float(value))
    s.exit_initialization_mode()
    return s

fleet = [(made(WaveField, H=w.H, alpha=w.alpha, k=w.k, omega=w.omega, phi=w.phi),
          made(Drifter, H=w.H, x0=d.x, z0=d.z)) for d in m.drifters]
FLOW = ("fx", "fz", "dfx_dx", "dfx_dz", "dfx_dt", "dfz_dx", "dfz_dz", "dfz_dt",
        "t_sample", "x_sample", "z_sample")
step = [0]

def round_(steps):
    spent = {"ocean refresh": 0.0, "drifter refresh": 0.0, "drifter advance": 0.0}
    pc = time.perf_counter
    cpu = time.process_time()
    for _ in range(steps):
        i = step[0]
        step[0] += 1
        u = 0.01 * ((i % 7) - 3)
        for ocean, drifter in fleet:
            t = drifter._time  # the time both slaves' doStep made (the stamps then match)
            ocean.x, ocean.z, ocean._time = drifter.x, drifter.z, t
            a = pc(); ocean.refresh(); b = pc()
            for name in FLOW:
                setattr(drifter, name, getattr(ocean, name))
            drifter.u = u
            c = pc(); drifter.refresh(); d = pc()
            e = pc(); drifter.advance(t, dt); f = pc()
            drifter._time = t + dt
            spent["ocean refresh"] += b - a
            spent["drifter refresh"] += d - c
            spent["drifter advance"] += f - e
    spent["whole loop (CPU)"] = time.process_time() - cpu
    return {k: v / (steps * len(fleet)) for k, v in spent.items()}

rounds = [round_(__STEPS__) for _ in range(5)]
print(json.dumps({k: min(r[k] for r in rounds) for k in rounds[0]}))
'''


def run(code_dir: str, mission_path: str, steps: int) -> dict:
    code = (WORKER.replace("__CODE__", repr(code_dir)).replace("__MISSION__", repr(mission_path))
            .replace("__STEPS__", str(steps)))
    res = subprocess.run(["taskset", "-c", "0", sys.executable, "-c", code], cwd=code_dir,
                         capture_output=True, text=True, timeout=3600)
    if res.returncode != 0:
        raise SystemExit(f"{code_dir}: exit {res.returncode}: {res.stderr[-600:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", default=str(ROOT / "examples" / "fig2_rendezvous.toml"))
    ap.add_argument("--steps", type=int, default=5000, help="steps per round")
    ap.add_argument("--repeat", type=int, default=5, help="processes per checkout")
    ap.add_argument("--code-dir", action="append", default=[],
                    help="another checkout (orchestrator/ and fmus/) to run as well")
    args = ap.parse_args(argv)
    dirs = [str(ROOT), *args.code_dir]
    rows = {d: [] for d in dirs}
    for _ in range(args.repeat):  # interleaved: the machine's load hits every checkout alike
        for d in dirs:
            rows[d].append(run(d, args.mission, args.steps))
    keys = list(rows[dirs[0]][0])
    print(f"{pathlib.Path(args.mission).name}: ns per call, median over {args.repeat} processes "
          f"of the best of 5 rounds of {args.steps} steps; " + ", ".join(
              f"[{i}] {d}" for i, d in enumerate(dirs)))
    for key in keys:
        cells = [statistics.median(r[key] for r in rows[d]) * 1e9 for d in dirs]
        print(f"  {key:20s}" + "".join(f"{c:9.0f}" for c in cells)
              + "".join(f"{c / cells[0]:8.2f}x" for c in cells[1:]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
