"""A block's FMU state names the build that made it: two builds differing in one line of the
slave refuse each other's state, the same build takes it, and the digest is of the files the FMU
was imported from even when its extracted folder is gone (a second run in one process)."""
import io
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

HELPER = Path(__file__).with_name("fmu_state_process.py")
EMPTY = "e3b0c44298fc1c14"  #: the first 16 hex digits of sha256 of no input: a digest of no file at all


def _run(action, fmu, state, *flags):
    res = subprocess.run([sys.executable, str(HELPER), action, str(fmu), str(state), *flags],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def _one_line_changed(src: Path, dest: Path) -> Path:
    """``src`` with one comment line added to its slave (in the zip of the FMU's packages,
    orchestrator/fmu_python.py; its stale pyc dropped)."""
    packages = f"resources/drifters_{src.stem}.zip"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == packages:
                data = _changed_slave(data, src.stem)
            zout.writestr(item, data)
    return dest


def _changed_slave(packed: bytes, block: str) -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(packed)) as zin, zipfile.ZipFile(out, "w") as zout:
        scripts = [n for n in zin.namelist() if n.endswith(f"/drifters_{block}.py") and "_core/" in n]
        assert len(scripts) == 1, scripts
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == scripts[0]:
                data += b"# another build\n"
            elif item.filename == scripts[0][:-3] + ".pyc":
                continue
            zout.writestr(item, data)
    return out.getvalue()


@pytest.fixture(scope="module")
def builds(fmus, tmp_path_factory):
    """(build A, build B) of the drifter block: B differs from A in one line of its slave."""
    a = fmus["drifter"]
    b = _one_line_changed(a, tmp_path_factory.mktemp("build_b") / a.name)
    return a, b


def test_two_builds_refuse_each_others_state_and_a_build_takes_its_own(builds, tmp_path):
    a, b = builds
    state_a, state_b = tmp_path / "a.state", tmp_path / "b.state"
    digest_a = _run("save", a, state_a)["build"]
    digest_b = _run("save", b, state_b)["build"]
    assert EMPTY not in (digest_a, digest_b) and digest_a != digest_b
    for fmu, state, other in ((b, state_a, digest_a), (a, state_b, digest_b)):
        got = _run("load", fmu, state)
        assert not got["taken"]
        said = " ".join(got["said"])
        assert "refused" in said and other in said, said
    assert _run("load", a, state_a)["taken"]
    assert _run("load", b, state_b)["taken"]


def test_the_digest_survives_the_extracted_folder_of_an_earlier_run(builds, tmp_path):
    """A second instance, made after the first run's folder was removed, writes the same build
    as a fresh process (not the digest of no file)."""
    a, _ = builds
    fresh = _run("save", a, tmp_path / "fresh.state")["build"]
    again = _run("save", a, tmp_path / "again.state", "--rerun")["build"]
    assert again == fresh != EMPTY
    assert _run("load", a, tmp_path / "again.state")["taken"]
