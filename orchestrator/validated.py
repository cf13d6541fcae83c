"""A record, next to an FMU, that fmpy's full validation passed on exactly what it examines.

`drifters build` validates every FMU it writes in full (``fmpy validate``: schema, semantics,
model structure, variable-name grammar) and then writes ``<name>.fmu.validated``.  That
validation reads two things only, the archive's member names and its modelDescription.xml, so the
record holds a SHA-256 of both and fmpy's version.  The check before a run, which reads both anyway,
skips fmpy's validation (only that: the contract's own checks always run) when they still match:
that saves parsing the XML schema and the description a second time in every fresh process.  Any
FMU without a record, or whose description or members changed since, or checked under another
fmpy, gets the full check.
"""
from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path


def record_path(fmu: Path) -> Path:
    return Path(fmu).with_name(Path(fmu).name + ".validated")


def _noted(description: bytes, members) -> dict:
    import fmpy

    digest = hashlib.sha256(description)
    digest.update("\n".join(sorted(members)).encode())
    return {"sha256": digest.hexdigest(), "fmpy": fmpy.__version__}


def record(fmu: Path) -> None:
    """Note that ``fmu`` as it is now passed fmpy's full validation (call only after it did)."""
    with zipfile.ZipFile(fmu) as z:
        noted = _noted(z.read("modelDescription.xml"), z.namelist())
    record_path(fmu).write_text(json.dumps(noted) + "\n")


def matches(fmu: Path, description: bytes, members) -> bool:
    """True if ``fmu``'s record is of this modelDescription.xml and these members, under this fmpy."""
    try:
        return json.loads(record_path(fmu).read_text()) == _noted(description, members)
    except (OSError, ValueError):
        return False
