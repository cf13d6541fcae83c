"""The one place that touches fmpy's and pythonfmu's internals (the rest of the master uses FMI).

What the master needs beyond fmpy's public API, each written once here and checked against the
versions it was written for (``SUPPORTED``; pinned in pyproject.toml):

- one loaded library per FMU file for all its instances (fmpy's ``FMU2Slave`` dlopens per
  instance and rebuilds its ctypes prototypes with ``inspect``): ``SharedSlave``;
- a ``ctypes.PyDLL`` view of that library for the hot loop (no argtypes conversion, GIL held);
- pythonfmu 0.7's double release of its interpreter state at unload, defused before the library
  is closed: ``release_python_state``;
- pythonfmu's growth of ``sys.path`` (one entry per instantiation): ``folded_sys_path``;
- fmi2GetRealStatus(fmi2LastSuccessfulTime) where an FMU reports it: ``time_reader``;
- host callbacks whose logger is a Python function, for ``--fmi-logging``: ``logging_callbacks``;
- the same for FMI 3.0 FMUs (fmpy's ``FMU3Slave``): ``shared_slave_class(3)``, whose doStep
  outputs the hot loop passes itself (``step_outputs``), and ``fmi3_log_message``.
"""
from __future__ import annotations

import contextlib
import ctypes
import functools
import logging
import os
import sys
from pathlib import Path
import importlib
import importlib.util

log = logging.getLogger(__name__)

#: package -> (lowest version tested, first version not supported): the internals used here
SUPPORTED = {"fmpy": ((0, 3, 32), (0, 4)), "pythonfmu": ((0, 7, 0), (0, 8))}


def _version(text: str) -> tuple[int, ...]:
    parts = []
    for piece in text.split("."):
        digits = "".join(ch for ch in piece if ch.isdigit())
        if not digits:
            break
        parts.append(int(digits))
    return tuple(parts)


@functools.lru_cache(maxsize=None)
def check_versions() -> dict[str, str]:
    """Installed versions of the packages whose internals are used; a warning (logging) for one
    outside ``SUPPORTED`` (pip's pins normally prevent that).  Read from the packages' own
    ``__version__`` (``importlib.metadata`` would add ~45 ms of imports to each run)."""
    found = {}
    for package, (low, high) in SUPPORTED.items():
        version = _installed_version(package)
        if version is None:
            continue
        found[package] = version
        v = _version(found[package])
        if not low <= v < high:
            log.warning("%s %s is outside the versions this master was written for (>= %s, < %s)",
                        package, found[package], ".".join(map(str, low)), ".".join(map(str, high)))
    return found


def _installed_version(package: str) -> str | None:
    """``package.__version__`` of the installed package, without importing it if it is not
    imported yet: pythonfmu's ``__init__`` imports its builder (argparse, xml.dom, ~3 ms), and
    the slaves import pythonfmu's runtime from their FMU's own copy (which leaves it out)."""
    import re

    module = sys.modules.get(package)
    if module is not None:
        return str(getattr(module, "__version__", "")) or None
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        return None
    for folder in (spec and spec.submodule_search_locations) or ():
        for name in ("_version.py", "__init__.py"):
            try:
                text = Path(folder, name).read_text(encoding="utf-8")
            except OSError:
                continue
            m = re.search(r"""^__version__\s*=\s*['"]([^'"]+)['"]""", text, re.M)
            if m:
                return m.group(1)
    return None


def this_platform_only(member: str) -> bool:
    """Extract filter: skip other platforms' binaries (never loaded here; a third of our FMUs);
    this platform's folder has one name in FMI 2.0 (linux64) and another in 3.0 (x86_64-linux)."""
    from fmpy import platform, platform_tuple

    return not member.startswith("binaries/") or member.startswith(
        (f"binaries/{platform}/", f"binaries/{platform_tuple}/"))


def extract(path) -> str:
    """Unzip an FMU (this platform's binaries only) into a new temporary folder; returns it.

    The folder is ``drifters-fmu-<pid>-<name>-*`` (``orchestrator.scratch``): a run killed before
    it could remove it leaves it to the next `drifters`, which removes it."""
    import shutil

    from fmpy import extract as fmpy_extract

    from .scratch import new_dir

    check_versions()
    unzipdir = new_dir(Path(path).stem)
    try:
        return fmpy_extract(str(path), unzipdir=unzipdir, include=this_platform_only)
    except BaseException:
        shutil.rmtree(unzipdir, ignore_errors=True)
        raise


@functools.lru_cache(maxsize=None)
def shared_slave_class(fmi: int = 2):
    """fmpy's FMU2Slave (FMU3Slave for ``fmi`` 3), minus the dlclose in freeInstance (the image
    closes the library once), and with the ctypes prototypes of a library's FMI functions worked
    out once per process."""
    if fmi == 3:
        return _shared_slave_class3()
    from fmpy.fmi2 import FMU2Slave

    prototypes = {}  # FMI function name -> (argtypes, restype, argnames), as fmpy sets them

    class FMU2SharedSlave(FMU2Slave):  # fmpy picks the API prefix from a class name "FMU2..."
        def _loadFunctions(self):
            _load_functions_once(self, prototypes, super()._loadFunctions)

        def freeInstance(self):
            self.fmi2FreeInstance(self.component)

    return FMU2SharedSlave


def _load_functions_once(slave, prototypes: dict, load) -> None:
    """fmpy's ``_loadFunctions`` (``load``) once per process: fmpy derives each prototype from its
    Python wrapper's signature with inspect (~2 ms per library); the result is the same for every
    library, so later slaves copy it onto their own library's functions."""
    if not prototypes:
        load()
        prototypes.update({name: (f.argtypes, f.restype, getattr(f, "argnames", None))
                           for name, f in slave._functions.items()})
        return
    for name, (argtypes, restype, argnames) in prototypes.items():
        f = getattr(slave.dll, name)
        f.argtypes, f.restype, f.argnames = argtypes, restype, argnames
        slave._functions[name] = f


def _shared_slave_class3():
    from fmpy.fmi3 import FMU3Slave

    prototypes = {}

    class FMU3SharedSlave(FMU3Slave):  # fmpy picks the fmi3 prefix for a class not "FMU1/2..."
        def _loadFunctions(self):
            _load_functions_once(self, prototypes, super()._loadFunctions)

        def freeInstance(self):
            self.fmi3FreeInstance(self.component)

    return FMU3SharedSlave


def fmi_major(model_description) -> int:
    """2 or 3: the FMI version of a model description (1.0 is refused before, by the contract)."""
    return 3 if str(model_description.fmiVersion).startswith("3") else 2


def first_slave(model_description, unzipdir: str, instance_name: str):
    """The first instance of an FMU: loads its library (the FMU2/3SharedSlave owns it)."""
    cls = shared_slave_class(fmi_major(model_description))
    return cls(guid=model_description.guid, unzipDirectory=unzipdir,
                                modelIdentifier=model_description.coSimulation.modelIdentifier,
                                instanceName=instance_name)


def sharing(first, instance_name: str):
    """Another instance of first's FMU on first's library handle and ctypes functions."""
    cls = type(first)
    slave = cls.__new__(cls)
    slave.__dict__.update(first.__dict__)
    slave.instanceName, slave.component, slave.callbacks = instance_name, None, None
    return slave


def raw_library(first) -> ctypes.PyDLL:
    """A PyDLL on the same handle as first's library: the hot loop's FMI functions."""
    return ctypes.PyDLL(first.dll._name, handle=first.dll._handle)


def release_python_state(first) -> None:
    """Work around pythonfmu 0.7's unload bug before its library is closed.

    Its binary holds the interpreter state in a static shared_ptr that two unload handlers
    release (the C++ static destructor, then onLibraryUnload -> finalizePythonInterpreter); the
    second touches freed memory and, depending on the heap layout, aborts the process
    (docs/foreign_fmus.md).  Calling the exported finalizePythonInterpreter first releases it
    once and leaves both handlers nothing to do.  This is for FMUs carrying pythonfmu's own
    binary; our export library (fmus/native/) has no unload handler and does not export the
    function, nor do FMUs not made by pythonfmu: nothing to do.  Through the CDLL, so the GIL
    is released while its worker thread is joined.
    """
    try:
        finalize = first.dll.finalizePythonInterpreter
    except AttributeError:
        return
    finalize.argtypes, finalize.restype = [], None
    finalize()


@contextlib.contextmanager
def folded_sys_path(keep_added: bool = True):
    """pythonfmu prepends an FMU's resources folder to ``sys.path`` at every instantiation: keep
    one of each added entry (``keep_added``; the instances may import from there later) or none."""
    before = list(sys.path)
    cwd = os.getcwd()  # fmpy changes into a binary's folder to load it and stays there on failure
    try:
        yield
    finally:
        added = [p for p in dict.fromkeys(sys.path) if p not in before] if keep_added else []
        sys.path[:] = added + before
        if os.getcwd() != cwd:
            os.chdir(cwd)


def step_outputs():
    """fmi3DoStep's four output arguments (eventHandlingNeeded, terminateSimulation,
    earlyReturn, lastSuccessfulTime) as ctypes objects, and the pointers to them to pass
    (``ctypes.pointer``s, whose addresses the C loop reads: phase_calls.py)."""
    flags = [ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool()]
    last = ctypes.c_double(0.0)
    return (*flags, last), tuple(ctypes.pointer(o) for o in (*flags, last))


def time_reader(slave, last_time=None, raw=None, component=None):
    """A function returning (status, fmi2LastSuccessfulTime), or None where the FMU has no
    fmi2GetRealStatus or does not report that time; for an FMI 3.0 slave, ``last_time`` (the
    c_double its fmi3DoStep writes lastSuccessfulTime into).  ``raw`` (a ctypes.PyDLL view of
    the FMU's library) and ``component`` (its c_void_p): the reader calls through them, with
    every argument prebuilt (no argtypes conversion per call)."""
    if last_time is not None:
        return lambda: (0, last_time.value)
    from fmpy.fmi2 import fmi2LastSuccessfulTime

    fn = slave._functions.get("fmi2GetRealStatus")
    if fn is None:
        return None
    value = ctypes.c_double()
    ref = ctypes.byref(value)
    if fn(slave.component, fmi2LastSuccessfulTime, ref) != 0:
        return None
    if raw is not None and isinstance(component, ctypes.c_void_p):
        fast, kind = raw.fmi2GetRealStatus, ctypes.c_int(fmi2LastSuccessfulTime)
        return lambda: (fast(component, kind, ref), value.value)
    return lambda: (fn(slave.component, fmi2LastSuccessfulTime, ref), value.value)


_CALLBACKS_ALIVE = []  #: a failed instance is never freed and may still call its logger at exit


def fmi3_log_message(instance: str, log_message):
    """An FMI 3.0 logMessage callback (for ``FMU3Slave.instantiate``) calling
    ``log_message(instance, status, category, message)``: FMI 3.0 passes no instance name, so
    each instance gets its own.  It stays alive for the process."""
    from fmpy.fmi3 import fmi3LogMessageCallback

    def text(raw) -> str:
        return raw.decode("utf-8", errors="replace") if raw else ""

    def logger(env, status, category, message):
        try:
            log_message(instance, int(status), text(category), text(message))
        except Exception:  # an exception must never cross back into the FMU's C code
            pass

    _CALLBACKS_ALIVE.append(logger)
    return logger


def logging_callbacks(log_message):
    """fmi2CallbackFunctions whose logger calls ``log_message(instance, status, category,
    message)`` (str, int, str, str) for every message an instance logs; fmpy's native proxy
    formats the printf arguments first (a ctypes callback cannot take C varargs).  They stay
    alive for the process."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy

    def text(raw) -> str:
        return raw.decode("utf-8", errors="replace") if raw else ""

    def logger(env, instance, status, category, message):
        try:
            log_message(text(instance), int(status), text(category), text(message))
        except Exception:  # an exception must never cross back into the FMU's C code
            pass

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(ctypes.byref(cb))
    _CALLBACKS_ALIVE.append((cb, logger))
    return cb
