"""Temporary folders (FMU extractions) named after the process, so a killed run's are found again.

fmpy extracts every FMU into a temporary folder; a run killed by SIGKILL cannot remove its own.
Ours are ``drifters-fmu-<pid>-*`` in the system's temporary directory: ``remove_stale`` (called
when ``drifters`` starts) removes those whose process is gone.
"""
from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path

PREFIX = "drifters-fmu-"
_NAME = re.compile(rf"{re.escape(PREFIX)}(\d+)-")


def new_dir(label: str = "") -> str:
    """A fresh folder ``drifters-fmu-<pid>-<label>-XXXX`` in the temporary directory."""
    safe = re.sub(r"[^A-Za-z0-9_.]", "_", label)[:40]
    return tempfile.mkdtemp(prefix=f"{PREFIX}{os.getpid()}-{safe + '-' if safe else ''}")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def remove_stale(directory: str | None = None) -> list[Path]:
    """Remove the folders of processes that no longer run; returns what was removed."""
    removed = []
    root = Path(directory or tempfile.gettempdir())
    try:
        entries = list(root.iterdir())
    except OSError:
        return removed
    for entry in entries:
        match = _NAME.match(entry.name)
        if not match or int(match.group(1)) == os.getpid() or _alive(int(match.group(1))):
            continue
        try:
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry, ignore_errors=True)
                removed.append(entry)
        except OSError:
            pass
    return removed
