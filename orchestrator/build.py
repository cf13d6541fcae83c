"""Build the block FMUs with pythonfmu: each slave plus the FMU-side package ``fmus``, bundled.

Everything that runs inside an FMU lives in ``fmus/`` (the pure model, the slave base, one slave
per block); nothing there imports the master.  Each FMU gets a private copy of that package named
``drifters_<block>_core`` (the model, the slave base and this block's slave folder), so it runs
where this repository is not installed, and two FMUs in one process never share a module; the
slaves import the model relatively (``from ..model import wave``), which resolves the same way in
the source tree and inside the FMU.  The script pythonfmu loads (``<script>.py``, a module name
unique to the block) is a one-line stub that imports the slave class from there: pythonfmu's own
binary compiles and re-executes that file at *every* instantiation (to find the Fmi2Slave
subclass), which for the full controller script cost ~0.5 ms per instance; the stub costs a few
microseconds and the class and its behaviour are unchanged.  The binary in every FMU is ours
(``export_library.py``) wherever gcc can build it.

Each FMU that passes fmpy's full validation gets a record of that next to it
(``orchestrator/validated.py``), so the check before a run need not repeat that validation.
Every FMU carries an ``OspModelDescription.xml`` (``orchestrator/osp_model.py``).

``build(fmi=3)`` (`drifters build --fmi 3`) writes the FMI 3.0 build of the blocks into
``build/fmus3`` (``fmi3_build.py``: the FMI 2.0 FMUs made over with an FMI 3.0 description and
our library's FMI 3.0 binary).  FMI 2.0 stays the default: it is what the missions run unless told
otherwise, and the FMI 3.0 build is derived from it in seconds when asked for.

Builds are safe to run at once on one folder (two `drifters run` finding it stale): a rebuild
holds ``<folder>/.build.lock`` (``fcntl.flock``) and checks again for staleness under it, so the
second finds the first's FMUs fresh and uses them; each FMU is made in a folder of its own and
moved into place whole (``fmu_archive.replacing``), so a reader sees the old file or the new one.
"""
from __future__ import annotations

import ast
import contextlib
import fcntl
import logging
import shutil
import tempfile
import threading
import zipfile
from pathlib import Path

from . import export_library, fmu_archive, validated

log = logging.getLogger("drifters.build")
ROOT = Path(__file__).resolve().parents[1]
FMU_SOURCES = ROOT / "fmus"
MODEL = FMU_SOURCES / "model"  # the pure model package, bundled into every FMU
SLAVE_BASE = FMU_SOURCES / "slave_base.py"
#: every block and the role it plays (docs/interfaces.md); its slave is fmus/<block>/drifters_<block>.py
BLOCKS = {"wave_field": "ocean", "drifter": "vehicle", "controller": "controller",  # the defaults
          "link": "link"}  # the acoustic link's (used by missions with [link])
EXTRA_BLOCKS = {"two_layer_wave": "ocean", "wave_superposition": "ocean",  # others meeting the
                "stratified_wave": "ocean", "gridded_ocean": "ocean",
                "quadratic_drifter": "vehicle"}  # contract
ALL_BLOCKS = {**BLOCKS, **EXTRA_BLOCKS}
DEFAULT_DIR = ROOT / "build" / "fmus"
FMI3_DIR = ROOT / "build" / "fmus3"  #: where `drifters build --fmi 3` writes by default


def slave_script(block: str) -> Path:
    """The block's slave script."""
    return FMU_SOURCES / block / f"drifters_{block}.py"


def fmu_path(block: str, directory: Path = DEFAULT_DIR) -> Path:
    return Path(directory) / f"{block}.fmu"


# The stub is what pythonfmu's own binary (kept where our library cannot be compiled) needs:
# its findClass() runs this file again at every instantiation, in the module's globals, and then
# drops one reference to those globals that it never took (a Py_DECREF of the borrowed
# PyModule_GetDict result).  A full slave script hides that: each re-run leaks a class whose
# methods hold the globals.  The stub defines no function, so it takes the reference explicitly,
# one per run, or the module's dict would be freed under it after the first one.  It takes it in
# C (Py_IncRef), not as a Python reference: a reference cycle through the globals is undone by the
# garbage collector when a non-Python host finalises the interpreter, which then frees the dict
# twice.  Our library (fmus/native/) imports the module once and runs nothing again; the one
# reference the stub then takes is on a dict that ``sys.modules`` keeps anyway.
STUB = '''"""pythonfmu entry point of the {block} FMU; the slave is {core}/{block}/{script} (fmus/{block}/{script}), in {archive}."""
import ctypes as _ctypes
import os as _os
import sys as _sys

_PACKAGES = _os.path.join(_os.path.dirname(_os.path.abspath(__file__)), "{archive}")
if _PACKAGES not in _sys.path:  # the FMU's packages, imported from their zip (orchestrator/fmu_python.py)
    _sys.path.insert(0, _PACKAGES)

from {core}.{block}.{module} import {cls}

_ctypes.pythonapi.Py_IncRef(_ctypes.py_object(globals()))  # see orchestrator/build.py
'''


def slave_class_name(script: Path) -> str:
    """The one class the slave script defines."""
    classes = [n.name for n in ast.parse(script.read_text()).body if isinstance(n, ast.ClassDef)]
    if len(classes) != 1:
        raise ValueError(f"{script}: expected exactly one slave class, found {classes}")
    return classes[0]


def is_project_fmu(path: Path) -> bool:
    """A block `drifters build` wrote into its default folder (validated in full there)."""
    return Path(path).resolve().parent in (DEFAULT_DIR.resolve(), FMI3_DIR.resolve()) and \
        Path(path).stem in ALL_BLOCKS


def _sources(block: str) -> list[Path]:
    """The files that go into a block's FMU (the model, the slave base, the block's slave)."""
    model = sorted(p for p in MODEL.rglob("*.py") if "__pycache__" not in p.parts)
    return [FMU_SOURCES / "__init__.py", SLAVE_BASE, *model, FMU_SOURCES / block / "__init__.py",
            slave_script(block)]


def _stage_core(core: Path, block: str, script: Path) -> None:
    """``core``: a copy of the ``fmus`` package holding the model, the slave base and this block."""
    for src in _sources(block):
        dst = core / src.relative_to(FMU_SOURCES)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)


_HELD: dict = {}  # folder -> (its lock file, how many nested `_locked` blocks hold it)
_THREADS = threading.RLock()  # one building thread per process; the file lock is per process


@contextlib.contextmanager
def _locked(directory: Path):
    """Hold the folder's build lock: other processes' builds wait (and so do other threads);
    reentrant in its own thread (a build inside ensure_built)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    key = directory.resolve()
    with _THREADS, _held(directory, key):
        yield


@contextlib.contextmanager
def _held(directory: Path, key: Path):
    if key in _HELD:
        _HELD[key][1] += 1
    else:
        handle = open(directory / ".build.lock", "a")
        fcntl.flock(handle, fcntl.LOCK_EX)  # waits for another process's build to end
        _HELD[key] = [handle, 1]
    try:
        yield
    finally:
        _HELD[key][1] -= 1
        if not _HELD[key][1]:
            handle = _HELD.pop(key)[0]
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()


def build(directory: Path | None = None, blocks=tuple(ALL_BLOCKS), fmi: int = 2) -> list[Path]:
    """Write ``directory/<block>.fmu`` (FMI ``fmi``: 2 or 3; by default into ``DEFAULT_DIR`` or
    ``FMI3_DIR``) for each block, each passing fmpy's full validation, under the folder's lock."""
    if fmi == 3:
        from . import fmi3_build

        with _locked(directory or FMI3_DIR):
            return fmi3_build.build(ensure_built(DEFAULT_DIR, blocks), directory or FMI3_DIR)
    if fmi != 2:
        raise ValueError(f"FMI version {fmi}: 2 or 3")
    directory = Path(DEFAULT_DIR if directory is None else directory)
    with _locked(directory):
        lib = export_library.library()  # our FMI export library (cached), or None: pythonfmu's
        return [_build_one(block, directory, lib) for block in blocks]


def _build_one(block: str, directory: Path, lib: Path | None) -> Path:
    """``directory/<block>.fmu``, made and validated in a folder of its own, then moved in."""
    from fmpy.validation import validate_fmu
    from pythonfmu.builder import FmuBuilder

    from . import description_cache, fmu_bytecode, fmu_python, osp_model

    script = slave_script(block)
    dest = fmu_path(block, directory)
    log.info("building %s", dest)
    with tempfile.TemporaryDirectory(prefix=f"drifters_{block}_") as tmp, \
            tempfile.TemporaryDirectory(prefix=f".{block}-", dir=directory) as made:
        core = Path(tmp) / f"{script.stem}_core"
        _stage_core(core, block, script)
        staged = Path(tmp) / script.name
        staged.write_text(STUB.format(core=core.name, block=block, script=script.name,
                                      module=script.stem, cls=slave_class_name(script),
                                      archive=fmu_python.archive_name(script.stem)))
        fmu = Path(FmuBuilder.build_FMU(staged, dest=Path(made) / dest.name,
                                        project_files=[core]))
        if lib is not None:
            export_library.install(fmu, lib)
        fmu_python.prune(fmu)  # only the modules the block imports (fmu_python.py)
        fmu_python.pack(fmu)  # ... in one zip: a host extracts ~10 files, not ~100
        fmu_bytecode.add(fmu)  # no compiling at every run in the host (fmu_bytecode.py)
        osp_model.add(fmu)  # units and variable groups for OSP tools (osp_model.py)
        problems = validate_fmu(str(fmu))
        if problems:
            raise RuntimeError(f"{dest}: fmpy validation: {'; '.join(problems)}")
        validated.record(fmu)  # the check before a run can skip fmpy's validation
        with zipfile.ZipFile(fmu) as z:  # ... and find fmpy's reading of the description kept
            description_cache.read(z.read("modelDescription.xml"))
        # the FMU first: a record that does not match the FMU beside it only means a full check
        with fmu_archive.replacing(dest) as tmp_fmu:
            shutil.copyfile(fmu, tmp_fmu)
        with fmu_archive.replacing(validated.record_path(dest)) as tmp_record:
            shutil.copyfile(validated.record_path(fmu), tmp_record)
    return dest


#: the modules that write into every FMU (a run imports none but export_library: a build does)
_BUILDERS = tuple(Path(__file__).with_name(f"{name}.py")
                  for name in ("export_library", "fmu_bytecode", "fmu_python", "osp_model"))


def _newest_shared() -> float:
    """The newest modification time of what every block's FMU is made of or by: the model, the
    slave base, the build's own modules and our library's sources (``_sources`` less the
    block's own two files, and the builders)."""
    model = (p for p in MODEL.rglob("*.py") if "__pycache__" not in p.parts)
    return max(f.stat().st_mtime for f in (FMU_SOURCES / "__init__.py", SLAVE_BASE, *model,
                                           Path(__file__), *_BUILDERS,
                                           *export_library.sources()))


def _stale(block: str, directory: Path, fmi: int = 2, shared: float | None = None) -> bool:
    """The block's FMU in ``directory`` is missing or older than a file it is made of or by
    (``shared``: ``_newest_shared()``, worked out once for several blocks)."""
    path = fmu_path(block, directory)
    own = (FMU_SOURCES / block / "__init__.py", slave_script(block))
    newest = max(_newest_shared() if shared is None else shared, *(f.stat().st_mtime for f in own))
    if fmi == 3:
        from . import fmi3_build

        if _stale(block, DEFAULT_DIR, shared=shared):
            return True
        newest = max(newest, *(f.stat().st_mtime
                               for f in (fmu_path(block, DEFAULT_DIR), *fmi3_build.sources())))
    return not path.exists() or path.stat().st_mtime < newest


def fmi_version_of(directory: Path) -> int:
    """3 for ``FMI3_DIR`` or a folder whose block FMUs are FMI 3.0 ones, else 2."""
    from . import fmu_archive

    directory = Path(directory)
    if directory.resolve() == FMI3_DIR.resolve():
        return 3
    for block in ALL_BLOCKS:
        path = fmu_path(block, directory)
        if path.is_file():
            return 3 if fmu_archive.fmi_version(path) == "3.0" else 2
    return 2


def ensure_built(directory: Path = DEFAULT_DIR, blocks=tuple(BLOCKS)) -> dict[str, Path]:
    """Build the blocks that are missing or older than their sources, in the FMI version of the
    folder (``fmi_version_of``); returns block -> path."""
    directory = Path(directory)
    fmi = fmi_version_of(directory)
    shared = _newest_shared()
    if any(_stale(b, directory, fmi, shared) for b in blocks):
        with _locked(directory):  # again under the lock: another process may have built them
            stale = [b for b in blocks if _stale(b, directory, fmi)]
            if stale:
                build(directory, stale, fmi=fmi)
    return {b: fmu_path(b, directory) for b in blocks}
