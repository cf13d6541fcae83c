"""pythonfmu's export library (each FMU's ``binaries/linux64/<id>.so``), rebuilt with our fix.

pythonfmu 0.7's binary aborts hosts at exit depending on the heap layout (its interpreter state
is a namespace-scope ``std::shared_ptr`` released by two unload handlers) and crashes or stays
silent when the slave script cannot be imported (numpy missing).  ``fmus/native/`` pins the
public C++ source of pythonfmu 0.7.0 (MIT, with its license) and two small patches, applied in
order: ``pythonfmu-0.7-exit.patch`` (the fixes) and ``pythonfmu-0.7-fast.patch`` (less work per
FMI call); what they change: docs/foreign_fmus.md, "The export library".
``library()`` compiles the patched source once with g++ (no cmake needed: two .cpp files) and
caches it under ``build/native/<key>/``, the key being a hash of the source, the patches, the
compile command and the Python headers' version; ``install()`` puts it into a built FMU in place
of the wheel's.  Without g++, patch or Python headers the FMU keeps the wheel's binary and one
warning line says so.
"""
from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parents[1]
NATIVE = ROOT / "fmus" / "native"
SOURCE = NATIVE / "pythonfmu-0.7.0"  # pinned upstream source (commit 6e6f489, tag 0.7.0's tree)
PATCHES = (NATIVE / "pythonfmu-0.7-exit.patch", NATIVE / "pythonfmu-0.7-fast.patch")
CACHE = ROOT / "build" / "native"
SOURCES = ("src/pythonfmu/fmi2.cpp", "src/pythonfmu/PySlaveInstance.cpp")
# as upstream's CMakeLists: C++17, the stable ABI (one binary serves any Python 3), no libpython
FLAGS = ("-std=c++17", "-O2", "-fPIC", "-shared", "-pthread", "-DPy_LIMITED_API",
         "-fvisibility=default")
LIBRARY = "libpythonfmu-export.so"


def _key(include: Path) -> str:
    digest = hashlib.sha256()
    for path in sorted(p for p in SOURCE.rglob("*") if p.is_file()) + list(PATCHES):
        digest.update(path.relative_to(NATIVE).as_posix().encode() + b"\0" + path.read_bytes())
    digest.update(" ".join(FLAGS).encode())
    digest.update(f"{sys.version_info.major}.{sys.version_info.minor}:{include}".encode())
    return digest.hexdigest()[:16]


def _missing_tools(include: Path) -> str | None:
    if not all(p.exists() for p in PATCHES) or not SOURCE.is_dir():
        return f"no pinned source at {NATIVE} (an installed package, not a source tree)"
    if sys.platform != "linux":
        return f"platform {sys.platform} (only linux64 is built)"
    for tool in ("g++", "patch"):
        if shutil.which(tool) is None:
            return f"no {tool} on PATH"
    if not (include / "Python.h").exists():
        return f"no Python headers ({include / 'Python.h'})"
    return None


def _compile(dest: Path, include: Path) -> None:
    with tempfile.TemporaryDirectory(prefix="pythonfmu_export_") as tmp:
        work = Path(tmp) / "src"
        shutil.copytree(SOURCE, work)
        for patch in PATCHES:
            patched = subprocess.run(["patch", "-p1", "--forward", "--quiet", "-i", str(patch)],
                                     cwd=work, capture_output=True, text=True)
            if patched.returncode:
                raise RuntimeError(f"{patch.name} does not apply: {patched.stdout}{patched.stderr}")
        out = Path(tmp) / LIBRARY
        cmd = ["g++", *FLAGS, "-I", str(work / "src"), "-I", str(include), "-o", str(out),
               *(str(work / s) for s in SOURCES)]
        built = subprocess.run(cmd, capture_output=True, text=True)
        if built.returncode:
            raise RuntimeError(f"g++ failed on the export library: {built.stderr[-2000:]}")
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp_dest = dest.with_suffix(f".{os.getpid()}.tmp")
        shutil.copy2(out, tmp_dest)
        os.replace(tmp_dest, dest)  # atomic: concurrent builds see the whole file or none


def library(cache: Path = CACHE) -> Path | None:
    """The patched export library (compiled on first use, then cached); None, with one warning,
    where it cannot be built here (the FMUs then carry the wheel's binary)."""
    include = Path(sysconfig.get_paths()["include"])
    missing = _missing_tools(include)  # checked before hashing: the source may be absent
    if missing:
        log.warning("FMUs keep pythonfmu's own binary (exit-abort bug, docs/foreign_fmus.md): %s",
                    missing)
        return None
    dest = Path(cache) / _key(include) / LIBRARY
    if not dest.exists():
        try:
            _compile(dest, include)
        except (OSError, RuntimeError) as exc:
            log.warning("FMUs keep pythonfmu's own binary (exit-abort bug, docs/foreign_fmus.md): "
                        "%s", str(exc).splitlines()[0])
            return None
    return dest


def install(fmu: Path, lib: Path) -> None:
    """Replace the linux64 binary in a built FMU by ``lib`` (the zip rewritten, order kept)."""
    fmu = Path(fmu)
    tmp = fmu.with_suffix(".fmu.tmp")
    replaced = 0
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if info.filename.startswith("binaries/linux64/") and info.filename.endswith(".so"):
                dst.writestr(info, lib.read_bytes())
                replaced += 1
            else:
                dst.writestr(info, src.read(info))
    if replaced != 1:
        tmp.unlink()
        raise RuntimeError(f"{fmu}: expected one binaries/linux64/*.so, found {replaced}")
    os.replace(tmp, fmu)


def is_patched(fmu: Path) -> bool:
    """Whether an FMU carries our export library (it has our build's marker string)."""
    with zipfile.ZipFile(fmu) as z:
        names = [n for n in z.namelist() if n.startswith("binaries/linux64/") and n.endswith(".so")]
        return bool(names) and MARKER in z.read(names[0])


# a string only the patched source contains (fmi2.cpp's instantiate failure message)
MARKER = b"fmi2Instantiate failed: "
