"""The direct call path of our export library (fmus/native/direct.c) against the slaves' own
Python methods, in one process.

Two instances of each block run the same random sequence of sets, gets and steps: one through
the direct path (the library reads and writes the slave's values itself), one with the class's
``_native_direct`` switched off when it was made (every call goes through set_real, get_real,
do_step, ...).  Every value read must be the same, bit for bit, whatever was set, read or
stepped before (lazy outputs: a get after a set sees the new inputs' outputs; a get without a
set in between sees the state after the step); the Python methods must not have been called on
the direct instance and must have been on the other.  What the direct path leaves to Python (a
parameter set before initialisation ends, a value reference of another type, an exception in
advance) gives both instances the same answer.  What the library keeps per value-reference list
(each reference's dict and key) must follow the host's array when its contents change and the
slave's tables when it replaces them.
"""
from __future__ import annotations

import ctypes
import logging
import math
import random
import shutil
import struct
import sys
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2Terminated

from orchestrator import export_library
from orchestrator.fmi_logging import callbacks

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None,
                                reason="no gcc: no export library of ours to test")
BLOCKS = ("wave_field", "drifter", "controller", "link")
METHODS = ("set_real", "get_real", "set_integer", "get_integer", "set_boolean", "get_boolean",
           "do_step")
STEP = 0.1
DISCARD, FATAL = 2, 4


@pytest.fixture(scope="module")
def images(fmus):
    out = {}
    for block in BLOCKS:
        assert export_library.is_ours(fmus[block])
        md = read_model_description(str(fmus[block]))
        out[block] = (md, extract(str(fmus[block])))
    yield out
    for _, unzipdir in out.values():
        shutil.rmtree(unzipdir, ignore_errors=True)


def _instance(md, unzipdir, name, logger=None):
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate(callbacks=callbacks(logger) if logger else None, loggingOn=logger is not None)
    return s


def _start(s):
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()


def _slave_class(unzipdir):
    """The block's slave class, imported into this process by its first instance."""
    name = (Path(unzipdir) / "resources" / "slavemodule.txt").read_text().split()[0]
    module = sys.modules[name]
    found = {v for v in vars(module).values()
             if isinstance(v, type) and hasattr(v, "_native_direct")}
    (cls,) = found  # the entry point imports the one slave class
    return cls


class _Counted:
    """The slave class's Python methods counted per instance name while the block runs."""

    def __init__(self, cls):
        self.cls, self.calls, self.saved = cls, {}, {}

    def __enter__(self):
        for name in METHODS:
            original = self.saved[name] = self.cls.__dict__.get(name)
            method = getattr(self.cls, name)

            def counted(slave, *args, _method=method, _name=name):
                key = (slave.instance_name, _name)
                self.calls[key] = self.calls.get(key, 0) + 1
                return _method(slave, *args)

            setattr(self.cls, name, counted)
            assert original is None or original is method
        return self

    def __exit__(self, *exc):
        for name, original in self.saved.items():
            if original is None:
                delattr(self.cls, name)
            else:
                setattr(self.cls, name, original)

    def made(self, instance):
        return sum(n for (who, _), n in self.calls.items() if who == instance)


def _pair(md, unzipdir, logger=None):
    """(direct instance, Python-path instance) of a block, not yet initialised."""
    direct = _instance(md, unzipdir, "direct", logger)
    cls = _slave_class(unzipdir)
    mask = cls._native_direct
    full = (1 << len(METHODS)) - 1  # every block keeps the base's methods (bit 7: advance)
    assert mask & full == full and bool(mask & (1 << 7)) == ("advance" not in vars(cls))
    cls._native_direct = 0
    try:
        python = _instance(md, unzipdir, "python", logger)
    finally:
        cls._native_direct = mask
    return direct, python, cls


def _bits(values):
    return [struct.pack("<d", v) if isinstance(v, float) else v for v in values]


def _value(rng, var):
    if var.type == "Boolean":
        return rng.random() < 0.5
    if var.type == "Integer":
        return rng.randrange(0, 4)
    if var.name.startswith("z"):
        return -50.0 + 10.0 * rng.uniform(-1.0, 1.0)
    if var.name.startswith("x"):
        return 100.0 * rng.uniform(-1.0, 1.0)
    return 0.05 * rng.uniform(-1.0, 1.0)


def _run(pair, md, rng, n_ops):
    """The same random sets, gets and steps on both instances; every get compared."""
    setters = {"Real": "setReal", "Integer": "setInteger", "Boolean": "setBoolean"}
    getters = {"Real": "getReal", "Integer": "getInteger", "Boolean": "getBoolean"}
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.type in setters]
    outputs = [v for v in md.modelVariables if v.causality == "output" and v.type in getters]
    t, compared, changed = 0.0, 0, set()
    # half the gets from a few fixed lists (a master's: the library keeps what it learns of
    # each list), half from new ones (more than the library keeps)
    pool = {kind: [rng.sample([v for v in outputs if v.type == kind],
                              rng.randint(1, sum(v.type == kind for v in outputs)))
                   for _ in range(4)] for kind in {v.type for v in outputs}}
    for _ in range(n_ops):
        op = rng.random()
        if op < 0.35:
            kind = rng.choice(sorted({v.type for v in inputs}))
            chosen = rng.sample([v for v in inputs if v.type == kind],
                                rng.randint(1, sum(v.type == kind for v in inputs)))
            values = [_value(rng, v) for v in chosen]
            for s in pair:
                getattr(s, setters[kind])([v.valueReference for v in chosen], values)
        elif op < 0.75:
            kind = rng.choice(sorted({v.type for v in outputs}))
            chosen = (rng.choice(pool[kind]) if rng.random() < 0.5 else
                      rng.sample([v for v in outputs if v.type == kind],
                                 rng.randint(1, sum(v.type == kind for v in outputs))))
            refs = [v.valueReference for v in chosen]
            got = [getattr(s, getters[kind])(refs) for s in pair]
            assert _bits(got[0]) == _bits(got[1]), (kind, [v.name for v in chosen])
            compared += len(refs)
            changed.update((v.name, x) for v, x in zip(chosen, got[0]))
        else:
            for s in pair:
                s.doStep(t, STEP)
            t += STEP
    return compared, changed


@pytest.mark.parametrize("block", BLOCKS)
def test_the_direct_path_reads_what_the_python_methods_read_bit_for_bit(images, block):
    md, unzipdir = images[block]
    direct, python, cls = _pair(md, unzipdir)
    try:
        with _Counted(cls) as counted:
            for s in (direct, python):
                _start(s)
            compared, changed = _run((direct, python), md, random.Random(block), 400)
        assert compared > 100
        # the outputs moved with the inputs and steps (a path reading stale values would differ)
        assert len({x for name, x in changed if isinstance(x, float)}) > 10
        assert counted.made("python") > 100
        # the direct instance called none of the methods (beyond initialisation's, none here)
        assert counted.made("direct") == 0, counted.calls
    finally:
        for s in (direct, python):
            s.terminate()
            s.freeInstance()


def test_a_parameter_set_before_initialisation_ends_is_taken_on_both_paths(images):
    md, unzipdir = images["wave_field"]
    direct, python, _ = _pair(md, unzipdir)
    by_name = {v.name: v.valueReference for v in md.modelVariables}
    amplitude = next(v.name for v in md.modelVariables if v.causality == "parameter"
                     and v.type == "Real" and v.name in ("A", "alpha", "amplitude"))
    try:
        got = []
        for s in (direct, python):
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            s.setReal([by_name["x"], by_name["z"]], [30.0, -40.0])
            before = s.getReal([by_name["fx"], by_name["fz"]])
            s.setReal([by_name[amplitude]], [2.0 * s.getReal([by_name[amplitude]])[0]])
            after = s.getReal([by_name["fx"], by_name["fz"]])
            s.exitInitializationMode()
            got.append((before, after, s.getReal([by_name["fx"], by_name["fz"]])))
        assert got[0] == got[1]
        before, after, _ = got[0]
        assert before != after and math.isfinite(after[0])  # the new parameter was taken
    finally:
        for s in (direct, python):
            s.terminate()
            s.freeInstance()


def test_a_value_reference_of_another_type_gets_the_same_status_on_both_paths(images):
    md, unzipdir = images["controller"]
    real = next(v.valueReference for v in md.modelVariables
                if v.causality == "output" and v.type == "Real")
    integer = next(v.valueReference for v in md.modelVariables
                   if v.causality == "output" and v.type == "Integer")
    direct, python, _ = _pair(md, unzipdir)
    statuses = []
    for s in (direct, python):
        _start(s)
        out = (ctypes.c_double * 1)()
        one = (ctypes.c_uint * 1)(integer)
        statuses.append(s._functions["fmi2GetReal"](s.component, one, 1, out))
        intout = (ctypes.c_int * 1)()
        statuses.append(s._functions["fmi2GetInteger"](s.component, (ctypes.c_uint * 1)(real), 1,
                                                       intout))
    # pythonfmu's rule, kept by both paths: an exception in the slave is fmi2Fatal
    assert statuses == [FATAL, 3, FATAL, 3]  # the second call: fmi2Error, the instance broken
    # after fmi2Fatal nothing may be called but fmi2FreeInstance
    for s in (direct, python):
        s.freeInstance()


def test_an_exception_in_advance_is_discard_with_the_same_message_on_both_paths(images, caplog):
    md, unzipdir = images["drifter"]
    logger = logging.getLogger("test_export_library_direct")
    direct, python, cls = _pair(md, unzipdir, logger)

    def broken(self, t, dt):
        raise RuntimeError(f"no water at t={t}")

    try:
        for s in (direct, python):
            _start(s)
            s.doStep(0.0, STEP)
        cls.advance, original = broken, cls.__dict__["advance"]
        try:
            with caplog.at_level(logging.DEBUG, logger="test_export_library_direct"):
                statuses = [s._functions["fmi2DoStep"](s.component, STEP, STEP, 1)
                            for s in (direct, python)]
        finally:
            cls.advance = original
        assert statuses == [DISCARD, DISCARD]
        said = [r.getMessage() for r in caplog.records if "no water" in r.getMessage()]
        assert len(said) == 2 and said[0].replace("direct", "python") == said[1]
        assert "step at t=0.1" in said[0] and "RuntimeError" in said[0]
        for s in (direct, python):
            assert s.getBooleanStatus(fmi2Terminated)
        # the time did not advance over the refused step: the same outputs on both
        state = [v.valueReference for v in md.modelVariables
                 if v.causality == "output" and v.type == "Real"]
        assert _bits(direct.getReal(state)) == _bits(python.getReal(state))
    finally:
        for s in (direct, python):
            s.terminate()
            s.freeInstance()



def _slave_object(cls, instance_name):
    """The slave object an instance of this process hosts (its library made it here)."""
    import gc

    (slave,) = [o for o in gc.get_objects()
                if type(o) is cls and getattr(o, "instance_name", None) == instance_name]
    return slave


def test_one_array_with_new_contents_is_resolved_anew_on_both_paths(images):
    """A host passing the same C array with other value references (or another count) gets the
    values of those references: what the library resolved for a list is kept per contents."""
    md, unzipdir = images["controller"]
    reals = [v.valueReference for v in md.modelVariables
             if v.causality == "output" and v.type == "Real"]
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    direct, python, cls = _pair(md, unzipdir)
    rng = random.Random(7)
    try:
        for s in (direct, python):
            _start(s)
        slave = _slave_object(cls, "direct")
        refs, out = (ctypes.c_uint * 6)(), (ctypes.c_double * 6)()
        seen = []
        for k in range(60):
            n = rng.randint(1, 6)
            refs[:n] = rng.sample(reals, n)  # the same array, new contents (and count)
            if k % 3 == 0:  # a set through one array too, then the gets see it
                chosen = rng.sample(inputs, n)
                values = [_value(rng, v) for v in chosen]
                for s in (direct, python):
                    arr = (ctypes.c_uint * 6)()
                    arr[:n] = [v.valueReference for v in chosen]
                    vals = (ctypes.c_double * 6)(*values)
                    assert s._functions["fmi2SetReal"](s.component, arr, n, vals) == 0
            if k % 5 == 4:
                for s in (direct, python):
                    s.doStep(0.1 * k, STEP)
            got = []
            for s in (direct, python):
                assert s._functions["fmi2GetReal"](s.component, refs, n, out) == 0
                got.append(_bits(out[:n]))
            assert got[0] == got[1], refs[:n]
            # and they are these references' values (read in Python, past every cache of the
            # library, which both paths share)
            assert got[0] == _bits([slave._homes[vr][slave._keys[vr]] for vr in refs[:n]])
            seen.append(tuple(refs[:n]))
        assert len(set(seen)) > 40  # mostly other lists through the one array
    finally:
        for s in (direct, python):
            s.terminate()
            s.freeInstance()


def test_tables_replaced_between_calls_are_followed_on_the_direct_path(images):
    """The slave rebuilds its tables (a variable routed to another object, an FMU state
    restored): the next set and get of a list the library resolved before go to the new
    homes, as the Python methods' do."""
    md, unzipdir = images["drifter"]
    by_name = {v.name: v for v in md.modelVariables}
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    outputs = [v.valueReference for v in md.modelVariables
               if v.causality == "output" and v.type == "Real"]
    routed = inputs[0]
    direct, python, cls = _pair(md, unzipdir)
    try:
        for s in (direct, python):
            _start(s)
        slaves = [_slave_object(cls, name) for name in ("direct", "python")]
        owners = [types_namespace() for _ in slaves]
        refs = [v.valueReference for v in inputs]
        for round_ in range(3):
            values = [0.01 * (round_ + 1) * (k + 1) for k in range(len(refs))]
            for s in (direct, python):
                s.setReal(refs, values)
                s.doStep(0.1 * round_, STEP)
            got = [s.getReal(outputs) for s in (direct, python)]
            assert _bits(got[0]) == _bits(got[1])
            # new tables (new tuple objects), one input now living in another object
            for slave, owner in zip(slaves, owners):
                setattr(owner, routed.name, getattr(slave, routed.name))
                slave.route(routed.name, owner)
                slave._tables()
        for s in (direct, python):
            s.setReal(refs, [0.5] * len(refs))
        for slave, owner in zip(slaves, owners):
            assert getattr(owner, routed.name) == 0.5  # written into the routed home
        state = [s.getFMUstate() for s in (direct, python)]
        for s in (direct, python):
            s.setReal(refs, [0.25] * len(refs))
            s.doStep(1.0, STEP)
        for s, st in zip((direct, python), state):
            s.setFMUstate(st)  # the tables rebuilt at the next call
            s.setReal(refs[:1], [0.125])
        got = [s.getReal(outputs + [by_name[routed.name].valueReference]) for s in
               (direct, python)]
        assert _bits(got[0]) == _bits(got[1])
        for s, st in zip((direct, python), state):
            s.freeFMUstate(st)
    finally:
        for s in (direct, python):
            s.terminate()
            s.freeInstance()


def types_namespace():
    import types

    return types.SimpleNamespace()


def test_after_a_reset_the_direct_path_reads_what_the_python_methods_read(images):
    """fmi2Reset makes a new slave object: nothing the library resolved for the old one is
    used for it."""
    md, unzipdir = images["wave_field"]
    direct, python, cls = _pair(md, unzipdir)
    try:
        for s in (direct, python):
            _start(s)
        _run((direct, python), md, random.Random("before reset"), 60)
        direct.reset()
        mask, cls._native_direct = cls._native_direct, 0  # the Python path's new object too
        try:
            python.reset()
        finally:
            cls._native_direct = mask
        for s in (direct, python):
            _start(s)
        compared, _ = _run((direct, python), md, random.Random("after reset"), 200)
        assert compared > 50
    finally:
        for s in (direct, python):
            s.terminate()
            s.freeInstance()
