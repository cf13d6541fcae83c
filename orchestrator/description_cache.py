"""fmpy's reading of a modelDescription.xml, kept between processes in the user's cache folder.

Every fresh `drifters` process reads the model descriptions of its FMUs; fmpy's reader imports
lxml and walks the XML (~10 ms for Fig. 2's three FMUs, the controller's ~300 variables most of
it), while loading the same objects pickled takes ~2 ms.  An entry is named by a SHA-256 of the
description's bytes and of the versions of what made it (fmpy, numpy, Python), and holds that
name again: it can only answer for exactly those bytes read by that fmpy, so it is never stale.
The description is parsed from the very bytes its name is taken of (an in-memory zip holding
only them), never from the file again.  `drifters build` writes the entries of the FMUs it makes;
any other FMU's is written by the first process that reads it.

The folder is ``$DRIFTERS_CACHE_DIR``, else ``$XDG_CACHE_HOME/drifters/model-descriptions``,
else ``~/.cache/drifters/model-descriptions``.  A missing, read-only or damaged cache only costs
the parse: any failure to read an entry parses the description, any failure to write one is
ignored; entries are written whole (a temporary file renamed into place).  The folder keeps the
``MAX_ENTRIES`` most recently used entries (each is ~0.1 MB; every rebuild of an FMU adds one).  The entries are
pickles: the folder is the user's own (made 0700), as trusted as the user's site-packages.
"""
from __future__ import annotations

import hashlib
import io
import os
import pickle
import sys
import zipfile
from pathlib import Path

FORMAT = b"drifters-model-description-1"  #: the entries' layout; another one makes other names
MAX_ENTRIES = 64  #: entries kept, the most recently used (a write removes the oldest beyond)


def directory() -> Path:
    """The cache folder (it need not exist)."""
    given = os.environ.get("DRIFTERS_CACHE_DIR")
    if given:
        return Path(given)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "drifters" / "model-descriptions"


def key(description: bytes) -> str:
    """The entry's name: the description's bytes and the versions of what reads them."""
    import fmpy
    import numpy

    digest = hashlib.sha256(FORMAT)
    for part in (fmpy.__version__, numpy.__version__, sys.version):
        digest.update(b"\0" + part.encode())
    digest.update(b"\0" + description)
    return digest.hexdigest()


def parse(description: bytes):
    """fmpy's ModelDescription of these bytes (``read_model_description(validate=False)``)."""
    from fmpy import read_model_description

    archive = io.BytesIO()
    with zipfile.ZipFile(archive, "w") as z:
        z.writestr("modelDescription.xml", description)
    archive.seek(0)
    return read_model_description(archive, validate=False)


def read(description: bytes):
    """``parse(description)``, from the cache when it holds it (and written to it if not)."""
    name = key(description)
    path = directory() / f"{name}.pickle"
    try:
        with open(path, "rb") as f:
            stored, md = pickle.load(f)
        if stored == name:
            _touch(path)
            return md
    except Exception:  # noqa: BLE001 - missing, unreadable, damaged, of another fmpy: parse
        pass
    md = parse(description)
    _write(path, name, md)
    return md


def _write(path: Path, name: str, md) -> None:
    import tempfile

    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{name[:16]}.", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as f:
                pickle.dump((name, md), f, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        _prune(path.parent)
    except Exception:  # noqa: BLE001 - read-only, full, not picklable: the next run parses again
        pass


def _touch(path: Path) -> None:
    """Mark an entry used (its modification time: what ``_prune`` keeps by)."""
    try:
        os.utime(path)
    except OSError:
        pass


def _prune(folder: Path) -> None:
    """Remove the least recently used entries beyond MAX_ENTRIES (another process may be
    removing the same ones: a vanished file is fine)."""
    entries = []
    for entry in folder.glob("*.pickle"):
        try:
            entries.append((entry.stat().st_mtime_ns, entry))
        except OSError:
            pass
    for _, entry in sorted(entries, reverse=True)[MAX_ENTRIES:]:
        try:
            entry.unlink()
        except OSError:
            pass
