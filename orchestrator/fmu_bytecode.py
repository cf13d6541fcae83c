"""Compiled bytecode inside our FMUs, so a host does not compile their Python at every run.

A host extracts an FMU to a fresh folder (fmpy: a temporary one per run), where no ``__pycache__``
exists, and pythonfmu's builder leaves ``__pycache__`` out of the archive: every run compiled the
~27 modules of each FMU again (81 source files for Fig. 2's three FMUs, about 0.5 s of a run's
start on this machine; measured in docs/performance.md).  Here each ``resources/**.py`` gets its
``__pycache__/<name>.<tag>.pyc`` next to it, as *checked-hash* pycs (PEP 552): the interpreter
hashes the source and uses the pyc only if it was compiled from exactly that source, whatever
the files' modification times after extraction (zip extraction does not keep them).  A host
Python of another version (another cache tag) ignores them and compiles as before.  The
packages an FMU imports from a zip of their own (``orchestrator/fmu_python.py``) carry theirs
inside it, as ``<name>.pyc`` next to ``<name>.py`` (where zipimport looks): ``checked_pyc``.
"""
from __future__ import annotations

import importlib.util
import py_compile
import tempfile
from pathlib import Path, PurePosixPath

from . import fmu_archive


def checked_pyc(source: bytes, name: str) -> bytes:
    """The checked-hash pyc of ``source``, compiled as the module file ``name``."""
    with tempfile.TemporaryDirectory(prefix="drifters_pyc_") as work:
        src, pyc = Path(work) / "source.py", Path(work) / "source.pyc"
        src.write_bytes(source)
        py_compile.compile(str(src), cfile=str(pyc), dfile=name, doraise=True,
                           invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
        return pyc.read_bytes()


def add(fmu: Path) -> int:
    """Add a checked-hash pyc for every Python source under ``resources/``; returns how many."""
    added = 0
    with tempfile.TemporaryDirectory(prefix="drifters_pyc_") as work, \
            fmu_archive.rewritten(fmu) as (src, dst):
        names = set(src.namelist())
        for info in src.infolist():
            data = src.read(info)
            dst.writestr(info, data)
            name = PurePosixPath(info.filename)
            if name.parts[:1] != ("resources",) or name.suffix != ".py":
                continue
            pyc = PurePosixPath(importlib.util.cache_from_source(str(name)))
            if str(pyc) in names:
                continue
            source = Path(work) / name
            source.parent.mkdir(parents=True, exist_ok=True)
            source.write_bytes(data)
            compiled = Path(work) / pyc
            py_compile.compile(str(source), cfile=str(compiled), dfile=str(name), doraise=True,
                               invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
            dst.write(compiled, arcname=str(pyc))
            added += 1
    return added
