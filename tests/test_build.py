"""What `drifters build` puts next to and into each FMU so that set-up does less: a record of the
full validation (orchestrator/validated.py), and compiled bytecode (orchestrator/fmu_bytecode.py)."""
from __future__ import annotations

import importlib.util
import io
import subprocess
import sys
import zipfile
from pathlib import Path

from fmu_surgery import altered
from orchestrator import contract, validated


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


def _checked_pyc_of(pyc: bytes, source: bytes, name: str) -> None:
    assert pyc[:4] == importlib.util.MAGIC_NUMBER, name
    assert int.from_bytes(pyc[4:8], "little") == 0b11, name  # hash-based, checked
    assert pyc[8:16] == importlib.util.source_hash(source), name


def test_every_python_source_in_an_fmu_has_a_checked_hash_pyc_of_exactly_that_source(fmus):
    """The slave script's in __pycache__ beside it; the packages' in their zip, each next to its
    source (where zipimport looks)."""
    for fmu in fmus.values():
        with zipfile.ZipFile(fmu) as z:
            names = set(z.namelist())
            scripts = [n for n in names if n.startswith("resources/") and n.endswith(".py")]
            assert scripts == [f"resources/drifters_{fmu.stem}.py"], scripts
            _checked_pyc_of(z.read(importlib.util.cache_from_source(scripts[0])),
                            z.read(scripts[0]), scripts[0])
            with zipfile.ZipFile(io.BytesIO(z.read(f"resources/drifters_{fmu.stem}.zip"))) as p:
                packed = set(p.namelist())
                sources = [n for n in packed if n.endswith(".py")]
                # the block's model modules, the slave base, pythonfmu's runtime
                assert len(sources) > 20, fmu
                for name in sources:
                    _checked_pyc_of(p.read(name[:-3] + ".pyc"), p.read(name), name)


HOST = """
import importlib._bootstrap_external as be, sys, zipimport
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
compiled = []
original = be.SourceLoader.source_to_code
be.SourceLoader.source_to_code = lambda self, data, path, *a, **k: (
    compiled.append(path), original(self, data, path, *a, **k))[1]
from_zip = zipimport._compile_source  # what zipimport compiles (a source without a valid pyc)
zipimport._compile_source = lambda path, source: (compiled.append(path), from_zip(path, source))[1]
for path in sys.argv[1:]:
    md = read_model_description(path)
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), instanceName="a",
                  modelIdentifier=md.coSimulation.modelIdentifier)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 0.1)
print(sum("/resources/" in p for p in compiled), len([m for m in sys.modules if "_core" in m]))
"""


def test_a_host_compiles_none_of_an_fmus_modules(fmus):
    """Freshly extracted (as every fmpy run does), the FMUs' modules load from their pycs: the
    same instantiation compiled 81 source files before (0.28 s of CPU here)."""
    res = subprocess.run([sys.executable, "-c", HOST, *map(str, fmus.values())],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    compiled, imported = map(int, res.stdout.split()[-2:])
    assert compiled == 0 and imported > 30, res.stdout  # the FMUs' modules, none compiled


def test_a_block_is_stale_when_a_file_it_is_made_of_or_by_is_newer(tmp_path):
    """The model, the slave base and the build's own modules count for every block (worked out
    once per check); a block's own slave only for that block."""
    import os

    from orchestrator import build

    shared = build._newest_shared()
    assert shared >= max(p.stat().st_mtime for p in build._sources("drifter")[:-2])
    own = {b: build.slave_script(b).stat().st_mtime for b in build.BLOCKS}

    def made_at(block, t):
        path = build.fmu_path(block, tmp_path)
        path.write_bytes(b"")
        os.utime(path, (t, t))

    fresh = max(shared, *own.values()) + 10
    for block in build.BLOCKS:
        made_at(block, fresh)
    assert not any(build._stale(b, tmp_path) for b in build.BLOCKS)
    made_at("drifter", shared - 1)  # older than the newest shared file: stale
    assert [b for b in build.BLOCKS if build._stale(b, tmp_path)] == ["drifter"]
    made_at("drifter", fresh)
    made_at("controller", own["controller"] - 1)  # older than its own slave only
    if own["controller"] - 1 > shared:
        assert [b for b in build.BLOCKS if build._stale(b, tmp_path, 2, shared)] == ["controller"]
    assert build._stale("controller", tmp_path)
    build.fmu_path("wave_field", tmp_path).unlink()  # missing
    assert build._stale("wave_field", tmp_path)
