"""The co-simulation master: fixed-step stepping of FMI 2.0 co-simulation instances with fmpy.

Knows FMI, not oceans: it loads FMUs, instantiates a ``System``'s instances, resolves every
variable to a slot of one value buffer once, and then runs the system's schedule.  The hot loop
makes one ctypes call per (instance, phase) with every argument prebuilt as a ctypes object,
copies connected values with one numpy gather per ``set`` phase, and does no dict lookup or object
creation.

Each FMU file is extracted and its shared library loaded once, for all its instances: fmpy's
``FMU2Slave.__init__`` would ``dlopen`` the library and rebuild its ~60 ctypes prototypes (with
``inspect``) per instance; here the first instance of an FMU is made by fmpy and the others share
its library handle and prototypes, and the library is closed once, when the run ends.  The hot
loop calls the FMI functions through a ``ctypes.PyDLL`` view of the same handle, without
``argtypes``: no per-argument conversion, and the GIL stays held (our slaves are Python, so the
pythonfmu wrapper would take it straight back).
"""
from __future__ import annotations

import ctypes
import functools
import math
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .system import System

OK_STATUSES = (0, 1)  # fmi2OK, fmi2Warning
STATUS_NAMES = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal",
                5: "fmi2Pending"}


class MasterError(RuntimeError):
    """A run that cannot go on; the message names the instance, the time and the cause."""


class InterfaceError(MasterError):
    """An FMU that does not fit the role it was given (checked before t = 0)."""


class Fault(MasterError):
    def __init__(self, message: str, instance: str | None = None, t: float | None = None):
        super().__init__(message)
        self.instance, self.t = instance, t


@functools.lru_cache(maxsize=None)
def _schema(fmi_version: str):
    """The XML schema fmpy validates a modelDescription of this FMI version against, parsed once
    (fmpy's read_model_description(validate=True) parses it at every call, ~1 ms)."""
    import os

    import fmpy.model_description
    from lxml import etree

    here = os.path.dirname(fmpy.model_description.__file__)
    name = {"1.0": ("fmi1", "fmiModelDescription.xsd"), "2.0": ("fmi2", "fmi2ModelDescription.xsd")}
    return etree.XMLSchema(file=os.path.join(here, "schema",
                                             *name.get(fmi_version, ("fmi3", "fmi3ModelDescription.xsd"))))


def _read_model_description(path: Path):
    """fmpy's read_model_description(path, validate=True): the same schema and semantic checks."""
    import zipfile

    from fmpy import validation
    from fmpy.model_description import ValidationError, read_model_description
    from lxml import etree

    md = read_model_description(str(path), validate=False)
    schema = _schema(md.fmiVersion)
    with zipfile.ZipFile(path) as zf, zf.open("modelDescription.xml") as xml:
        root = etree.parse(xml).getroot()
    if not schema.validate(root):
        raise ValidationError([f"{e.level_name} (line {e.line}, column {e.column}): {e.message}"
                               for e in schema.error_log])
    problems = validation.validate_model_description(md)
    if problems:
        raise ValidationError(problems)
    return md


def _this_platform_only(member: str) -> bool:
    """Extract filter: skip other platforms' binaries (never loaded here; a third of our FMUs)."""
    from fmpy import platform

    return not member.startswith("binaries/") or member.startswith(f"binaries/{platform}/")


@functools.lru_cache(maxsize=None)
def _slave_class():
    """fmpy's FMU2Slave, minus the dlclose in freeInstance (the image closes the library once),
    and with the ctypes prototypes of a library's FMI functions worked out once per process."""
    from fmpy.fmi2 import FMU2Slave

    prototypes = {}  # FMI function name -> (argtypes, restype, argnames), as fmpy sets them

    class FMU2SharedSlave(FMU2Slave):  # fmpy picks the API prefix from a class name "FMU2..."
        def _loadFunctions(self):
            # fmpy derives each prototype from its Python wrapper's signature with inspect
            # (~2 ms per library); the result is the same for every library, so copy it
            if not prototypes:
                super()._loadFunctions()
                prototypes.update({name: (f.argtypes, f.restype, getattr(f, "argnames", None))
                                   for name, f in self._functions.items()})
                return
            for name, (argtypes, restype, argnames) in prototypes.items():
                f = getattr(self.dll, name)
                f.argtypes, f.restype, f.argnames = argtypes, restype, argnames
                self._functions[name] = f

        def freeInstance(self):
            self.fmi2FreeInstance(self.component)

        @classmethod
        def sharing(cls, first: "FMU2SharedSlave", instance_name: str) -> "FMU2SharedSlave":
            """Another instance of first's FMU on first's library handle and ctypes functions."""
            slave = cls.__new__(cls)
            slave.__dict__.update(first.__dict__)
            slave.instanceName, slave.component, slave.callbacks = instance_name, None, None
            return slave

    return FMU2SharedSlave


@dataclass
class FMUImage:
    """One FMU file, extracted once, its library loaded once; every instance of it shares both."""
    path: Path
    model_description: object
    unzipdir: str
    first: object = None  # the first FMU2SharedSlave made: owns the loaded library
    raw: object = None  # ctypes.PyDLL on the same handle: the hot loop's FMI functions
    instances: list = field(default_factory=list)

    @classmethod
    def open(cls, path: Path) -> "FMUImage":
        from fmpy import extract

        path = Path(path)
        if not path.exists():
            raise InterfaceError(f"{path}: no such FMU (run `drifters build`)")
        try:
            md = _read_model_description(path)
        except Exception as exc:  # fmpy raises plain Exceptions for invalid descriptions
            raise InterfaceError(f"{path}: invalid modelDescription: {exc}") from None
        if md.coSimulation is None:
            raise InterfaceError(f"{path}: no co-simulation interface")
        return cls(path, md, extract(str(path), include=_this_platform_only))

    @functools.cached_property
    def variables(self) -> dict:
        return {v.name: v for v in self.model_description.modelVariables}

    def new_slave(self, name: str):
        cls = _slave_class()
        if self.first is not None:
            return cls.sharing(self.first, name)
        md = self.model_description
        self.first = cls(guid=md.guid, unzipDirectory=self.unzipdir,
                         modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.raw = ctypes.PyDLL(self.first.dll._name, handle=self.first.dll._handle)
        return self.first

    def close(self) -> None:
        """Close the library once (unless an instance failed: it was never freed) and the folder."""
        if self.first is not None and not any(i.failed for i in self.instances):
            try:
                self.first.freeLibrary()
            except Exception:
                pass
        self.first = self.raw = None
        shutil.rmtree(self.unzipdir, ignore_errors=True)


class _Instance:
    """An instantiated slave and its raw ctypes entry points."""

    def __init__(self, name: str, image: FMUImage):
        self.name = name
        self.image = image
        self.slave = image.new_slave(name)
        image.instances.append(self)
        self.alive = False  # instantiated and not failed: safe to call
        self.failed = False  # returned Error/Fatal (or raised): never call again
        raw = image.raw
        self.set_real, self.get_real = raw.fmi2SetReal, raw.fmi2GetReal
        self.do_step = raw.fmi2DoStep
        self.component = None  # ctypes.c_void_p once instantiated

    def instantiate(self) -> None:
        self.slave.instantiate()
        self.component = ctypes.c_void_p(self.slave.component)
        self.alive = True


class Master:
    """Runs a System on FMUs: ``Master(system, {role: fmu_path}).run(...)``."""

    def __init__(self, system: System, fmus: dict[str, Path]):
        self.system = system
        self.fmu_paths = fmus
        self.images: dict[str, FMUImage] = {}
        self.instances: dict[str, _Instance] = {}
        self.steps_done = 0

    # -- set-up ----------------------------------------------------------------------------------
    def setup(self, start_time: float, stop_time: float) -> None:
        for role, path in self.fmu_paths.items():
            self.images[role] = FMUImage.open(path)
        path_before = list(sys.path)
        try:
            for inst in self.system.instances:
                image = self.images[inst.role]
                self._check_parameters(inst, image)
                self.instances[inst.name] = _Instance(inst.name, image)
            for inst in self.system.instances:
                live = self.instances[inst.name]
                live.instantiate()
                self._initialise(live, inst.parameters, start_time, stop_time)
        finally:
            # pythonfmu prepends its resources folder at every instantiation: keep one of each
            added = [p for p in dict.fromkeys(sys.path) if p not in path_before]
            sys.path[:] = added + path_before
        self._resolve()

    def _check_parameters(self, inst, image) -> None:
        variables = image.variables
        for name in inst.parameters:
            if name not in variables:
                raise InterfaceError(f"{inst.name} ({image.path.name}): no parameter {name!r}")

    def _guard(self, live: _Instance, what: str, call, t: float = 0.0):
        try:
            status = call()
        except Exception as exc:
            live.failed = True
            raise Fault(f"{live.name}: {what} failed at t={t:g} s: {exc}", live.name, t) from None
        return status

    def _initialise(self, live: _Instance, parameters: dict, start: float, stop: float) -> None:
        s = live.slave
        variables = live.image.variables
        self._guard(live, "setupExperiment", lambda: s.setupExperiment(startTime=start, stopTime=stop))
        self._guard(live, "enterInitializationMode", s.enterInitializationMode)
        groups = {"Real": [], "Integer": [], "Boolean": []}
        for name, value in parameters.items():
            groups[variables[name].type].append((variables[name].valueReference, value))
        setters = {"Real": (s.setReal, float), "Integer": (s.setInteger, int),
                   "Boolean": (s.setBoolean, bool)}
        for kind, items in groups.items():
            if items:
                setter, cast = setters[kind]
                self._guard(live, f"set {kind} parameters",
                            lambda: setter([vr for vr, _ in items], [cast(v) for _, v in items]))
        self._guard(live, "exitInitializationMode", s.exitInitializationMode)

    def _resolve(self) -> None:
        """Give every variable used a slot in one buffer; turn phases into ready-made ctypes calls.

        A compiled phase is ``(gather, calls, stepping, who)``: ``gather`` is the ``(dst, src)``
        index pair that feeds a ``set`` phase its connected values (``buf[dst] = buf[src]``, None
        when no call of the phase needs it: a set whose inputs are one contiguous run of another
        instance's outputs points straight at those, like the ocean's x, z at the vehicle's
        x, z; and for get and step phases); ``calls`` is a tuple of ``(function, arguments)`` whose arguments are
        all ctypes objects built here (component pointer, value references, their count and a
        pointer into the buffer; a ``step`` passes ``self._t``, a c_double the loop sets once per
        step, the step size and fmi2True); ``who`` names each call's instance for faults.
        """
        slots: dict[tuple[str, str], int] = {}

        def slot(instance: str, var: str) -> int:
            return slots.setdefault((instance, var), len(slots))

        # variables of one call must be contiguous: allocate them call by call
        phases = self.system.prologue + self.system.schedule
        calls_by_phase = []
        for phase in phases:
            calls_by_phase.append([(inst, tuple(slot(inst, v) for v in vs))
                                   for inst, vs in phase.calls])
        for conn in self.system.connections:
            slot(*conn.src), slot(*conn.dst)
        for signal_slots in self.system.records.values():
            for key in signal_slots:
                slot(*key)
        self.buffer = np.zeros(len(slots))
        base = self.buffer.ctypes.data
        feeds = {c.dst: c.src for c in self.system.connections}
        self._slots = slots
        self._t = ctypes.c_double(0.0)  # the doStep communication point, set once per step
        self._h = ctypes.c_double(0.0)  # the step size, set by run()
        no_set_prior = ctypes.c_int(1)  # fmi2True: we never roll back
        compiled = []
        for phase, calls in zip(phases, calls_by_phase):
            entries, who, dst, src = [], [], [], []
            for (inst_name, var_names), (_, idx) in zip(phase.calls, calls):
                live = self.instances[inst_name]
                if phase.kind == "step":
                    entries.append((live.do_step, (live.component, self._t, self._h, no_set_prior)))
                    who.append((live, "doStep"))
                    continue
                if list(idx) != list(range(idx[0], idx[0] + len(idx))):
                    raise MasterError(f"internal: {inst_name} variables not contiguous")
                variables = live.image.variables
                vrs = (ctypes.c_uint * len(var_names))(
                    *[self._value_reference(live, variables, v) for v in var_names])
                first = idx[0]
                if phase.kind == "set":
                    sources = [slots.get(feeds.get((inst_name, v))) for v in var_names]
                    if None not in sources and sources == list(range(sources[0],
                                                                     sources[0] + len(sources))):
                        # fed by one contiguous run of outputs, in order: pass those slots
                        # themselves (a set phase writes no slot, so they hold the values
                        # a gather would copy)
                        first = sources[0]
                    else:
                        for v, i in zip(var_names, idx):
                            if (inst_name, v) in feeds:
                                dst.append(i)
                                src.append(slots[feeds[(inst_name, v)]])
                ptr = ctypes.cast(base + 8 * first, ctypes.POINTER(ctypes.c_double))
                fn = live.set_real if phase.kind == "set" else live.get_real
                entries.append((fn, (live.component, vrs, ctypes.c_size_t(len(var_names)), ptr)))
                who.append((live, "fmi2SetReal" if phase.kind == "set" else "fmi2GetReal"))
            gather = (np.array(dst, dtype=np.intp), np.array(src, dtype=np.intp)) if dst else None
            compiled.append((gather, tuple(entries), phase.kind == "step", tuple(who)))
        n_pro = len(self.system.prologue)
        self._prologue, self._schedule = compiled[:n_pro], compiled[n_pro:]
        self.record_slots = {sig: np.array([slots[k] for k in keys], dtype=np.intp)
                             for sig, keys in self.system.records.items()}

    @staticmethod
    def _value_reference(live, variables, name) -> int:
        if name not in variables:
            raise InterfaceError(f"{live.name} ({live.image.path.name}): no variable {name!r}")
        return variables[name].valueReference

    # -- running ---------------------------------------------------------------------------------
    def _fault(self, live: _Instance, what: str, status: int, t: float) -> Fault:
        if status >= 3 or status == 2:
            live.failed = True
        return Fault(f"{live.name}: {what} returned {STATUS_NAMES.get(status, status)} at "
                     f"t={t:g} s", live.name, t)

    def _run_phases(self, phases, t: float) -> None:
        """Run compiled phases at communication point t (``self._t`` already holds t)."""
        buf = self.buffer
        for gather, calls, stepping, who in phases:
            if gather is not None:
                buf[gather[0]] = buf[gather[1]]
            try:
                for fn, args in calls:
                    status = fn(*args)
                    if status > 1:
                        break
                else:
                    if stepping:
                        self.steps_done += len(calls)
                    continue
                exc = None
            except Exception as error:  # the slave's Python error, surfaced by PyDLL
                exc = error
            self._raise_failed(calls, who, args, stepping, t, status if exc is None else None, exc)

    def _raise_failed(self, calls, who, args, stepping, t, status, exc) -> None:
        """The call made with ``args`` failed: count the steps before it, mark it, raise its Fault."""
        index = next(k for k, (_, a) in enumerate(calls) if a is args)
        live, what = who[index]
        if stepping:
            self.steps_done += index
        if exc is not None:
            live.failed = True
            raise Fault(f"{live.name}: {what} failed at t={t:g} s: {exc}", live.name, t) from None
        raise self._fault(live, what, status, t)

    def _check_finite(self, t: float) -> None:
        if not math.isfinite(float(self.buffer.sum())):
            bad = np.nonzero(~np.isfinite(self.buffer))[0][0]
            (inst, var), = [k for k, i in self._slots.items() if i == bad]
            raise Fault(f"{inst}: {var} = {self.buffer[bad]} at t={t:g} s", inst, t)

    def run(self, step: float, n_steps: int, record_every: int, on_record, on_progress=None):
        """Step n_steps times; call on_record(t, values-by-signal) every record_every steps.

        Raises Fault on a failed call or a non-finite value; everything recorded before stays.
        """
        tc = self._t
        self._h.value = step
        tc.value = 0.0
        self._run_phases(self._prologue, 0.0)
        before = self._schedule[: self.system.record_after + 1]
        after = self._schedule[self.system.record_after + 1:]
        record = self.record_slots
        buf = self.buffer
        run_phases, check = self._run_phases, self._check_finite
        for n in range(n_steps + 1):
            t = n * step
            tc.value = t
            run_phases(before, t)
            if n % record_every == 0 or n == n_steps:
                check(t)
                on_record(t, {sig: buf[idx] for sig, idx in record.items()})
            if n == n_steps:
                break
            run_phases(after, t)
            if on_progress is not None:
                on_progress(n + 1)

    def close(self) -> None:
        """Terminate and free every healthy instance; never touch one that failed."""
        for live in self.instances.values():
            if live.alive and not live.failed:
                try:
                    live.slave.terminate()
                    live.slave.freeInstance()
                except Exception:
                    pass
            live.alive = False
        for image in self.images.values():
            image.close()
        self.images.clear()


def run_system(system: System, fmus: dict[str, Path], step: float, stop_time: float,
               record_every: int, on_record, on_progress=None) -> tuple[int, float, Fault | None]:
    """Set up, run and close; returns (doStep calls, wall seconds, fault or None)."""
    master = Master(system, fmus)
    started = time.perf_counter()
    fault = None
    try:
        master.setup(0.0, stop_time)
        started = time.perf_counter()
        master.run(step, int(round(stop_time / step)), record_every, on_record, on_progress)
    except Fault as exc:
        fault = exc
    finally:
        wall = time.perf_counter() - started
        master.close()
    return master.steps_done, wall, fault
