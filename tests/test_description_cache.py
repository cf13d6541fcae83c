"""fmpy's readings of model descriptions kept between processes (orchestrator/description_cache.py):
the same description as fmpy reads, never another description's, and a cache that is missing,
read-only or damaged costs only the parse."""
from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from orchestrator import description_cache


def _summary(md) -> tuple:
    """What the contract check and the master read of a description."""
    return (md.fmiVersion, md.guid, md.modelName, md.generationTool,
            md.coSimulation.modelIdentifier,
            [(v.name, v.type, v.causality, v.variability, v.valueReference, v.start, v.min, v.max)
             for v in md.modelVariables])


def _xml(fmu: Path) -> bytes:
    with zipfile.ZipFile(fmu) as z:
        return z.read("modelDescription.xml")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("DRIFTERS_CACHE_DIR", str(folder))
    return folder


def test_a_cached_reading_is_fmpys_reading_of_the_file(fmus, cache, monkeypatch):
    from fmpy import read_model_description

    for fmu in fmus.values():
        want = _summary(read_model_description(str(fmu), validate=False))
        assert _summary(description_cache.read(_xml(fmu))) == want  # parsed, then written
    assert len(list(cache.glob("*.pickle"))) == len(fmus)
    monkeypatch.setattr(description_cache, "parse", lambda xml: pytest.fail("parsed again"))
    for fmu in fmus.values():  # now from the cache alone
        assert _summary(description_cache.read(_xml(fmu))) == _summary(
            read_model_description(str(fmu), validate=False))


def test_a_changed_description_is_never_answered_by_the_old_entry(fmus, cache):
    xml = _xml(fmus["wave_field"])
    old = description_cache.read(xml)
    changed = xml.replace(b'modelName="', b'modelName="Other', 1)
    assert changed != xml
    new = description_cache.read(changed)
    assert new.modelName == "Other" + old.modelName
    assert description_cache.read(xml).modelName == old.modelName
    assert len(list(cache.glob("*.pickle"))) == 2


def test_an_entry_under_another_name_or_damaged_is_not_used(fmus, cache):
    a, b = _xml(fmus["wave_field"]), _xml(fmus["drifter"])
    want_a, want_b = _summary(description_cache.read(a)), _summary(description_cache.read(b))
    entry_a = cache / f"{description_cache.key(a)}.pickle"
    entry_b = cache / f"{description_cache.key(b)}.pickle"
    entry_a.write_bytes(entry_b.read_bytes())  # b's entry under a's name
    assert _summary(description_cache.read(a)) == want_a
    for damage in (b"", b"not a pickle", entry_b.read_bytes()[:40]):
        entry_b.write_bytes(damage)
        assert _summary(description_cache.read(b)) == want_b
    assert _summary(description_cache.read(b)) == want_b  # and written again whole


def test_a_cache_folder_that_cannot_be_made_only_costs_the_parse(fmus, tmp_path, monkeypatch):
    blocker = tmp_path / "a file"
    blocker.write_text("")
    monkeypatch.setenv("DRIFTERS_CACHE_DIR", str(blocker / "cache"))  # under a file: no folder
    xml = _xml(fmus["controller"])
    first, again = description_cache.read(xml), description_cache.read(xml)
    assert _summary(first) == _summary(again) == _summary(description_cache.parse(xml))


def test_the_folder_comes_from_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("DRIFTERS_CACHE_DIR", str(tmp_path / "x"))
    assert description_cache.directory() == tmp_path / "x"
    monkeypatch.delenv("DRIFTERS_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert description_cache.directory() == tmp_path / "xdg" / "drifters" / "model-descriptions"


CHECK = """
import sys
from orchestrator import contract
assert contract.check(sys.argv[1], "wave_field", names=False) == []
print("lxml" in sys.modules)
"""


def test_a_project_fmus_check_with_its_description_cached_needs_no_lxml(fmus, cache):
    """The check of a built (fully validated) FMU reads its description from the cache: fmpy's
    XML reader, and lxml with it, is not loaded."""
    root = Path(__file__).resolve().parents[1]
    env = {"DRIFTERS_CACHE_DIR": str(cache), "PATH": "/usr/bin:/bin"}
    runs = [subprocess.run([sys.executable, "-c", CHECK, str(fmus["wave_field"])], cwd=root,
                           env=env, capture_output=True, text=True, timeout=120)
            for _ in range(2)]
    assert all(r.returncode == 0 for r in runs), [r.stderr for r in runs]
    assert [r.stdout.split()[-1] for r in runs] == ["True", "False"]  # parsed, then cached


def test_a_build_leaves_its_fmus_descriptions_in_the_cache(fmus):
    """`drifters build` writes the entries of what it makes (here the session's cache folder,
    tests/conftest.py): no run parses a project FMU's description."""
    for fmu in fmus.values():
        entry = description_cache.directory() / f"{description_cache.key(_xml(fmu))}.pickle"
        assert entry.is_file(), fmu


def test_the_folder_keeps_the_most_recently_used_entries(fmus, cache, monkeypatch):
    """Every rebuild adds an entry: beyond MAX_ENTRIES the least recently used go, and an
    entry read (not written) again counts as used."""
    monkeypatch.setattr(description_cache, "MAX_ENTRIES", 3)
    xml = _xml(fmus["wave_field"])
    versions = [xml.replace(b'modelName="', b'modelName="V%d' % i, 1) for i in range(5)]
    names = [description_cache.key(v) for v in versions]
    for i, v in enumerate(versions[:3]):
        description_cache.read(v)
        stamp = 1_000_000_000 + i  # distinct times, oldest first, whatever the clock's grain
        os.utime(cache / f"{names[i]}.pickle", (stamp, stamp))
    description_cache.read(versions[0])  # used again: now the newest
    description_cache.read(versions[3])  # a fourth: the least recently used (V1) goes
    left = {p.stem for p in cache.glob("*.pickle")}
    assert left == {names[0], names[2], names[3]}
    assert description_cache.read(versions[1]).modelName.startswith("V1")  # parsed again
