"""What `drifters build` puts in and next to each FMU so that set-up does less: bundled bytecode
and a record of the full validation."""
from __future__ import annotations

import importlib.util
import subprocess
import sys
import zipfile
from pathlib import Path

from fmpy import extract

from fmu_surgery import altered
from orchestrator import contract, validated

# Imports the controller's bundled modules from an extracted FMU and prints every file the import
# had to compile (a .pyc that is missing, or rejected, makes importlib compile the source).
IMPORT_AND_LIST_COMPILES = r"""
import builtins, sys
resources = sys.argv[1]
compiled = []
real = builtins.compile
def spy(source, filename, *args, **kwargs):
    if str(filename).startswith(resources):
        compiled.append(str(filename))
    return real(source, filename, *args, **kwargs)
builtins.compile = spy
sys.path.insert(0, resources)
import drifters_controller_core.slave as slave
print(getattr(slave, "EDITED", None))
print("\n".join(compiled))
"""


def _bundled_sources(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as z:
        return {n: z.read(n) for n in z.namelist() if n.startswith("resources/") and n.endswith(".py")}


def test_every_bundled_module_ships_hash_checked_bytecode_of_its_source(fmus):
    for fmu in fmus.values():
        sources = _bundled_sources(fmu)
        assert any(n.endswith("_core/physics.py") for n in sources)
        assert any(n.startswith("resources/pythonfmu/") for n in sources)
        with zipfile.ZipFile(fmu) as z:
            for name, source in sources.items():
                pyc = z.read(Path(importlib.util.cache_from_source(name)).as_posix())
                assert pyc[:4] == importlib.util.MAGIC_NUMBER, name
                assert int.from_bytes(pyc[4:8], "little") == 0b11, name  # hash-based, checked
                assert pyc[8:16] == importlib.util.source_hash(source), name


def _import_from(resources: Path) -> list[str]:
    res = subprocess.run([sys.executable, "-c", IMPORT_AND_LIST_COMPILES, str(resources)],
                         capture_output=True, text=True, check=True)
    return [line for line in res.stdout.splitlines() if line]


def test_the_import_uses_the_bytecode_and_recompiles_an_edited_module(fmus, tmp_path):
    unzipdir = Path(extract(str(fmus["controller"]), unzipdir=tmp_path / "fmu"))
    resources = unzipdir / "resources"
    edited, *compiled = _import_from(resources)
    assert edited == "None" and compiled == []  # fresh files, new mtimes: nothing compiled

    slave = resources / "drifters_controller_core" / "slave.py"
    slave.write_text(slave.read_text() + "\nEDITED = 1\n")
    edited, *compiled = _import_from(resources)
    assert edited == "1"  # the stale .pyc was not used
    assert [Path(c).name for c in compiled] == ["slave.py"]


# -- the build's validation record (orchestrator/validated.py) -------------------------------------

def _copy(fmu: Path, folder: Path, with_record: bool) -> Path:
    folder.mkdir()
    (folder / fmu.name).write_bytes(fmu.read_bytes())
    if with_record:
        (folder / (fmu.name + ".validated")).write_bytes(validated.record_path(fmu).read_bytes())
    return folder / fmu.name


def test_a_build_record_lets_the_check_skip_fmpys_validation_only(fmus, tmp_path, monkeypatch):
    import fmpy.validation

    calls = []
    monkeypatch.setattr(fmpy.validation, "validate_fmu",
                        lambda path: calls.append(path) or ["(fmpy ran)"])
    recorded = _copy(fmus["wave_field"], tmp_path / "recorded", with_record=True)
    bare = _copy(fmus["wave_field"], tmp_path / "bare", with_record=False)
    assert contract.check(recorded, "wave_field") == [] and calls == []
    assert contract.check(bare, "wave_field") == [
        "wave_field block wave_field.fmu: fmpy validation: (fmpy ran)"] and calls == [str(bare)]
    # the contract's own checks still run on a recorded FMU
    assert any("variable x0: missing" in p for p in contract.check(recorded, "drifter"))


def test_a_record_does_not_cover_a_changed_description(fmus, tmp_path):
    ours = fmus["wave_field"]
    bad = tmp_path / ours.name
    altered(ours, bad, lambda xml: xml.replace("<fmiModelDescription", '<fmiModelDescription bogus="1"', 1))
    (tmp_path / (ours.name + ".validated")).write_bytes(validated.record_path(ours).read_bytes())
    problems = contract.check(bad, "wave_field")
    assert problems and all("fmpy validation" in p and "bogus" in p for p in problems), problems
    assert contract.check(ours, "wave_field") == []
