"""What `drifters build` puts in each FMU so that set-up does less: bundled bytecode."""
from __future__ import annotations

import importlib.util
import subprocess
import sys
import zipfile
from pathlib import Path

from fmpy import extract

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
