"""Where a whole process's time goes, ours against ecos, each pinned to one CPU.

    python benchmarks/startup_cost.py [MISSION] [--repeat N] [--code-dir DIR ...]

For MISSION (default examples/fig2_rendezvous.toml), in fresh processes under ``taskset -c 0``,
interleaved, N times (median): our master (``cosim.simulate`` on the mission) and ecos (ecospy
on the mission's SSP export), each for the whole mission and for one step (what the process
costs besides stepping); and for ours a wall clock per phase, by timers wrapped around the
functions of each phase: interpreter start, imports, ``ensure_built``, the contract check,
extraction, loading, instantiation (the FMUs' own imports and the slaves' ``__init__``), start
values, compiling the schedule, stepping, closing (removing the extracted folders) and the
interpreter's exit; then a second set-up in the same process (what every mission after the first
costs in a sweep worker; left out of the whole process's figure).  ``--code-dir`` runs ours from other checkouts as well (each holding
``orchestrator/``, ``fmus/`` and a ``build/`` of its FMUs), interleaved with this one: a before
and after in one run.  Prints a table, and the CPU time (user + system, from ``wait4``; ours
without the second mission) of the best process of each: on a loaded machine the wall ratio
wanders, the CPU-time ratio holds.  docs/performance.md records it.

Each checkout's bytecode is compiled first (as ``benchmarks/run.py`` does): an installed package
has it and a first run writes it, but a shell with PYTHONDONTWRITEBYTECODE set (this machine's)
would otherwise compile the ~60 package modules a run imports in every process, a cost no
user's second run pays (the FMUs carry their own bytecode, ``orchestrator/fmu_bytecode.py``).
Then one untimed one-step process per checkout finds what a first run leaves behind (its FMUs
built, the model descriptions' cache written, ``orchestrator/description_cache.py``).
"""
from __future__ import annotations

import argparse
import compileall
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator import build, mission, ssp  # noqa: E402

#: ours in a fresh process, with a timer around each phase's function; prints one JSON line
OURS = r'''
import json, sys, time
T = {"start": time.time()}
spent = {}
def timed(owner, name, label):
    f = getattr(owner, name)
    def w(*a, **k):
        t = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            spent[label] = spent.get(label, 0.0) + time.perf_counter() - t
    setattr(owner, name, w)
from orchestrator import cosim, mission
T["imported"] = time.time()
from orchestrator import contract, fmi, fmu_images, master
timed(cosim, "blocks_for", "ensure_built")
timed(contract, "examine", "contract check")
timed(fmi, "extract", "extraction")
timed(fmu_images.FMUImage, "new_slave", "loading the libraries")
timed(fmu_images.LiveInstance, "instantiate", "instantiation")
timed(master.Master, "_initialise", "start values")
timed(master.Master, "_resolve", "compiling the schedule")
timed(master.Master, "setup", "set-up")
timed(master.Master, "run", "stepping")
timed(master.Master, "close", "close")
m = mission.load(__MISSION__, __OVERRIDES__)
T["loaded"] = time.time()
r = cosim.simulate(m, None)
assert r.error is None, r.error
T["simulated"] = time.time()
P = {"simulated": time.process_time()}
first = dict(spent)
spent.clear()
one = mission.load(__MISSION__, ["simulation.stop_time=%r" % m.simulation.step])
cosim.simulate(one, None)  # a second mission in the same process: its set-up
T["done"] = time.time()
P["done"] = time.process_time()
print(json.dumps({"T": T, "P": P, "first": first, "again": spent,
                  "instances": 3 * len(m.drifters)}))
'''
ECOS = ("from orchestrator import ssp_tools; "
        "ssp_tools.run_ecos({ssp!r}, {h!r}, {T!r})")
ORDER = ("interpreter start", "imports", "ensure_built", "contract check", "extraction",
         "loading the libraries", "instantiation", "start values", "compiling the schedule",
         "set-up", "stepping", "close", "exit", "whole")


def _pinned(code: str, cwd) -> tuple[float, float, str, float]:
    """(start, end, last stdout line, CPU time: the process's user + system)."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.time()
        proc = subprocess.Popen(["taskset", "-c", "0", sys.executable, "-c", code], cwd=cwd,
                                stdout=out, stderr=err, text=True)
        _, status, usage = os.wait4(proc.pid, 0)
        t1 = time.time()
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0), err.seek(0)
        if proc.returncode != 0:
            raise SystemExit(f"{code[:60]}...: exit {proc.returncode}: {err.read()[-600:]}")
        lines = out.read().strip().splitlines() or [""]
    return t0, t1, lines[-1], usage.ru_utime + usage.ru_stime


def ours(cwd, mission_path: str, overrides) -> dict:
    code = OURS.replace("__MISSION__", repr(mission_path)).replace("__OVERRIDES__",
                                                                     repr(list(overrides)))
    t0, t1, line, cpu = _pinned(code, cwd)
    out = json.loads(line)
    T, first, P = out["T"], out["first"], out["P"]
    row = {"interpreter start": T["start"] - t0, "imports": T["imported"] - T["start"],
           **first, "exit": t1 - T["done"],
           "whole": (t1 - t0) - (T["done"] - T["simulated"]),  # without the second mission
           "cpu": cpu - (P["done"] - P["simulated"])}
    row["setup_ms_per_instance"] = 1e3 * first["set-up"] / out["instances"]
    row["again_setup_ms_per_instance"] = 1e3 * out["again"]["set-up"] / out["instances"]
    row["instantiation_ms_per_instance"] = 1e3 * first["instantiation"] / out["instances"]
    row["again_instantiation_ms_per_instance"] = (1e3 * out["again"]["instantiation"]
                                                  / out["instances"])
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mission", nargs="?",
                    default=str(ROOT / "examples" / "fig2_rendezvous.toml"))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--code-dir", action="append", default=[],
                    help="another checkout to run ours from (before/after)")
    args = ap.parse_args(argv)
    m = mission.load(args.mission)
    h, T = m.simulation.step, m.simulation.n_steps * m.simulation.step
    build.ensure_built()
    dirs = [str(ROOT), *args.code_dir]
    for d in dirs:
        for package in ("orchestrator", "fmus"):
            compileall.compile_dir(str(pathlib.Path(d) / package), quiet=1)
        # one untimed process: what a user's second run finds (a build of stale FMUs, the
        # model descriptions' cache, orchestrator/description_cache.py, where the code has one)
        ours(d, args.mission, [f"simulation.stop_time={h!r}"])
    rows = {d: {"full": [], "one step": []} for d in dirs}
    ecos = {"full": [], "one step": []}
    ecos_cpu = {"full": [], "one step": []}
    with tempfile.TemporaryDirectory(prefix="startup_cost_") as tmp:
        archive = str(ssp.export(m, tmp))
        for _ in range(args.repeat):  # interleaved: the machine's load hits every case alike
            for d in dirs:
                rows[d]["full"].append(ours(d, args.mission, ()))
                rows[d]["one step"].append(ours(d, args.mission, [f"simulation.stop_time={h!r}"]))
            for case, stop in (("full", T), ("one step", h)):
                t0, t1, _, cpu = _pinned(ECOS.format(ssp=archive, h=h, T=stop), ROOT)
                ecos[case].append(t1 - t0)
                ecos_cpu[case].append(cpu)
    load = os.getloadavg()
    med = statistics.median
    print(f"{pathlib.Path(args.mission).name}: {m.simulation.n_steps} steps, "
          f"{3 * len(m.drifters)} instances; fresh processes, taskset -c 0, median of "
          f"{args.repeat}; load average at the end {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")
    for case in ("full", "one step"):
        print(f"\n{case}: wall per phase, ms (" + ", ".join(
            f"[{i}] {d}" for i, d in enumerate(dirs)) + ")")
        for key in ORDER:
            cells = [f"{1e3 * med([r.get(key, 0.0) for r in rows[d][case]]):9.1f}"
                     for d in dirs]
            print(f"  {key:26s}" + "".join(cells))
        for key in ("setup_ms_per_instance", "instantiation_ms_per_instance",
                    "again_setup_ms_per_instance", "again_instantiation_ms_per_instance"):
            cells = [f"{med([r[key] for r in rows[d][case]]):9.2f}" for d in dirs]
            print(f"  {key:38s}" + "".join(cells))
        e = med(ecos[case])
        print(f"  ecos whole                {1e3 * e:9.1f}")
        print("  ours / ecos              " + "".join(
            f"{med([r['whole'] for r in rows[d][case]]) / e:9.3f}" for d in dirs))
        c = min(ecos_cpu[case])  # under load only the CPU time holds the ratio
        print(f"  CPU time, best of {args.repeat}: ecos {1e3 * c:.1f} ms, ours " + ", ".join(
            f"{1e3 * min(r['cpu'] for r in rows[d][case]):.1f}" for d in dirs))
        print("  ours / ecos, CPU time     " + "".join(
            f"{min(r['cpu'] for r in rows[d][case]) / c:9.3f}" for d in dirs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
