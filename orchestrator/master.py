"""The co-simulation master: fixed-step stepping of FMI 2.0 co-simulation instances with fmpy.

Knows FMI, not oceans: it loads FMUs, instantiates a ``System``'s instances, resolves every
variable to a slot of one value buffer once, and then runs the system's schedule.  The hot loop
makes one ctypes call per (instance, phase) on preallocated arrays, copies connected values with
one numpy gather per ``set`` phase, and does no dict lookup or object creation.
"""
from __future__ import annotations

import ctypes
import math
import shutil
import sys
import time
from dataclasses import dataclass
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


class Interrupted(Fault):
    """KeyboardInterrupt during a run (Ctrl-C, or an observer asking the run to stop)."""


@dataclass
class FMUImage:
    """One FMU file, extracted once; every instance of it shares the extraction."""
    path: Path
    model_description: object
    unzipdir: str

    @classmethod
    def open(cls, path: Path) -> "FMUImage":
        from fmpy import extract, read_model_description

        path = Path(path)
        if not path.exists():
            raise InterfaceError(f"{path}: no such FMU (run `drifters build`)")
        try:
            md = read_model_description(str(path), validate=True)
        except Exception as exc:  # fmpy raises plain Exceptions for invalid descriptions
            raise InterfaceError(f"{path}: invalid modelDescription: {exc}") from None
        if md.coSimulation is None:
            raise InterfaceError(f"{path}: no co-simulation interface")
        return cls(path, md, extract(str(path)))

    @property
    def variables(self) -> dict:
        return {v.name: v for v in self.model_description.modelVariables}

    def close(self) -> None:
        shutil.rmtree(self.unzipdir, ignore_errors=True)


class _Instance:
    """An instantiated slave and its raw ctypes entry points."""

    def __init__(self, name: str, image: FMUImage):
        from fmpy.fmi2 import FMU2Slave

        md = image.model_description
        self.name = name
        self.image = image
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=image.unzipdir,
                               modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName=name)
        self.alive = False  # instantiated and not failed: safe to call
        self.failed = False  # returned Error/Fatal (or raised): never call again
        f = self.slave._functions
        self.set_real, self.get_real = f["fmi2SetReal"], f["fmi2GetReal"]
        self.do_step = f["fmi2DoStep"]

    def instantiate(self) -> None:
        self.slave.instantiate()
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
        """Give every variable used a slot in one buffer; turn phases into ready-made ctypes calls."""
        slots: dict[tuple[str, str], int] = {}

        def slot(instance: str, var: str) -> int:
            return slots.setdefault((instance, var), len(slots))

        # variables of one call must be contiguous: allocate them call by call
        calls_by_phase = []
        for phase in self.system.prologue + self.system.schedule:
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
        compiled = []
        for phase, calls in zip(self.system.prologue + self.system.schedule, calls_by_phase):
            entries, dst, src = [], [], []
            for (inst_name, var_names), (_, idx) in zip(phase.calls, calls):
                live = self.instances[inst_name]
                if phase.kind == "step":
                    entries.append((live, live.do_step, live.slave.component))
                    continue
                if list(idx) != list(range(idx[0], idx[0] + len(idx))):
                    raise MasterError(f"internal: {inst_name} variables not contiguous")
                variables = live.image.variables
                vrs = (ctypes.c_uint * len(var_names))(
                    *[self._value_reference(live, variables, v) for v in var_names])
                ptr = ctypes.cast(base + 8 * idx[0], ctypes.POINTER(ctypes.c_double))
                fn = live.set_real if phase.kind == "set" else live.get_real
                entries.append((live, fn, live.slave.component, vrs, len(var_names), ptr))
                if phase.kind == "set":
                    for v, i in zip(var_names, idx):
                        if (inst_name, v) in feeds:
                            dst.append(i)
                            src.append(slots[feeds[(inst_name, v)]])
            compiled.append((phase.kind, entries, np.array(dst, dtype=np.intp),
                             np.array(src, dtype=np.intp)))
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

    def _run_phases(self, phases, t: float, h: float) -> None:
        buf = self.buffer
        for kind, entries, dst, src in phases:
            if kind == "step":
                for live, fn, comp in entries:
                    status = fn(comp, t, h, 1)
                    if status > 1:
                        raise self._fault(live, "doStep", status, t)
                self.steps_done += len(entries)
                continue
            if dst.size:
                buf[dst] = buf[src]
            for live, fn, comp, vrs, n, ptr in entries:
                status = fn(comp, vrs, n, ptr)
                if status > 1:
                    raise self._fault(live, "fmi2SetReal" if kind == "set" else "fmi2GetReal",
                                      status, t)

    def _check_finite(self, t: float) -> None:
        if not math.isfinite(float(self.buffer.sum())):
            bad = np.nonzero(~np.isfinite(self.buffer))[0][0]
            (inst, var), = [k for k, i in self._slots.items() if i == bad]
            raise Fault(f"{inst}: {var} = {self.buffer[bad]} at t={t:g} s", inst, t)

    def run(self, step: float, n_steps: int, record_every: int, on_record, on_progress=None):
        """Step n_steps times; call on_record(t, values-by-signal) every record_every steps.

        Raises Fault on a failed call or a non-finite value; everything recorded before stays.
        """
        self._run_phases(self._prologue, 0.0, step)
        before = self._schedule[: self.system.record_after + 1]
        after = self._schedule[self.system.record_after + 1:]
        record = self.record_slots
        buf = self.buffer
        run_before, run_after, check = self._run_phases, self._run_phases, self._check_finite
        for n in range(n_steps + 1):
            t = n * step
            run_before(before, t, step)
            if n % record_every == 0 or n == n_steps:
                check(t)
                on_record(t, {sig: buf[idx] for sig, idx in record.items()})
            if n == n_steps:
                break
            run_after(after, t, step)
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
    """Set up, run and close; returns (doStep calls, wall seconds, fault or None).

    A KeyboardInterrupt is returned as an ``Interrupted`` fault, after the instances are closed.
    """
    master = Master(system, fmus)
    started = time.perf_counter()
    fault = None
    try:
        master.setup(0.0, stop_time)
        started = time.perf_counter()
        master.run(step, int(round(stop_time / step)), record_every, on_record, on_progress)
    except Fault as exc:
        fault = exc
    except KeyboardInterrupt:
        fault = Interrupted("interrupted (KeyboardInterrupt)")
    finally:
        wall = time.perf_counter() - started
        master.close()
    return master.steps_done, wall, fault
