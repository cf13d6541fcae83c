"""The master's FMI 2.0 and FMI 3.0 calls made by C (orchestrator/native/phase_calls.c): one
ctypes call for a part of a step instead of one per instance and phase.

The master's calls are ready-made ctypes calls (compiled_schedule.py).  Where every call of a
phase is a plain get, set or doStep of Reals (fmi2Get/SetReal, fmi2DoStep; fmi3Get/SetFloat64,
fmi3DoStep) through a ``ctypes.PyDLL`` view with prebuilt arguments, ``batch(calls)`` lays them
out as an array of C structs for ``run_calls``, which makes them all in order (the GIL held
throughout, as for the calls one by one) and stops at the first that answers worse than Warning.
A ``Program`` goes further: the ops of several phases in a row (their calls, the copies of
connected values that feed a set phase, the checks whether a phase's Integer and Boolean calls
are due, whether every value is finite) for ``run_ops``, which runs them until one needs Python
(a failed call, a typed runner due, a non-finite value, a phase with other calls) and says
which; the master does that op's work in Python and lets C go on after it (master.py,
``_run_program``).  Anything else (an Integer or Boolean call, a manipulator's Python function)
is made by Python, one by one.  An FMI 3.0 call is made with the arguments Python would pass,
and what it answers is used as Python uses it: its status, and the lastSuccessfulTime fmi3DoStep
writes (the clock check; its flags are written where Python's call writes them, and read by
nobody).  The C functions are compiled with gcc against fmpy's FMI 3.0 headers (fmpy/c-code/)
once per source (cached under build/native/); where they cannot be, nothing is batched.
"""
from __future__ import annotations

import ctypes
import hashlib
import logging
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

import numpy as np

from . import fmu_archive

log = logging.getLogger(__name__)

SOURCE = Path(__file__).resolve().parent / "native" / "phase_calls.c"
CACHE = Path(__file__).resolve().parents[1] / "build" / "native"
FLAGS = ("-std=c11", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-fvisibility=hidden",
         "-DPy_LIMITED_API=0x030A0000")
FMI3_HEADERS = ("fmi3FunctionTypes.h", "fmi3PlatformTypes.h")  #: what phase_calls.c includes


class Call(ctypes.Structure):
    """One FMI call (phase_calls.c's Call): ``fmi3`` set for an FMI 3.0 one, which passes
    ``n_values`` after a get's or set's values and ``outputs`` after a doStep's flag."""
    _fields_ = [("fn", ctypes.c_void_p), ("component", ctypes.c_void_p),
                ("vr", ctypes.c_void_p), ("n", ctypes.c_size_t), ("values", ctypes.c_void_p),
                ("t", ctypes.c_void_p), ("h", ctypes.c_void_p), ("flag", ctypes.c_int),
                ("fmi3", ctypes.c_int), ("n_values", ctypes.c_size_t),
                ("outputs", ctypes.c_void_p * 4)]


#: what an Op does (phase_calls.c): an FMI call, a copy of connected values, a check whether
#: Python is needed (a non-finite value, a typed runner due, a clock off), or Python's turn
CALL, GATHER, FINITE, CHANGED, EPOCH, STOP, CLOCK = range(7)


class Op(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_long), ("call", Call), ("buffer", ctypes.c_void_p),
                ("n", ctypes.c_long), ("dst", ctypes.c_void_p), ("src", ctypes.c_void_p),
                ("last", ctypes.c_void_p), ("seen", ctypes.c_void_p), ("now", ctypes.c_void_p)]


_loaded: list = []  # [the compiled library's functions] once looked for ([None]: not available)


def runner():
    """run_calls of the compiled library (a PyDLL function), or None where it cannot be built."""
    if not _loaded:
        _loaded.append(_load())
    return _loaded[0] and _loaded[0][0]


def ops_runner():
    """run_ops of the compiled library (a PyDLL function), or None where it cannot be built."""
    runner()
    return _loaded[0] and _loaded[0][1]


def steps_runner():
    """run_steps of the compiled library (a PyDLL function), or None where it cannot be built."""
    runner()
    return _loaded[0] and _loaded[0][2]


def _fmi3_headers() -> Path | None:
    """fmpy's folder of the FMI headers, if it has the FMI 3.0 ones phase_calls.c includes."""
    from .export_library import fmi_headers

    folder = fmi_headers()
    return folder if folder and all((folder / h).exists() for h in FMI3_HEADERS) else None


def _load():
    include = Path(sysconfig.get_paths()["include"])
    fmi = _fmi3_headers()
    if not SOURCE.exists() or sys.platform != "linux" or shutil.which("gcc") is None \
            or not (include / "Python.h").exists() or fmi is None:
        return None
    headers = b"".join((fmi / h).read_bytes() for h in FMI3_HEADERS)
    digest = hashlib.sha256(SOURCE.read_bytes() + headers + " ".join(FLAGS).encode()
                            + f"{sys.version_info[:2]}:{include}".encode()).hexdigest()[:16]
    lib = CACHE / digest / "libdrifters-phase-calls.so"
    try:
        if not lib.exists():
            with tempfile.TemporaryDirectory(prefix="drifters_phase_calls_") as tmp:
                out = Path(tmp) / lib.name
                built = subprocess.run(["gcc", *FLAGS, "-I", str(include), "-I", str(fmi),
                                        "-o", str(out), str(SOURCE)],
                                       capture_output=True, text=True)
                if built.returncode:
                    log.debug("phase calls not compiled: %s", built.stderr[-2000:])
                    return None
                lib.parent.mkdir(parents=True, exist_ok=True)
                with fmu_archive.replacing(lib) as dest:  # concurrent builds: whole or none
                    shutil.copy2(out, dest)
        dll = ctypes.PyDLL(str(lib))
        functions = dll.run_calls, dll.run_ops, dll.run_steps
    except (OSError, AttributeError) as exc:  # a read-only tree, a failed dlopen: one by one
        log.debug("phase calls not available: %s", exc)
        return None
    for fn in functions:
        fn.restype = ctypes.c_long
    return functions


def _address(obj) -> int | None:
    return ctypes.cast(obj, ctypes.c_void_p).value


def _pointer_to(arg, type_) -> int | None:
    """The address a ``ctypes.POINTER(type_)`` argument holds (None if it is not one)."""
    if isinstance(arg, ctypes._Pointer) and arg._type_ is type_:
        return _address(arg)
    return None


def _entry(fn, args) -> Call | None:
    """One call as a Call struct, or None if it is not a plain get, set or doStep of Reals
    (FMI 2.0: 4 arguments; FMI 3.0: a get or set with nValues after the values, a doStep with
    its four outputs, each a ctypes pointer, after the flag)."""
    if not isinstance(fn, ctypes._CFuncPtr) or len(args) not in (4, 5, 8):
        return None
    component = args[0]
    if not isinstance(component, ctypes.c_void_p) or not component.value:
        return None
    fmi3 = len(args) != 4
    if len(args) in (4, 5) and isinstance(args[1], ctypes.Array) \
            and args[1]._type_ is ctypes.c_uint and isinstance(args[2], ctypes.c_size_t) \
            and isinstance(args[3], ctypes._Pointer) \
            and (not fmi3 or isinstance(args[4], ctypes.c_size_t)):
        return Call(_address(fn), component.value, ctypes.addressof(args[1]), args[2].value,
                    _address(args[3]), None, None, 0, fmi3, args[4].value if fmi3 else 0)
    if len(args) == 5 or not all(isinstance(a, ctypes.c_double) for a in args[1:3]) \
            or not isinstance(args[3], ctypes.c_bool if fmi3 else ctypes.c_int):
        return None
    outputs = [_pointer_to(a, t) for a, t in zip(args[4:], (ctypes.c_bool,) * 3
                                                  + (ctypes.c_double,))]
    if None in outputs:
        return None
    return Call(_address(fn), component.value, None, 0, None, ctypes.addressof(args[1]),
                ctypes.addressof(args[2]), int(args[3].value), fmi3, 0,
                (ctypes.c_void_p * 4)(*outputs))


def entries(calls) -> list[Call] | None:
    """Every call of ``calls`` as a Call struct, or None if one is not a plain get, set or
    doStep of Reals (the structs point into the calls' own ctypes arguments)."""
    out = [_entry(f, a) for f, a in calls]
    return None if None in out else out


class Program:
    """Ops made by one C call, ``run(from_)``: returns the index of the first op that needs
    Python (``len(self)`` if none did); ``status.value`` is then a failed call's status and
    ``at.value`` the op being run when a Python exception surfaced.  ``keep``: the objects the
    ops point into (arrays, calls' arguments), alive as long as the program."""

    def __init__(self, ops: list[Op], keep):
        self.n = len(ops)
        self.array = (Op * max(self.n, 1))(*ops)
        self.at, self.status, self.k = ctypes.c_long(0), ctypes.c_int(0), ctypes.c_long(0)
        self._keep = keep
        fn, array, n = ops_runner(), self.array, ctypes.c_long(self.n)
        at, status = ctypes.byref(self.at), ctypes.byref(self.status)
        long = ctypes.c_long  # (a bare int would go as a C int)
        self.run = lambda from_: fn(array, long(from_), n, at, status)

    def steps(self, t, step: float):
        """``run(from_, end_at, first, last)`` for a program of a whole communication step:
        steps ``first`` to ``last`` (t = k step written into the c_double ``t`` before each),
        the first from op ``from_`` on, the last up to op ``end_at``; returns ``len(self)``
        once done, else the index of the op that needs Python, ``self.k.value`` its step."""
        fn, array, n = steps_runner(), self.array, ctypes.c_long(self.n)
        at, status, k = ctypes.byref(self.at), ctypes.byref(self.status), ctypes.byref(self.k)
        where, h, long = ctypes.byref(t), ctypes.c_double(step), ctypes.c_long

        def run(from_, end_at, first, last):
            self.k.value = first
            return fn(array, long(from_), n, long(end_at), k, long(last), where, h, at, status)

        return run

    def __len__(self) -> int:
        return self.n


def call_op(entry: Call) -> Op:
    return Op(kind=CALL, call=entry)


def _indices(a: np.ndarray) -> np.ndarray:
    if a.dtype != np.intp or not a.flags.c_contiguous:
        raise ValueError("internal: C ops index with contiguous intp arrays")
    return a


def gather_op(buffer, dst, src) -> Op:
    """``buffer[dst] = buffer[src]`` (intp arrays; no slot both read and written)."""
    _indices(dst), _indices(src)
    return Op(kind=GATHER, buffer=buffer.ctypes.data, n=len(dst), dst=dst.ctypes.data,
              src=src.ctypes.data)


def finite_op(buffer, n: int) -> Op:
    """Python is needed if one of ``buffer[:n]`` is not finite."""
    return Op(kind=FINITE, buffer=buffer.ctypes.data, n=n)


def changed_op(buffer, slots, last, primed) -> Op:
    """Python is needed unless ``primed[0]`` and ``buffer[slots]`` holds the bytes of ``last``."""
    _indices(slots)
    return Op(kind=CHANGED, buffer=buffer.ctypes.data, n=len(slots), src=slots.ctypes.data,
              last=last.ctypes.data, seen=primed.ctypes.data)


def epoch_op(seen, now) -> Op:
    """Python is needed unless ``seen[0] == now[0]`` (int64 arrays)."""
    return Op(kind=EPOCH, seen=seen.ctypes.data, now=now.ctypes.data)


def clock_op(fn, component, kind: int, reported, t) -> Op:
    """Python is needed if ``fn(component, kind, &reported)`` (fmi2GetRealStatus, a PyDLL
    function) answers fmi2OK with a time off ``t`` (a c_double) by more than 1e-9 (relative;
    absolute below 1 s), and ``reported`` (a c_double) holds that time."""
    return Op(kind=CLOCK, call=Call(_address(fn), component.value, None, 0,
                                    ctypes.addressof(reported), ctypes.addressof(t), None, kind))


def reported_time_op(reported, t) -> Op:
    """Python is needed if ``reported`` (a c_double: fmi3DoStep's lastSuccessfulTime) is off
    ``t`` (a c_double) by more than 1e-9 (relative; absolute below 1 s)."""
    return Op(kind=CLOCK, call=Call(None, None, None, 0, ctypes.addressof(reported),
                                    ctypes.addressof(t), None, 0))


def stop_op() -> Op:
    return Op(kind=STOP)


def batch(calls):
    """``(run_calls, its arguments, len(calls), status, at)`` to make every call of ``calls``
    ((function, arguments) each) in one C call: ``run_calls(*arguments)`` returns how many
    answered OK or Warning, ``status.value`` is then the status of the one that did not and
    ``at.value`` the index of the call being made when a Python exception surfaced.  None if a
    call is not one it makes, or there is no compiled runner.  The structs point into the
    calls' own ctypes arguments: whoever keeps the batch keeps ``calls``."""
    fn = runner()
    if fn is None or len(calls) < 2:
        return None
    made = entries(calls)
    if made is None:
        return None
    array = (Call * len(made))(*made)
    at, status = ctypes.c_long(0), ctypes.c_int(0)
    args = (array, ctypes.c_long(len(made)), ctypes.byref(at), ctypes.byref(status))
    return fn, args, len(made), status, at
