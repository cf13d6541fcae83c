"""The Python a built FMU carries (orchestrator/fmu_python.py): what its slave script can import,
pythonfmu's runtime without its builder, and nothing it could ever need left out."""
from __future__ import annotations

import io
import subprocess
import sys
import zipfile

from orchestrator import fmu_python


def test_the_kept_modules_are_what_any_import_statement_reaches():
    sources = {
        "stub": b"from core.block.slave import Slave\n",
        "core": b"",
        "core.block": b"",
        "core.block.slave": b"from ..model import used\nimport pythonfmu\n"
                            b"def later():\n    from ..model.lazy import f\n",
        "core.model": b"",
        "core.model.used": b"from . import helper\n",
        "core.model.helper": b"",
        "core.model.lazy": b"from .deep import g\n",
        "core.model.deep": b"",
        "core.model.unused": b"from . import helper\n",
        "pythonfmu": b"from .fmi2slave import Fmi2Slave\nfrom .builder import FmuBuilder\n",
        "pythonfmu.fmi2slave": b"",
        "pythonfmu.builder": b"import argparse\nfrom .osutil import x\n",
        "pythonfmu.osutil": b"",
    }
    kept = fmu_python.kept_modules(sources, "stub")
    assert kept == {"stub", "core", "core.block", "core.block.slave", "core.model",
                    "core.model.used", "core.model.helper", "core.model.lazy", "core.model.deep",
                    "pythonfmu", "pythonfmu.fmi2slave"}


def test_pythonfmus_init_loses_exactly_its_builders_import():
    source = (b'from ._version import __version__\nfrom .builder import FmuBuilder\n'
              b'from .enums import Fmi2Causality, Fmi2Initial,\\\n    Fmi2Variability\n'
              b'from .fmi2slave import Fmi2Slave\n')
    assert fmu_python.without_builder(source) == (
        b'from ._version import __version__\n'
        b'from .enums import Fmi2Causality, Fmi2Initial,\\\n    Fmi2Variability\n'
        b'from .fmi2slave import Fmi2Slave\n')


def _python(fmu) -> set[str]:
    """Every Python source the FMU carries, those in its packages' zip as resources/<name>."""
    with zipfile.ZipFile(fmu) as z:
        names = {n for n in z.namelist() if n.startswith("resources/") and n.endswith(".py")}
        with zipfile.ZipFile(io.BytesIO(z.read(f"resources/drifters_{fmu.stem}.zip"))) as p:
            names |= {f"resources/{n}" for n in p.namelist() if n.endswith(".py")}
    return names


def test_a_built_fmu_carries_no_builder_and_only_its_blocks_model(fmus):
    wave = _python(fmus["wave_field"])
    controller = _python(fmus["controller"])
    for names in (wave, controller):
        assert "resources/pythonfmu/fmi2slave.py" in names
        assert not any(n.startswith(("resources/pythonfmu/builder", "resources/pythonfmu/csv",
                                     "resources/pythonfmu/deploy", "resources/pythonfmu/__main__"))
                       for n in names)
    # the ocean block estimates nothing: no estimation package in its FMU; the controller's has it
    assert not any("/estimation/" in n for n in wave)
    assert any("/model/estimation/estimator.py" in n for n in controller)


HOST = """
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
out = []
for path in sys.argv[1:]:
    folder = extract(path)
    md = read_model_description(path)
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder, instanceName="a",
                  modelIdentifier=md.coSimulation.modelIdentifier)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 0.1)
    s.terminate()
import pythonfmu
print("/resources/drifters_" in pythonfmu.__file__ and ".zip/pythonfmu/" in pythonfmu.__file__,
      "pythonfmu.builder" in sys.modules, "argparse" in sys.modules)
"""


def test_the_fmus_run_on_their_own_pythonfmu_runtime(fmus):
    """In a host that never imported pythonfmu, the FMUs import their own copy of its runtime
    (not the builder, nor argparse behind it) and step."""
    res = subprocess.run([sys.executable, "-c", HOST, *map(str, fmus.values())],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split()[-3:] == ["True", "False", "False"], res.stdout


STUB_AGAIN = """
import sys
sys.path.insert(0, sys.argv[1] + "/resources")
module = __import__(sys.argv[2])
exec(compile(open(module.__file__).read(), module.__file__, "exec"), vars(module))  # pythonfmu's
print(sum(p.endswith(sys.argv[2] + ".zip") for p in sys.path))                    # binary does
"""


def test_a_host_extracts_a_handful_of_files_and_the_script_adds_its_zip_once(fmus, tmp_path):
    for block, fmu in fmus.items():
        with zipfile.ZipFile(fmu) as z:
            assert len(z.namelist()) <= 10, z.namelist()  # was 57-113
            z.extractall(tmp_path / block)
        script = f"drifters_{block}"
        res = subprocess.run([sys.executable, "-c", STUB_AGAIN, str(tmp_path / block), script],
                             capture_output=True, text=True, timeout=120)
        assert res.returncode == 0, res.stderr
        assert res.stdout.split()[-1] == "1", res.stdout
