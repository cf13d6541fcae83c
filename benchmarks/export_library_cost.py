"""What our export library (fmus/native/) costs per call, against the pythonfmu 0.7 build it
replaced and against a C FMU that does nothing, all timed in this one run.

    python benchmarks/export_library_cost.py [--repeats 5] [--stop-time 600] [--no-write]

- Fig. 2 stepping: our master on examples/fig2_rendezvous.toml (``run.ours_fig2``, stop time
  shortened), microseconds per FMU step, on the block FMUs carrying our library and on copies
  carrying the pythonfmu 0.7.0 build with the project's two patches (compiled here from the last
  revision that held them, for this measurement only; needs g++ and patch).  Alternating fresh
  processes (the two sets of FMUs have the same module names); the ratio ours / old is the
  median of the pairs' ratios.
- Per call: fmi2GetReal of one value and fmi2DoStep of a slave whose do_step does nothing,
  through a ctypes.PyDLL view (our master's calling convention), for our library, the old build
  and a C FMU whose functions return at once (the floor: ctypes' own cost); and on the wave
  field block (a project slave: our library's direct path, fmus/native/direct.c), a get of one
  fresh output, a set of its two inputs and a doStep, for our library and the old build.
  Interleaved rounds in one process; nanoseconds per call, medians.

Writes ``export_library`` into benchmarks/results.json.  Never run by the tests.

    python benchmarks/export_library_cost.py --baseline-fmus OTHER/build/fmus [--repeats 5]

measures instead this tree's FMUs against another tree's (a checkout of an earlier revision,
built there), each on its own library and slave code, in alternating fresh processes: Fig. 2
stepping (us per FMU step, wall and CPU), and per call on the wave field (a get of one fresh
output, a set of its two inputs, a doStep) and on the controller (a set of its every Real
input, a get of its every Real output, fresh; ns per call).  Medians of the repeats; writes
``export_library_before_after``.
"""
from __future__ import annotations

import argparse
import ctypes
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve()
ROOT = HERE.parents[1]
OLD_PATCH = "fmus/native/pythonfmu-0.7-fast.patch"  #: present in the old build's last revision

EMPTY_SLAVE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class EmptySlave(Fmi2Slave):
    """One output, a step that does nothing: what the library itself costs per call."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 1.0
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.continuous))

    def do_step(self, current_time, step_size):
        return True
'''

NOTHING_C = r'''
#include <stddef.h>
typedef void *C;
C fmi2Instantiate(const char *a, int b, const char *c, const char *d, const void *e, int f, int g)
{ (void)a; (void)b; (void)c; (void)d; (void)e; (void)f; (void)g; static int x; return &x; }
int fmi2GetReal(C c, const unsigned *vr, size_t n, double *v)
{ (void)c; (void)vr; for (size_t i = 0; i < n; ++i) v[i] = 1.0; return 0; }
int fmi2DoStep(C c, double t, double h, int no) { (void)c; (void)t; (void)h; (void)no; return 0; }
'''


def old_library(tmp: Path) -> Path:
    """The pythonfmu 0.7.0 build with the exit and fast patches, from the last revision that
    held them."""
    gone = subprocess.run(["git", "log", "-1", "--format=%H", "--diff-filter=D", "--", OLD_PATCH],
                          capture_output=True, text=True, cwd=ROOT, check=True).stdout.strip()
    rev = f"{gone}^" if gone else "HEAD"
    src = tmp / "old"
    src.mkdir()
    archive = subprocess.run(["git", "archive", rev, "fmus/native"], capture_output=True,
                             cwd=ROOT, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    native = src / "fmus" / "native"
    tree = native / "pythonfmu-0.7.0"
    for patch in ("pythonfmu-0.7-exit.patch", "pythonfmu-0.7-fast.patch"):
        subprocess.run(["patch", "-p1", "--quiet", "-i", str(native / patch)], cwd=tree, check=True)
    import sysconfig

    out = tmp / "libold.so"
    subprocess.run(["g++", "-std=c++17", "-O2", "-fPIC", "-shared", "-pthread", "-DPy_LIMITED_API",
                    "-I", str(tree / "src"), "-I", sysconfig.get_paths()["include"], "-o", str(out),
                    str(tree / "src/pythonfmu/fmi2.cpp"),
                    str(tree / "src/pythonfmu/PySlaveInstance.cpp")], check=True)
    return out


# -- Fig. 2 stepping -------------------------------------------------------------------------------

def fig2_worker(fmu_dir: str, stop_time: float) -> dict:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    sys.path.insert(0, str(ROOT))
    import run as bench
    from orchestrator import mission

    fmus = {r: Path(fmu_dir) / f"{r}.fmu" for r in ("wave_field", "drifter", "controller")}
    m = mission.load(ROOT / "examples" / "fig2_rendezvous.toml",
                     [f"simulation.stop_time={stop_time}"])
    r = bench.ours_fig2(m, fmus)
    return {"us": r["us"], "us_cpu": r["us_cpu"], "meeting_point": r["meeting_point"]}


def _fresh(args: list[str]) -> dict:
    out = subprocess.run([sys.executable, str(HERE), *args], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    return json.loads(out.stdout.strip().splitlines()[-1])


# -- per call --------------------------------------------------------------------------------------

LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_char_p)


class Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOGGER), ("allocate", ctypes.c_void_p), ("free", ctypes.c_void_p),
                ("step_finished", ctypes.c_void_p), ("env", ctypes.c_void_p)]


def _instance(lib_path: Path, resources: Path | None, keep: list):
    """A PyDLL on the library and an instance of its slave (or of the C FMU)."""
    lib = ctypes.PyDLL(str(lib_path))
    lib.fmi2Instantiate.restype = ctypes.c_void_p
    libc = ctypes.CDLL(None)
    cb = Callbacks(LOGGER(lambda *a: None), ctypes.cast(libc.calloc, ctypes.c_void_p).value,
                   ctypes.cast(libc.free, ctypes.c_void_p).value, None, None)
    keep.append(cb)
    uri = (resources.as_uri() if resources else "file:///").encode()
    c = lib.fmi2Instantiate(b"bench", 1, b"", uri, ctypes.byref(cb), 0, 0)
    assert c, f"{lib_path}: fmi2Instantiate returned NULL"
    return lib, ctypes.c_void_p(c)


def _per_call(lib, c, n: int) -> tuple[float, float]:
    vr, out = (ctypes.c_uint * 1)(0), (ctypes.c_double * 1)()
    one, t, h, yes = ctypes.c_size_t(1), ctypes.c_double(0.0), ctypes.c_double(0.1), ctypes.c_int(1)
    get, step = lib.fmi2GetReal, lib.fmi2DoStep
    start = time.perf_counter()
    for _ in range(n):
        get(c, vr, one, out)
    mid = time.perf_counter()
    for _ in range(n):
        step(c, t, h, yes)
    end = time.perf_counter()
    assert out[0] == 1.0
    return 1e9 * (mid - start) / n, 1e9 * (end - mid) / n


def _block_per_call(lib, c, vrs: dict, n: int) -> tuple[float, float, float]:
    """A project block (the wave field, lazy outputs): a get of one output already fresh, a set
    of its two inputs, a doStep; ns per call."""
    one, two = (ctypes.c_uint * 1)(vrs["fx"]), (ctypes.c_uint * 2)(vrs["x"], vrs["z"])
    out, xz = (ctypes.c_double * 1)(), (ctypes.c_double * 2)(10.0, -40.0)
    n1, n2 = ctypes.c_size_t(1), ctypes.c_size_t(2)
    t, h, yes = ctypes.c_double(0.0), ctypes.c_double(0.1), ctypes.c_int(1)
    get, set_, step = lib.fmi2GetReal, lib.fmi2SetReal, lib.fmi2DoStep
    assert get(c, one, n1, out) == 0  # refreshed once: the gets below read fresh values
    start = time.perf_counter()
    for _ in range(n):
        get(c, one, n1, out)
    a = time.perf_counter()
    for _ in range(n):
        set_(c, two, n2, xz)
    b = time.perf_counter()
    for _ in range(n):
        step(c, t, h, yes)
    end = time.perf_counter()
    return 1e9 * (a - start) / n, 1e9 * (b - a) / n, 1e9 * (end - b) / n


def _initialised(lib, c):
    zero, no = ctypes.c_double(0.0), ctypes.c_int(0)
    for status in (lib.fmi2SetupExperiment(c, no, zero, zero, no, zero),
                   lib.fmi2EnterInitializationMode(c), lib.fmi2ExitInitializationMode(c)):
        assert status == 0, status
    return c


def per_call(tmp: Path, old: Path, repeats: int, n: int = 100_000, block: Path | None = None
             ) -> dict:
    from pythonfmu.builder import FmuBuilder

    sys.path.insert(0, str(ROOT))
    from orchestrator import export_library

    script = tmp / "drifters_empty_slave.py"
    script.write_text(EMPTY_SLAVE)
    fmu = Path(FmuBuilder.build_FMU(script, dest=tmp))
    unzip = tmp / "empty"
    import zipfile

    zipfile.ZipFile(fmu).extractall(unzip)
    nothing = tmp / "nothing.so"
    (tmp / "nothing.c").write_text(NOTHING_C)
    subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-o", str(nothing), str(tmp / "nothing.c")],
                   check=True)
    keep: list = []
    variants = {}
    for name, lib in (("ours", export_library.library()), ("old", old)):
        copy = tmp / f"{name}.so"  # one file per variant: dlopen would share one path's handle
        shutil.copy(lib, copy)  # (a block's instance below shares its variant's handle)
        variants[name] = _instance(copy, unzip / "resources", keep)
    variants["c_nothing"] = _instance(nothing, None, keep)
    blocks = {}
    if block is not None:  # the wave field block, on each library
        from fmpy import read_model_description

        zipfile.ZipFile(block).extractall(tmp / "block")
        vrs = {v.name: v.valueReference
               for v in read_model_description(str(block)).modelVariables}
        for name in ("ours", "old"):
            lib, _ = variants[name]
            blocks[name] = (lib, _initialised(lib, _instance(tmp / f"{name}.so",
                                                             tmp / "block" / "resources",
                                                             keep)[1]))
    rows, block_rows = [], []
    for _ in range(repeats):
        rows.append({k: _per_call(lib, c, n) for k, (lib, c) in variants.items()})
        block_rows.append({k: _block_per_call(lib, c, vrs, n) for k, (lib, c) in blocks.items()})
    med = lambda k, i: statistics.median(r[k][i] for r in rows)  # noqa: E731
    ns = {k: {"get_real_1": med(k, 0), "do_step_empty": med(k, 1)} for k in variants}
    calls = ("get_real_1", "set_real_2", "do_step")
    block_ns = {k: {call: statistics.median(r[k][i] for r in block_rows)
                    for i, call in enumerate(calls)} for k in blocks}
    return {
        "ns_per_call": ns,
        "ratios": {
            f"{call}_{a}_over_{b}": statistics.median(r[a][i] / r[b][i] for r in rows)
            for i, call in enumerate(("get_real_1", "do_step_empty"))
            for a, b in (("ours", "old"), ("ours", "c_nothing"), ("old", "c_nothing"))},
        "wave_field_ns_per_call": block_ns,
        "wave_field_ours_over_old": {
            call: statistics.median(r["ours"][i] / r["old"][i] for r in block_rows)
            for i, call in enumerate(calls)} if blocks else {},
        "calls_per_round": n,
    }


def _controller_per_call(lib, c, md, n: int) -> tuple[float, float]:
    """The controller (the widest interface in Fig. 2): a set of every Real input, a get of
    every Real output already fresh; ns per call."""
    ins = [v.valueReference for v in md.modelVariables
           if v.causality == "input" and v.type == "Real"]
    outs = [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type == "Real"]
    vin, vout = (ctypes.c_uint * len(ins))(*ins), (ctypes.c_uint * len(outs))(*outs)
    values, out = (ctypes.c_double * len(ins))(*[0.0] * len(ins)), (ctypes.c_double * len(outs))()
    nin, nout = ctypes.c_size_t(len(ins)), ctypes.c_size_t(len(outs))
    get, set_ = lib.fmi2GetReal, lib.fmi2SetReal
    assert set_(c, vin, nin, values) == 0 and get(c, vout, nout, out) == 0  # now fresh
    start = time.perf_counter()
    for _ in range(n):
        get(c, vout, nout, out)
    mid = time.perf_counter()
    for _ in range(n):
        set_(c, vin, nin, values)
    end = time.perf_counter()
    assert get(c, vout, nout, out) == 0  # (the sets left the outputs stale: one refresh)
    return 1e9 * (mid - start) / n, 1e9 * (end - mid) / n


def block_worker(fmu_dir: str, n: int = 20_000, rounds: int = 15) -> dict:
    """Per call on the wave field and the controller of ``fmu_dir``, each on its own library:
    the fastest of ``rounds`` rounds of ``n`` calls (the least disturbed by other load)."""
    import zipfile

    from fmpy import read_model_description

    keep: list = []
    out = {}
    with tempfile.TemporaryDirectory(prefix="export_library_block_") as tmp:
        for block in ("wave_field", "controller"):
            fmu = Path(fmu_dir) / f"{block}.fmu"
            unzip = Path(tmp) / block
            zipfile.ZipFile(fmu).extractall(unzip)
            md = read_model_description(str(fmu))
            (lib_path,) = (unzip / "binaries" / "linux64").glob("*.so")
            lib, c = _instance(lib_path, unzip / "resources", keep)
            _initialised(lib, c)
            if block == "wave_field":
                vrs = {v.name: v.valueReference for v in md.modelVariables}
                names = ("get_real_1", "set_real_2", "do_step")
                times = [_block_per_call(lib, c, vrs, n) for _ in range(rounds)]
            else:
                names = ("get_real_outputs", "set_real_inputs")
                times = [_controller_per_call(lib, c, md, n) for _ in range(rounds)]
            out[block] = {name: min(t[i] for t in times) for i, name in enumerate(names)}
    return out


def before_after(baseline: Path, repeats: int, stop_time: float) -> dict:
    """This tree's FMUs against ``baseline``'s, alternating fresh processes."""
    sys.path.insert(0, str(ROOT))
    from orchestrator import build

    dirs = {"after": Path(build.ensure_built()["drifter"]).parent, "before": baseline}
    rows = []
    for rep in range(repeats):
        order = ("after", "before") if rep % 2 == 0 else ("before", "after")
        row = {k: {"fig2": _fresh(["--fig2-worker", str(dirs[k]), str(stop_time)]),
                   "calls": _fresh(["--block-worker", str(dirs[k])])} for k in order}
        assert row["after"]["fig2"]["meeting_point"] == row["before"]["fig2"]["meeting_point"]
        rows.append(row)
        print(f"  pair {rep + 1}/{repeats}: after {row['after']['fig2']['us_cpu']:.3f}, before "
              f"{row['before']['fig2']['us_cpu']:.3f} us CPU per FMU step", flush=True)
    med = statistics.median
    calls = {(b, c) for b, d in rows[0]["after"]["calls"].items() for c in d}
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                         cwd=baseline).stdout.strip()
    return {
        "baseline": rev or baseline.name,  # the baseline checkout's revision
        "fig2_stop_time_s": stop_time,
        "fig2_us_per_fmu_step": {k: {u: med(r[k]["fig2"][u] for r in rows) for u in
                                     ("us", "us_cpu")} for k in dirs},
        "fig2_after_over_before_cpu": med(r["after"]["fig2"]["us_cpu"]
                                          / r["before"]["fig2"]["us_cpu"] for r in rows),
        "ns_per_call": {k: {f"{b}.{c}": med(r[k]["calls"][b][c] for r in rows)
                            for b, c in sorted(calls)} for k in dirs},
        "after_over_before": {f"{b}.{c}": med(r["after"]["calls"][b][c] / r["before"]["calls"][b][c]
                                              for r in rows) for b, c in sorted(calls)},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--stop-time", type=float, default=600.0)
    parser.add_argument("--no-write", action="store_true")
    parser.add_argument("--baseline-fmus", type=Path,
                        help="another tree's built FMUs: this tree's against them")
    parser.add_argument("--fig2-worker", nargs=2, help=argparse.SUPPRESS)
    parser.add_argument("--block-worker", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.fig2_worker:
        print(json.dumps(fig2_worker(args.fig2_worker[0], float(args.fig2_worker[1]))))
        return
    if args.block_worker:
        print(json.dumps(block_worker(args.block_worker)))
        return
    if args.baseline_fmus:
        load = os.getloadavg()
        result = {**before_after(args.baseline_fmus, args.repeats, args.stop_time),
                  "load_before": load, "load_after": os.getloadavg()}
        print(json.dumps(result, indent=1))
        if not args.no_write:
            path = ROOT / "benchmarks" / "results.json"
            data = json.loads(path.read_text()) if path.exists() else {}
            data["export_library_before_after"] = result
            path.write_text(json.dumps(data, indent=2) + "\n")
        return
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "tests"))
    import host_exits
    from orchestrator import build

    load = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="export_library_cost_") as tmp:
        tmp = Path(tmp)
        old = old_library(tmp)
        fmus = build.ensure_built()
        dirs = {"ours": Path(fmus["drifter"]).parent, "old": tmp / "old_fmus"}
        dirs["old"].mkdir()
        for path in fmus.values():
            host_exits.with_binary(path, old, dirs["old"] / Path(path).name)
        pairs = []
        for rep in range(args.repeats):
            order = ("ours", "old") if rep % 2 == 0 else ("old", "ours")
            row = {k: _fresh(["--fig2-worker", str(dirs[k]), str(args.stop_time)]) for k in order}
            assert row["ours"]["meeting_point"] == row["old"]["meeting_point"], row
            pairs.append(row)
            print(f"  fig2 pair {rep + 1}/{args.repeats}: ours {row['ours']['us']:.2f}, old "
                  f"{row['old']['us']:.2f} us per FMU step", flush=True)
        calls = per_call(tmp, old, args.repeats, block=Path(fmus["wave_field"]))
    med = lambda f: statistics.median(f(r) for r in pairs)  # noqa: E731
    result = {
        "fig2_stop_time_s": args.stop_time,
        "fig2_us_per_fmu_step": {k: med(lambda r, k=k: r[k]["us"]) for k in ("ours", "old")},
        "fig2_ours_over_old": med(lambda r: r["ours"]["us"] / r["old"]["us"]),
        "fig2_ours_over_old_cpu": med(lambda r: r["ours"]["us_cpu"] / r["old"]["us_cpu"]),
        **calls,
        "load_before": load, "load_after": os.getloadavg(),
    }
    print(json.dumps({k: v for k, v in result.items()}, indent=1))
    if not args.no_write:
        path = ROOT / "benchmarks" / "results.json"
        data = json.loads(path.read_text()) if path.exists() else {}
        data["export_library"] = result
        path.write_text(json.dumps(data, indent=2) + "\n")


if __name__ == "__main__":
    main()
