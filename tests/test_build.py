"""What `drifters build` puts next to each FMU so that set-up does less: a record of the full
validation (orchestrator/validated.py)."""
from __future__ import annotations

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
