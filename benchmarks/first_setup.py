"""The first Master.setup of a fresh `drifters run` process, timed inside the real command.

    python benchmarks/first_setup.py [MISSION]      # prints one JSON line

Runs ``drifters run MISSION --set simulation.stop_time=1`` (default examples/fig2.toml) in this
process, into a temporary folder, with ``Master.setup`` wrapped by a timer: the figure includes
everything the command's set-up pays once per process (importing fmpy and lxml, the FMUs'
bundled modules), which the fleet benchmark's warm-up takes out of its own set-up figure.
Called by ``benchmarks/run.py`` in a new process per repeat; never by the tests.
"""
from __future__ import annotations

import contextlib
import io
import json
import pathlib
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(mission: str) -> dict:
    from orchestrator import cli
    from orchestrator.master import Master

    timed = {}
    setup = Master.setup

    def timed_setup(self, *args, **kwargs):
        fmpy_before = "fmpy" in sys.modules
        t0 = time.perf_counter()
        try:
            return setup(self, *args, **kwargs)
        finally:
            timed.update(setup_ms=1e3 * (time.perf_counter() - t0),
                         instances=len(self.system.instances), fmpy_imported_before=fmpy_before)

    Master.setup = timed_setup
    with tempfile.TemporaryDirectory(prefix="drifters_first_setup_") as out, \
            contextlib.redirect_stdout(io.StringIO()):
        code = cli.main(["run", mission, "--out", out, "--set", "simulation.stop_time=1"])
    if code != 0 or not timed:
        raise SystemExit(f"first_setup: drifters run {mission} exited {code}")
    return {**timed, "setup_ms_per_instance": timed["setup_ms"] / timed["instances"]}


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1] if len(sys.argv) > 1 else str(ROOT / "examples" / "fig2.toml"))))
