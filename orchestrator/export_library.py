"""The project's FMI export library (each block FMU's ``binaries/linux64/<id>.so``; for FMI 3.0
``binaries/x86_64-linux/<id>.so``).

``fmus/native/`` holds its C11 source (docs/foreign_fmus.md, "The export library"): it embeds
CPython and hosts the block's pythonfmu slave class.  ``library()`` compiles it once with gcc
against the FMI 2.0 headers of the installed fmpy package (``fmpy/c-code/``) and the Python
headers, and caches it under ``build/native/<key>/``, the key being a hash of the sources, the
compile command and the Python headers' version; ``install()`` puts it into a built FMU in place
of pythonfmu's own binary.  Without gcc, the Python headers or fmpy's FMI headers the FMU keeps
pythonfmu's binary and one warning line says so.

``library(fmi=3)`` is the FMI 3.0 build: the same sources plus ``fmi3.c`` (the FMI 3.0 entry
points over the FMI 2.0 ones), linked with a version script that exports the fmi3* names only
(the FMI 2.0 functions it calls stay inside the library: no host or other FMU can interpose).
"""
from __future__ import annotations

import hashlib
import logging
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

from . import fmu_archive

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parents[1]
NATIVE = ROOT / "fmus" / "native"
CACHE = ROOT / "build" / "native"
SOURCES = ("interpreter.c", "slave.c", "fmi2.c", "fmu_state.c", "direct.c")
HEADERS = ("fmu.h",)
# the stable ABI of Python 3.10 (one binary serves any later Python 3); no libpython linked: the
# host provides it; only the FMI functions are exported
FLAGS = ("-std=c11", "-O2", "-fPIC", "-shared", "-pthread", "-fvisibility=hidden", "-Wall",
         "-Wextra", "-DPy_LIMITED_API=0x030A0000")
LIBRARY = "libdrifters-fmi2.so"
# a string only our library contains (fmi2.c's build_mark)
MARKER = b"drifters FMI 2.0 export library"
#: what the FMI 3.0 build adds: its source, its flags, its name, its mark (fmi3.c's build_mark3)
SOURCES3 = ("fmi3.c",)
VERSION_SCRIPT3 = "{ global: fmi3*; local: *; };\n"  # the FMI 3.0 build's exports
LIBRARY3 = "libdrifters-fmi3.so"
MARKER3 = b"drifters FMI 3.0 export library"
FMI3_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")


def fmi_headers() -> Path | None:
    """The folder of the installed fmpy's FMI 2.0 headers, or None."""
    try:
        import fmpy
    except ImportError:
        return None
    folder = Path(fmpy.__file__).parent / "c-code"
    return folder if (folder / "fmi2Functions.h").exists() else None


def sources(fmi: int = 2) -> list[Path]:
    """The library's source files for FMI ``fmi`` (2 or 3)."""
    return [NATIVE / name for name in (*HEADERS, *_c_files(fmi))]


def _c_files(fmi: int) -> tuple[str, ...]:
    return SOURCES + (SOURCES3 if fmi == 3 else ())


def _flags(fmi: int) -> tuple[str, ...]:
    return FLAGS + (("-Wl,--version-script=exports.map",) if fmi == 3 else ())


def _snapshot(fmi: int) -> dict[str, bytes]:
    """The library's sources as they are now: what is hashed is what gcc compiles (an edit
    during a build cannot put a binary under another source's key)."""
    return {path.name: path.read_bytes() for path in sources(fmi)}


def _key(snapshot: dict[str, bytes], include: Path, fmi: Path, version: int = 2) -> str:
    digest = hashlib.sha256()
    for name, text in snapshot.items():
        digest.update(name.encode() + b"\0" + text)
    headers = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
    for name in headers + (FMI3_HEADERS if version == 3 else ()):
        digest.update((fmi / name).read_bytes())
    digest.update(" ".join(_flags(version)).encode())
    digest.update(VERSION_SCRIPT3.encode() if version == 3 else b"")
    digest.update(f"{sys.version_info.major}.{sys.version_info.minor}:{include}".encode())
    return digest.hexdigest()[:16]


def _missing_tools(include: Path, fmi: Path | None, version: int = 2) -> str | None:
    if not all(p.exists() for p in sources(version)):
        return f"no library source at {NATIVE} (an installed package, not a source tree)"
    if sys.platform != "linux":
        return f"platform {sys.platform} (only linux64 is built)"
    if shutil.which("gcc") is None:
        return "no gcc on PATH"
    if not (include / "Python.h").exists():
        return f"no Python headers ({include / 'Python.h'})"
    if fmi is None:
        return "no FMI 2.0 headers (fmpy/c-code/ of an installed fmpy)"
    if version == 3 and not all((fmi / name).exists() for name in FMI3_HEADERS):
        return "no FMI 3.0 headers (fmpy/c-code/ of an installed fmpy)"
    return None


def _compile(dest: Path, snapshot: dict[str, bytes], include: Path, fmi: Path,
             version: int = 2) -> None:
    with tempfile.TemporaryDirectory(prefix=f"drifters_fmi{version}_") as tmp:
        out = Path(tmp) / dest.name
        (Path(tmp) / "exports.map").write_text(VERSION_SCRIPT3)
        for name, text in snapshot.items():  # gcc reads the hashed bytes, not the tree
            (Path(tmp) / name).write_bytes(text)
        cmd = ["gcc", *_flags(version), "-I", tmp, "-I", str(fmi), "-I", str(include),
               "-o", str(out), *_c_files(version)]
        built = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
        if built.returncode:
            raise RuntimeError(f"gcc failed on the export library: {built.stderr[-2000:]}")
        dest.parent.mkdir(parents=True, exist_ok=True)
        with fmu_archive.replacing(dest) as tmp_dest:  # concurrent builds: whole file or none
            shutil.copy2(out, tmp_dest)


def library(cache: Path = CACHE, fmi: int = 2) -> Path | None:
    """Our export library for FMI ``fmi`` (2 or 3; compiled on first use, then cached); None,
    with one warning, where it cannot be built here (FMI 2 FMUs then carry pythonfmu's binary;
    there is no FMI 3 build without it)."""
    include = Path(sysconfig.get_paths()["include"])
    headers = fmi_headers()
    # checked before hashing: the source may be absent
    missing = _missing_tools(include, headers, fmi)
    fallback = ("FMUs keep pythonfmu's own binary (docs/foreign_fmus.md)" if fmi == 2
                else "no FMI 3.0 export library")
    if missing:
        log.warning("%s: %s", fallback, missing)
        return None
    snapshot = _snapshot(fmi)
    dest = Path(cache) / _key(snapshot, include, headers, fmi) / (LIBRARY if fmi == 2
                                                                  else LIBRARY3)
    if not dest.exists():
        try:
            _compile(dest, snapshot, include, headers, fmi)
        except (OSError, RuntimeError) as exc:
            log.warning("%s: %s", fallback, str(exc).splitlines()[0])
            return None
    return dest


def install(fmu: Path, lib: Path) -> None:
    """Replace the linux64 binary in a built FMU by ``lib`` (the zip rewritten, order kept)."""
    replaced = 0
    with fmu_archive.rewritten(fmu) as (src, dst):
        for info in src.infolist():
            if info.filename.startswith("binaries/linux64/") and info.filename.endswith(".so"):
                dst.writestr(info, lib.read_bytes())
                replaced += 1
            else:
                dst.writestr(info, src.read(info))
        if replaced != 1:  # the FMU is left as it was
            raise RuntimeError(f"{fmu}: expected one binaries/linux64/*.so, found {replaced}")


def is_ours(fmu: Path) -> bool:
    """Whether an FMU carries our export library (it has the library's marker string)."""
    with zipfile.ZipFile(fmu) as z:
        names = [n for n in z.namelist() if n.startswith("binaries/linux64/") and n.endswith(".so")]
        return bool(names) and MARKER in z.read(names[0])
