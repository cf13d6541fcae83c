"""Our FMUs never crash a host: at exit in any host, or when the host's Python lacks numpy.

pythonfmu 0.7's own binary aborts hosts at exit depending on the heap layout, and fails silently
without numpy; `drifters build` puts our own export library into every FMU
(orchestrator/export_library.py, docs/foreign_fmus.md "The export library").  Each test runs the
host in a fresh process at several path lengths (the abort depended on them; the full sweeps,
with pythonfmu's own binary for comparison, are `make hosts`).
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from orchestrator import export_library

sys.path.insert(0, str(Path(__file__).resolve().parent))
import host_exits  # noqa: E402

needs_libpython = pytest.mark.skipif(host_exits.libpython() is None,
                                     reason="no shared libpython: a C host cannot load the FMU")
needs_toolchain = pytest.mark.skipif(shutil.which("gcc") is None,
                                     reason="no gcc: the FMUs carry pythonfmu's own binary")


@needs_toolchain
def test_build_puts_our_export_library_into_every_fmu(fmus):
    for path in fmus.values():
        assert export_library.is_ours(path), path
    assert not export_library.is_ours(host_exits.with_binary(
        fmus["drifter"], host_exits.wheel_binary(), Path(str(fmus["drifter"]) + ".wheel.fmu")))


@needs_toolchain
def test_the_library_is_compiled_once_and_cached(fmus):
    first = export_library.library()
    assert first is not None and first.exists()
    mtime = first.stat().st_mtime_ns
    assert export_library.library() == first and first.stat().st_mtime_ns == mtime


@needs_toolchain
def test_the_cached_library_is_compiled_from_the_bytes_its_key_hashes(tmp_path, monkeypatch):
    """A source edited while the build runs must not land under the old source's key: gcc
    compiles the snapshot that was hashed.  A copy of the sources is edited on disk once the
    key is taken; the binary still holds the hashed fmi2.c's marker."""
    native = tmp_path / "native"
    shutil.copytree(export_library.NATIVE, native)
    monkeypatch.setattr(export_library, "NATIVE", native)
    real_compile = export_library._compile

    def compile_after_an_edit(*args):
        fmi2 = native / "fmi2.c"
        fmi2.write_bytes(fmi2.read_bytes().replace(export_library.MARKER, b"an edited tree"))
        return real_compile(*args)

    monkeypatch.setattr(export_library, "_compile", compile_after_an_edit)
    built = export_library.library(cache=tmp_path / "cache")
    assert built is not None
    assert export_library.MARKER in built.read_bytes()
    assert b"an edited tree" not in built.read_bytes()


def test_without_a_compiler_the_build_keeps_the_wheels_binary_with_one_warning(
        monkeypatch, caplog, tmp_path):
    monkeypatch.setattr(export_library.shutil, "which", lambda tool: None)
    with caplog.at_level("WARNING"):
        assert export_library.library(cache=tmp_path) is None
    assert len(caplog.records) == 1 and "no gcc" in caplog.records[0].getMessage()
    assert not any(tmp_path.iterdir())


@pytest.fixture(scope="module")
def c_host(tmp_path_factory) -> Path:
    return host_exits.build_c_host(tmp_path_factory.mktemp("c_host"))


@needs_libpython
@needs_toolchain
def test_c_host_without_the_work_around_exits_cleanly_at_every_path_length(c_host, fmus):
    """Where pythonfmu's binary aborts depends on the FMU's contents too: windows of 5-8
    consecutive extraction path lengths (50-54 for one build, 26-33 for the next, out of 26-85);
    every third length from 18 to 63 meets any such window."""
    work = Path(tempfile.mkdtemp(prefix="hx", dir="/tmp"))  # short: the lengths are total
    try:
        results = {n: host_exits.run_c_host(c_host, fmus["wave_field"], work, n)
                   for n in range(18, 64, 3)}
    finally:
        shutil.rmtree(work, ignore_errors=True)
    bad = {n: (host_exits.outcome(r), r.stderr[-200:]) for n, r in results.items()
           if r.returncode != 0}
    assert not bad
    assert all(len(r.stdout.splitlines()) == 9 for r in results.values())  # it did run


@needs_toolchain
def test_a_host_python_without_numpy_gets_null_and_a_logged_reason(fmus):
    run = host_exits.run_without_numpy(fmus["drifter"])
    assert run.returncode == 0, (host_exits.outcome(run), run.stderr[-500:])
    assert "INSTANCE NULL" in run.stdout
    log = [line for line in run.stdout.splitlines() if line.startswith("LOG")]
    assert log and log[0].startswith("LOG 3 ")  # fmi2Error, although logging was off
    assert "No module named 'numpy'" in run.stdout


@needs_toolchain
def test_calls_on_a_failed_instance_get_fmi2error_not_a_signal(fmus):
    """ecos ignores a NULL from fmi2Instantiate and calls on: the NULL instance gets fmi2Error."""
    code = host_exits.NO_NUMPY_HOST + r"""
lib.fmi2SetupExperiment.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_double,
                                    ctypes.c_double, ctypes.c_int, ctypes.c_double]
lib.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
print("STATUS", lib.fmi2SetupExperiment(None, 0, 0.0, 0.0, 0, 0.0),
      lib.fmi2EnterInitializationMode(None), lib.fmi2DoStep(None, 0.0, 0.1, 1),
      lib.fmi2Terminate(None), flush=True)
lib.fmi2FreeInstance(None)
"""
    md = __import__("fmpy").read_model_description(str(fmus["drifter"]))
    base = Path(sys.base_prefix) / "bin" / f"python{sys.version_info.major}.{sys.version_info.minor}"
    run = subprocess.run([str(base), "-I", "-S", "-c", code, str(fmus["drifter"]), md.guid,
                          md.coSimulation.modelIdentifier], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, (host_exits.outcome(run), run.stderr[-500:])
    assert "STATUS 3 3 3 3" in run.stdout


@needs_toolchain
def test_fmpy_simulate_of_a_block_exits_cleanly_at_several_tmpdir_lengths(fmus, tmp_path):
    bad = {}
    for n in range(1, 61, 6):  # 10 lengths
        run = host_exits.run_fmpy_simulate(fmus["drifter"], tmp_path, n)
        if run.returncode != 0:
            bad[n] = (host_exits.outcome(run), run.stderr[-300:])
    assert not bad


def _ecos_or_skip():
    try:
        from orchestrator import ssp_tools

        ssp_tools.load_ecospy()
        return host_exits.ecos_executable()
    except (ImportError, SystemExit, OSError, Exception) as exc:  # noqa: BLE001 - the reason
        pytest.skip(f"the ecos command line is not usable here: {exc}")


@needs_toolchain
@needs_libpython
def test_the_ecos_command_line_runs_our_ssp_and_exits_cleanly(fmus, tmp_path):
    """``ecos simulate`` is a C++ host with no Python of its own: with the environment
    docs/hosts.md gives, it runs the exported rendezvous and writes every step's values."""
    _ecos_or_skip()
    subprocess.run([sys.executable, "-m", "orchestrator.cli", "export",
                    str(host_exits.ROOT / "examples" / "fig2_rendezvous.toml"), str(tmp_path),
                    "--fmu-dir", str(Path(fmus["drifter"]).parent)], check=True,
                   capture_output=True, cwd=host_exits.ROOT)
    ssp = tmp_path / "fig2_rendezvous.ssp"
    bad = {}
    for n in (1, 17, 33):
        run = host_exits.run_ecos_cli(ssp, tmp_path, n, stop_time=5.0)
        if run.returncode != 0:
            bad[n] = (host_exits.outcome(run), run.stderr[-300:])
    assert not bad
    rows = (tmp_path / ("e" * 33) / "fig2_rendezvous.csv").read_text().splitlines()
    assert len(rows) > 50  # 5 s at 0.1 s: the run stepped, it did not just start and stop
