"""The co-simulation master: fixed-step stepping of FMI 2.0 and FMI 3.0 co-simulation instances
with fmpy (one system may mix both; what differs per version is in fmu_images.py).

Knows FMI, not oceans.  Split as libcosim splits its master: the execution (this class: set-up,
the communication points, close), the algorithm it runs (the system's schedule compiled into
ready-made ctypes calls on one value buffer, compiled_schedule.py; its Integer and Boolean calls
made only when due, typed_calls.py), the FMU files and instances (fmu_images.py), observers
behind ``on_record(t, values)`` (the run driver and its recorder, driver.py) and manipulators
(``manipulate``: an instance's calls routed through a function).

The hot loop makes, where the calls are plain FMI 2.0 or FMI 3.0 ones (gets, sets and doSteps of
Reals), one ctypes call from one record to the next (``_through``; ``sample`` and ``advance``
one each, ``_run_program``): phase_calls.py's C loop makes the calls step after step, copies the
connected values, checks that every value is finite and whether a phase's Integer and Boolean
calls are due, and hands over to Python only where one of those needs it (``_python_op``).
Without the compiled C loop (``_run_phases``) it makes one ctypes call per (instance, phase) and
type with every argument prebuilt as a ctypes object, with one numpy gather per ``set`` phase,
and no dict lookup or object creation.  It calls the FMI functions through a ``ctypes.PyDLL``
view of each library, without ``argtypes``: no per-argument conversion, and the
GIL stays held (our slaves are Python, so the pythonfmu wrapper would take it straight back).
"""
from __future__ import annotations

import atexit
import contextlib
import ctypes
import functools
import gc
import math
from pathlib import Path

import numpy as np

from . import fmi, phase_calls, typed_calls
from .compiled_schedule import compile_schedule
from .faults import Fault, InterfaceError, status_name
from .fmu_images import Block, FMUImage, LiveInstance, close_all
from .lockstep import lockstep
from .system import System
from .typed_calls import TypedCalls


@contextlib.contextmanager
def _collector_paused():
    """The cyclic garbage collector off for the block (as it was after it: a host that turned
    it off keeps it off)."""
    was_on = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_on:
            gc.enable()


def _collect_then_freeze() -> None:
    """The collection the interpreter makes as it exits (cyclic garbage freed, its finalizers
    run), then everything still alive frozen: the passes during the modules' teardown skip it.
    Those passes rescanned every object the run made (~15 ms for Fig. 2's twelve instances) and
    this package frees nothing through them (no finalizers; ``close`` removes the extracted
    folders); what the teardown releases is still freed by its reference count."""
    if gc.isenabled():
        gc.collect()
    gc.freeze()


@functools.cache
def _frozen_at_exit() -> None:
    """Registers ``_collect_then_freeze`` once, at a process's first set-up."""
    atexit.register(_collect_then_freeze)


class Master:
    """Runs a System on FMUs: ``Master(system, {role: Block or fmu_path}).run(...)``.

    ``fmi_logger`` (a ``logging.Logger``) turns the FMUs' logging on and receives their messages
    (``fmi_logging.py``); without it the instances get fmpy's default callbacks, logging off.
    """

    def __init__(self, system: System, fmus: dict, fmi_logger=None):
        self.system = system
        self.blocks = {role: b if isinstance(b, Block) else Block(Path(b))
                       for role, b in fmus.items()}
        self.images: dict[str, FMUImage] = {}
        self.instances: dict[str, LiveInstance] = {}
        self.steps_done = 0
        self.t = 0.0  # the communication point being worked on
        self._callbacks = self._fmi3_loggers = None
        if fmi_logger is not None:
            from .fmi_logging import callbacks, fmi3_loggers

            self._callbacks = callbacks(fmi_logger)  # alive as long as the master
            self._fmi3_loggers = fmi3_loggers(fmi_logger)
        self.on_exchange = None  # a shard's hook before system.exchange_at (shards.py)

    # -- set-up ----------------------------------------------------------------------------------
    def setup(self, start_time: float, stop_time: float) -> None:
        # the set-up makes tens of thousands of objects that live as long as the run (fmpy's
        # model descriptions, the FMUs' modules, the slaves): the cyclic garbage collector would
        # scan them again and again on the way, for nothing to free
        _frozen_at_exit()
        with _collector_paused():
            self._setup(start_time, stop_time)

    def _setup(self, start_time: float, stop_time: float) -> None:
        # only the roles the system plays (a block for another role, say a link FMU for a
        # mission without [link], is neither opened nor checked)
        used = {inst.role for inst in self.system.instances} | set(self.system.external.values())
        for role, block in self.blocks.items():
            if role in used:
                self.images[role] = FMUImage.open(role, block)
        with fmi.folded_sys_path():
            for inst in self.system.instances:
                image = self.images[inst.role]
                try:
                    self.instances[inst.name] = LiveInstance(inst.name, image)
                except Exception as exc:  # noqa: BLE001 - dlopen or fmpy's loading
                    raise InterfaceError(f"{inst.role} block {image.path.name}: cannot load its "
                                         f"binary ({type(exc).__name__}: {exc})") from None
            for inst in self.system.instances:
                live = self.instances[inst.name]
                try:
                    live.instantiate(self._callbacks, self._fmi3_loggers)
                except Exception as exc:  # noqa: BLE001 - NULL from fmi2Instantiate, say
                    live.failed = True  # never called again (nor freed)
                    raise InterfaceError(f"{inst.role} block {live.image.path.name}: "
                                         f"{inst.name} cannot be instantiated "
                                         f"({type(exc).__name__}: {exc})") from None
                self._initialise(live, self._parameters(inst, live.image), start_time, stop_time)
        self._resolve()

    @staticmethod
    def _parameters(inst, image) -> list[tuple[object, object]]:
        """(variable, value) to set: the system's (optional ones the FMU lacks are skipped), then
        the block's own start values (by FMU name)."""
        out = [(image.variables[n], v) for n, v in inst.parameters.items() if n in image.variables]
        if not image.block.parameters:
            return out
        by_name = {v.name: v for v in image.model_description.modelVariables}
        return out + [(by_name[n], v) for n, v in image.block.parameters.items()]

    def _guard(self, live: LiveInstance, what: str, call, t: float = 0.0):
        try:
            status = call()
        except Exception as exc:
            live.failed = True
            raise Fault(f"{live.name}: {what} failed at t={t:g} s: {exc}", live.name, t) from None
        return status

    def _initialise(self, live: LiveInstance, parameters, start: float, stop: float) -> None:
        groups = {"Real": [], "Integer": [], "Boolean": []}
        for var, value in parameters:
            groups[var.type].append((var.valueReference, value))
        casts = {"Real": float, "Integer": int, "Boolean": bool}

        def set_parameters(setters):
            for kind, items in groups.items():
                if items:
                    setter, cast = setters[kind], casts[kind]
                    yield (f"set {kind} parameters", lambda setter=setter, cast=cast, items=items:
                           setter([vr for vr, _ in items], [cast(v) for _, v in items]))

        for what, call in live.initialise(start, stop, set_parameters):
            self._guard(live, what, call)

    def _resolve(self) -> None:
        """Compile the schedule (compiled_schedule.py) and give its typed calls their runners."""
        plan = compile_schedule(self.system, self.instances, self._image_of)
        self.buffer, self.ibuffer = plan.buffer, plan.ibuffer
        self._slots, self._islots, self._live_slots = plan.slots, plan.islots, plan.live_slots
        self._live, self._ones = self.buffer[:plan.live_slots], np.ones(plan.live_slots)
        self._output_order, self.record_slots = plan.output_order, plan.record_slots
        # every recorded slot in one index (values(): one gather, then a slice per signal)
        ends = np.cumsum([len(idx) for idx in self.record_slots.values()], dtype=int)
        self._recorded = (np.concatenate([*self.record_slots.values(), np.zeros(0, np.intp)]),
                          [(sig, int(end) - len(idx), int(end)) for (sig, idx), end
                           in zip(self.record_slots.items(), ends)])
        self._typed_records = plan.typed_records
        self._t, self._h = plan.t, plan.h
        # moves whenever typed values may have changed in ibuffer (an array: the C loop reads it)
        self._epoch = np.zeros(1, dtype=np.int64)
        # the prologue reads every typed output, whatever the revisions say
        self._prologue = [p if p.typed is None or p.typed.guarded is None else p._replace(
            typed=p.typed._replace(guarded=None, always=tuple(range(len(p.typed.calls)))))
            for p in plan.prologue]
        self._prologue, self._schedule = ([p._replace(run_typed=self._typed_runner(p.typed))
                                           if p.typed is not None else p for p in phases]
                                          for phases in (self._prologue, plan.schedule))
        for phases in (self._prologue, self._schedule):
            phases[:] = [p._replace(batch=phase_calls.batch(p.calls)) for p in phases]
        self._split()
        self._clocks = [c for c in (self._clock(live) for live in self.instances.values()) if c]
        self._clock_program = self._clock_ops()

    def _image_of(self, instance: str) -> FMUImage:
        live = self.instances.get(instance)
        return live.image if live is not None else self.images[self.system.external[instance]]

    @staticmethod
    def _clock(live: LiveInstance):
        """(instance, reader) of fmi2LastSuccessfulTime, or None where the FMU does not report it."""
        read = fmi.time_reader(live.slave, live.last_time(), live.image.raw, live.component)
        return None if read is None else (live, read)

    def _clock_ops(self):
        """The clocks as a ``phase_calls.Program`` (an FMI 2.0 clock read by C, an FMI 3.0 one's
        lastSuccessfulTime compared by C, another read by Python: a stop) and the c_double each
        reports into (None for Python's), or None without a compiled C loop."""
        if not self._clocks or phase_calls.ops_runner() is None:
            return None
        from fmpy.fmi2 import fmi2LastSuccessfulTime

        ops, keep = [], []
        for live, _ in self._clocks:
            raw = live.image.raw
            if live.fmi == 2 and raw is not None and isinstance(live.component, ctypes.c_void_p):
                reported = ctypes.c_double()
                keep.append(reported)
                ops.append(phase_calls.clock_op(raw.fmi2GetRealStatus, live.component,
                                                fmi2LastSuccessfulTime, reported, self._t))
            elif live.fmi == 3:  # what its last fmi3DoStep wrote (``fmi.time_reader``'s value)
                keep.append(live.last_time())
                ops.append(phase_calls.reported_time_op(live.last_time(), self._t))
            else:
                keep.append(None)
                ops.append(phase_calls.stop_op())
        return phase_calls.Program(ops, keep), keep

    def has(self, instance: str, var: str) -> bool:
        """Whether the instance's FMU has the variable (another shard's instance: its role's)."""
        return var in self._image_of(instance).variables

    def slot_of(self, instance: str, var: str) -> int | None:
        """The ``buffer`` index holding a Real's value (None if it has none); set up only."""
        return self._slots.get((instance, var))

    def typed_slot_of(self, instance: str, var: str) -> int | None:
        """The ``ibuffer`` index holding an Integer's or Boolean's value (None if none)."""
        return self._islots.get((instance, var))

    def _split(self) -> None:
        """The schedule up to the record point (``sample``) and after it (``advance``), each
        also as one program for the C loop (``_program``)."""
        cut = self.system.record_after + 1
        self._before, self._after = self._schedule[:cut], self._schedule[cut:]
        ex = self.system.exchange_at if self.on_exchange is not None else 0
        self._ahead, self._before = self._before[:ex], self._before[ex:]
        self._programs = self._steps = None
        if phase_calls.ops_runner() is not None:
            before = len(self._before)
            self._programs = (self._program(self._ahead), self._program(self._before, before),
                              self._program(self._after),
                              self._program(self._before + self._after, before))

    def _program(self, phases, finite_at: int | None = None):
        """``phases`` (and, before phase ``finite_at``, the check that every live value is
        finite) as one ``phase_calls.Program``, what each op is: ``(kind, k, j)``, the op being
        a "call" j of phase k, "typed": phase k's typed calls may be due, "phase": phase k made
        by Python (a call that is not a plain get, set or doStep of Reals), "finite": a value is
        not finite;
        ``phases``; for each op the doSteps made before it; the index of the op after the
        finite check."""
        ops, where, keep = [], [], []
        buf = self.buffer
        mark = None
        for k, p in enumerate((*phases, None)):
            if k == finite_at:
                ops.append(phase_calls.finite_op(buf, self._live_slots))
                where.append(("finite", None, None))
                mark = len(ops)
            if p is None:
                break
            made = phase_calls.entries(p.calls)
            gather = p.gather
            if made is None or (gather is not None  # (a slot both read and written: numpy's)
                                and set(gather[0].tolist()) & set(gather[1].tolist())):
                ops.append(phase_calls.stop_op())
                where.append(("phase", k, None))
            else:
                if gather is not None:
                    dst, src = (np.ascontiguousarray(a, dtype=np.intp) for a in gather)
                    keep.append((dst, src))
                    ops.append(phase_calls.gather_op(buf, dst, src))
                    where.append(("gather", k, None))
                for j, entry in enumerate(made):
                    ops.append(phase_calls.call_op(entry))
                    where.append(("call", k, j))
                keep.append(p.calls)
                if p.run_typed is not None:
                    due = p.run_typed.due
                    if due is None:
                        ops.append(phase_calls.stop_op())
                    elif due[0] == "epoch":
                        ops.append(phase_calls.epoch_op(due[1], self._epoch))
                    else:
                        ops.append(phase_calls.changed_op(buf, *due[1:]))
                    keep.append(due)
                    where.append(("typed", k, None))
        steps = [0]  # doSteps made by the C loop before each op (a "phase" op counts its own)
        for kind, k, _ in where:
            steps.append(steps[-1] + (kind == "call" and phases[k].stepping))
        return phase_calls.Program(ops, keep), tuple(where), tuple(phases), tuple(steps), mark

    def manipulate(self, instance: str, call: str, manipulator) -> int:
        """Route every ``call`` ("fmi2SetReal", "fmi2GetReal", "doStep", "fmi2GetInteger", ...)
        of ``instance`` through
        ``manipulator(call, t)``, where ``call()`` makes the real call and returns its status and
        t is the communication point: the manipulator may change what happens (fault injection,
        scenarios) by returning another status, raising, or calling through.  After ``setup``;
        returns how many compiled calls it wraps (KeyError if none).
        """
        clock, wrapped = self._t, 0

        def wrap(part):
            nonlocal wrapped
            calls = list(part.calls)
            for k, (live, what) in enumerate(part.who):
                if live.name == instance and what == call:
                    fn, args = calls[k]
                    calls[k] = (lambda *a, fn=fn: manipulator(lambda: fn(*a), clock.value), args)
                    wrapped += 1
            return part._replace(calls=tuple(calls))

        for phases in (self._prologue, self._schedule):
            for i, phase in enumerate(phases):
                phases[i] = wrap(phase)
                # a manipulated call is a Python function: its phase's calls go one by one
                phases[i] = phases[i]._replace(batch=phase_calls.batch(phases[i].calls))
                if phase.typed is not None:
                    typed = wrap(phase.typed)
                    phases[i] = phases[i]._replace(typed=typed,
                                                   run_typed=self._typed_runner(typed))
        if not wrapped:
            raise KeyError(f"no {call} of {instance} in the schedule")
        self._split()
        return wrapped

    # -- running ---------------------------------------------------------------------------------
    def _fault(self, live: LiveInstance, what: str, status: int, t: float) -> Fault:
        if status >= 3 or status == 2:
            live.failed = True
        return Fault(f"{live.name}: {what} returned {status_name(status, live.fmi)} at "
                     f"t={t:g} s", live.name, t)

    def _run_phases(self, phases, t: float) -> None:
        """Run compiled phases at communication point t (``self._t`` already holds t)."""
        buf = self.buffer
        for gather, calls, stepping, who, run_typed, _, batch in phases:
            if gather is not None:
                buf[gather[0]] = buf[gather[1]]
            status = 0
            try:
                if batch is not None:  # every call of the phase in one C call
                    run, arguments, n, answer, _at = batch
                    done = run(*arguments)
                    if done != n:
                        args, status = calls[done][1], answer.value
                else:
                    for fn, args in calls:
                        status = fn(*args)
                        if status > 1:
                            break
                if status <= 1:
                    if stepping:
                        self.steps_done += len(calls)
                    if run_typed is not None:
                        run_typed(t)
                    continue
                exc = None
            except Fault:  # from the typed calls: already named
                raise
            except Exception as error:  # the slave's Python error, surfaced by PyDLL
                exc = error
                if batch is not None:
                    args = calls[batch[4].value][1]
            self._raise_failed(calls, who, args, stepping, t, status if exc is None else None, exc)

    def _run_program(self, program, t: float) -> None:
        """Run a program (``_program``) at communication point t (``self._t`` already holds t):
        the C loop runs until an op needs Python, Python does that op's work, the C loop goes on
        after it."""
        ops, where, phases, steps, _ = program
        run, n = ops.run, ops.n
        at = 0
        while True:
            try:
                done = run(at)
            except Exception as error:  # the slave's Python error, surfaced by PyDLL
                done = ops.at.value
                self.steps_done += steps[done] - steps[at]
                self._python_op(program, done, t, error)
            self.steps_done += steps[done] - steps[at]
            if done == n:
                return
            self._python_op(program, done, t)
            at = done + 1

    def _python_op(self, program, done: int, t: float, error=None) -> None:
        """What op ``done`` of a program stopped for: a call that failed (``error``: the Python
        exception it left) raises its Fault, typed calls due or a Python phase are made, a
        value that is not finite raises its Fault."""
        ops, where, phases, _, _ = program
        kind, k, j = where[done]
        if error is None and kind == "typed":
            phases[k].run_typed(t)
        elif error is None and kind == "phase":
            self._run_phases((phases[k],), t)
        elif error is None and kind == "finite":
            self._check_finite(t)
        else:
            p = phases[k]
            self._raise_failed(p.calls, p.who, p.calls[j][1], False, t,
                               ops.status.value if error is None else None, error)

    @property
    def through(self):
        """``through(n, m, step, check)``: from step n's advance to step m's sample (with the
        clocks if ``check``) as ``lockstep`` makes them one by one, by the C loop (``run_steps``)
        while no op needs Python; None where there is no C loop or a shard exchanges values
        every step."""
        if self._programs is None or self.on_exchange is not None:
            return None
        return self._through

    def _through(self, n: int, m: int, step: float, check: bool) -> None:
        program = self._programs[3]
        ops, _, _, steps, mark = program
        if self._steps is None or self._steps[0] != step:
            self._steps = step, ops.steps(self._t, step)
        run, per = self._steps[1], steps[ops.n]
        self._t.value = n * step
        at, k = mark, n
        while True:
            try:
                done = run(at, mark, k, m)
            except Exception as error:  # the slave's Python error, surfaced by PyDLL
                done, reached = ops.at.value, ops.k.value
                self.steps_done += (reached - k) * per + steps[done] - steps[at]
                self.t = reached * step
                self._python_op(program, done, self.t, error)
            reached = ops.k.value
            end = mark if done == ops.n else done
            self.steps_done += (reached - k) * per + steps[end] - steps[at]
            self.t = reached * step
            if done == ops.n:
                break
            self._python_op(program, done, self.t)
            at, k = done + 1, reached
        if check:
            self._check_clocks(self.t)

    def typed_received(self) -> None:
        """Integer or Boolean values were written into ``ibuffer`` from outside (a shard's
        exchange): the next set phases look at them."""
        self._epoch[0] += 1

    def _typed_runner(self, part: TypedCalls):
        return typed_calls.runner(part, self.ibuffer, self.buffer, self._epoch, self._raise_failed)

    def _raise_failed(self, calls, who, args, stepping, t, status, exc) -> None:
        """The call made with ``args`` failed: count the steps before it, mark it, raise its Fault."""
        index = next(k for k, (_, a) in enumerate(calls) if a is args)
        live, what = who[index]
        if stepping:
            self.steps_done += index
        where = ("call", next((k for k, p in enumerate(self._schedule) if p.calls is calls
                               or (p.typed is not None and p.typed.calls is calls)), None))
        if exc is not None:
            live.failed = True
            raise Fault(f"{live.name}: {what} failed at t={t:g} s: {exc}", live.name, t,
                        where) from None
        fault = self._fault(live, what, status, t)
        fault.where = where
        raise fault

    def _check_finite(self, t: float) -> None:
        # the sum of every live value (a BLAS dot with ones: a third of numpy's sum's overhead)
        # is finite unless one of them is not (or they overflow: then the search finds none)
        if not math.isfinite(self._live.dot(self._ones)):
            bad = ~np.isfinite(self._live)
            if not bad.any():
                return
            produced = self._output_order[bad[self._output_order]]  # in call order, not copies
            at = produced[0] if produced.size else np.nonzero(bad)[0][0]
            (inst, var, *_), = [k for k, i in self._slots.items() if i == at]
            raise Fault(f"{inst}: output {var} = {self.buffer[at]} at t={t:g} s", inst, t,
                        ("output", (inst, var)))

    def _check_clocks(self, t: float) -> None:
        """Every slave that reports its time must have reached the master's (``self._t`` holds
        t): read by C where it can (``_clock_ops``), one by one by Python otherwise."""
        if self._clock_program is None:
            for live, read in self._clocks:
                self._check_clock(live, *read(), t)
            return
        ops, reported = self._clock_program
        at = 0
        while at < ops.n:
            done = ops.run(at)
            if done == ops.n:
                return
            live, read = self._clocks[done]
            if reported[done] is None:  # Python's to read
                self._check_clock(live, *read(), t)
            else:
                self._check_clock(live, 0, reported[done].value, t)
            at = done + 1

    @staticmethod
    def _check_clock(live: LiveInstance, status: int, reported: float, t: float) -> None:
        if status == 0 and abs(reported - t) > 1e-9 * max(1.0, abs(t)):
            raise Fault(f"{live.name}: reports time {reported:g} s after stepping to t={t:g} s "
                        f"(time does not advance)", live.name, t, ("clock", None))

    def begin(self, step: float, resumed: bool = False) -> None:
        """Before the first step: the step size, and the outputs read before their first get
        (``resumed``: the step size only; the values are the restored ones)."""
        self._h.value = step
        if resumed:
            return
        self._t.value = 0.0
        self._run_phases(self._prologue, 0.0)

    def sample(self, t: float, check_clocks: bool = False) -> None:
        """Every signal at communication point t (the schedule up to the record point)."""
        self.t = t
        self._t.value = t
        programs = self._programs
        if self.on_exchange is not None:  # a shard: the neighbour shards' values, first read next
            if programs is None:
                self._run_phases(self._ahead, t)
            else:
                self._run_program(programs[0], t)
            self.on_exchange(t)
        # then, every step, the finite check: the first bad output in call order is where a
        # fault started
        if programs is None:
            self._run_phases(self._before, t)
            self._check_finite(t)
        else:
            self._run_program(programs[1], t)  # with the check
        if check_clocks:
            self._check_clocks(t)

    def values(self) -> dict[str, np.ndarray]:
        """The recorded signals at the sampled point, per drifter (copies, float: an Integer
        such as the phase code as its float value, NaN where absent)."""
        ib = self.ibuffer
        slots, cuts = self._recorded
        values = self.buffer[slots]
        out = {sig: values[a:b] for sig, a, b in cuts}
        for sig, positions, islots in self._typed_records:
            out[sig][positions] = ib[islots]
        return out

    def advance(self, t: float) -> None:
        """From t to t + h: the rest of the schedule (set u, doStep, ...)."""
        if self._programs is None:
            self._run_phases(self._after, t)
        else:
            self._run_program(self._programs[2], t)

    def run(self, step: float, n_steps: int, record_every: int, on_record, on_progress=None,
            on_exchange=None, start: int = 0):
        """Step n_steps times; call on_record(t, values-by-signal) every record_every steps.

        A truthy return from on_record ends the run there (returns that time; None otherwise).
        Raises Fault on a failed call or a non-finite value; everything recorded before stays.
        ``on_exchange(t)``, for a shard's sub-system (orchestrator/shards.py), runs every step
        just before phase ``system.exchange_at`` (it puts the neighbour shards' values into
        ``buffer``).  ``start`` > 0: resumed after the record of step ``start``
        (``restore_loop``), its advance comes first.
        """
        if on_exchange is not None:
            self.on_exchange = on_exchange
            self._split()
        self.begin(step, resumed=start > 0)
        return lockstep(self, step, n_steps, record_every, on_record, on_progress, start)

    # -- FMU state, for checkpoints (orchestrator/checkpoint.py) ---------------------------------
    def stateless_roles(self) -> list[str]:
        """The roles whose FMU cannot get and serialize its state (canGetAndSetFMUstate,
        canSerializeFMUstate in its modelDescription)."""
        return sorted(role for role, image in self.images.items()
                      if not (getattr(image.model_description.coSimulation,
                                      "canGetAndSetFMUstate", False)
                              and getattr(image.model_description.coSimulation,
                                          "canSerializeFMUstate", False)))

    def save_states(self) -> dict[str, bytes]:
        """Every instance's serialized FMU state (fmi2GetFMUstate, fmi2SerializeFMUstate; the
        fmi3 twins for an FMI 3.0 instance)."""
        out = {}
        for name, live in self.instances.items():
            def save(live=live, name=name):
                out[name] = live.save_state()
                return 0

            self._guard(live, "saving its FMU state", save, self.t)
        return out

    def load_states(self, states: dict[str, bytes]) -> None:
        """Put serialized states back (fmi2DeSerializeFMUstate, fmi2SetFMUstate); an instance
        that refuses its state is an InterfaceError (and never called again)."""
        if set(states) != set(self.instances):
            raise InterfaceError(f"the saved states are of instances {sorted(states)[:3]}..., "
                                 f"not of this system's")
        for name, live in self.instances.items():
            try:
                live.load_state(states[name])
            except Exception as exc:  # noqa: BLE001 - fmpy's FMICallException and ctypes errors
                live.failed = True
                raise InterfaceError(f"{name} ({live.image.path.name}) refused its saved FMU "
                                     f"state ({type(exc).__name__}: {exc}; see --fmi-logging)"
                                     ) from None

    def loop_state(self) -> dict:
        """What the stepping loop holds besides the FMUs: the value buffers, the time, the steps."""
        return {"buffer": self.buffer.tobytes(), "ibuffer": self.ibuffer.tobytes(),
                "t": self.t, "steps_done": self.steps_done, "epoch": int(self._epoch[0])}

    def restore_loop(self, state: dict) -> None:
        buffer = np.frombuffer(state["buffer"], dtype=self.buffer.dtype)
        ibuffer = np.frombuffer(state["ibuffer"], dtype=self.ibuffer.dtype)
        if buffer.shape != self.buffer.shape or ibuffer.shape != self.ibuffer.shape:
            raise InterfaceError("the saved values do not fit this system's (another mission?)")
        self.buffer[:], self.ibuffer[:] = buffer, ibuffer  # in place: the calls point into them
        self.t, self.steps_done = float(state["t"]), int(state["steps_done"])
        self._t.value = self.t
        self._epoch[0] = int(state["epoch"]) + 1  # typed values may differ from the calls' memo

    def read_string(self, instance: str, name: str) -> str:
        """A String variable of a healthy instance (diagnostics, off the hot path)."""
        live = self.instances[instance]
        var = live.image.variables.get(name)
        if var is None or var.type != "String" or live.failed:
            return ""
        return live.slave.getString([var.valueReference])[0].decode(errors="replace")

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
        images = list(self.images.values())
        self.images.clear()
        close_all(images)
