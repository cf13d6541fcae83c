"""A phase's calls made by one C function (orchestrator/phase_calls.py) against the same calls
made one by one: the same calls in the same order with the same arguments (FMI 2.0 and FMI 3.0),
the stop at the first status worse than Warning, the call that left a Python exception named; and
a mission's records bit for bit the same with and without batches (one process, the same FMUs).
The FMI 3.0 blocks' missions: tests/test_fmi3.py."""
from __future__ import annotations

import ctypes
import pathlib
import shutil
import subprocess
import sysconfig

import numpy as np
import pytest

from orchestrator import fmi, lockstep, mission, phase_calls, system
from orchestrator.master import Master

ROOT = pathlib.Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(phase_calls.runner() is None,
                                reason="no gcc: phase calls are not compiled here")

FAKE_FMU = r'''
#include <Python.h>
#include <stdbool.h>
#include <stddef.h>
/* a component is an int: the status its next call answers (-1: raise a Python error) */
static int log_[64][4];
static double times[64];
static int made;
static int answer(int *c, int what, const unsigned *vr, size_t n)
{
    log_[made][0] = what;
    log_[made][1] = vr ? (int)vr[0] : -1;
    log_[made][2] = (int)n;
    made++;
    if (*c < 0) {
        PyErr_SetString(PyExc_RuntimeError, "raised in the FMU");
        return 0;
    }
    return *c;
}
int fmi2SetReal(int *c, const unsigned *vr, size_t n, const double *v)
{ times[made] = v[0]; return answer(c, 1, vr, n); }
int fmi2GetReal(int *c, const unsigned *vr, size_t n, double *v)
{ v[0] = 42.0; return answer(c, 2, vr, n); }
int fmi2DoStep(int *c, double t, double h, int flag)
{ times[made] = t + 1000.0 * h; log_[made][3] = flag; return answer(c, 3, NULL, 0); }
/* FMI 3.0: the log's fourth column is nValues (a get, a set) or the flag (a doStep) */
int fmi3SetFloat64(int *c, const unsigned *vr, size_t n, const double *v, size_t nv)
{ times[made] = v[0]; log_[made][3] = (int)nv; return answer(c, 4, vr, n); }
int fmi3GetFloat64(int *c, const unsigned *vr, size_t n, double *v, size_t nv)
{ v[0] = 43.0; log_[made][3] = (int)nv; return answer(c, 5, vr, n); }
int fmi3DoStep(int *c, double t, double h, bool flag, bool *event, bool *terminate, bool *early,
               double *last)
{
    times[made] = t + 1000.0 * h;
    log_[made][3] = flag;
    *event = true, *terminate = false, *early = true, *last = t + 0.5 * h;
    return answer(c, 6, NULL, 0);
}
int calls_made(void) { return made; }
int call_log(int k, int i) { return log_[k][i]; }
double call_time(int k) { return times[k]; }
void reset(void) { made = 0; }
'''


@pytest.fixture(scope="module")
def fake(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("no gcc")
    tmp = tmp_path_factory.mktemp("fake_fmu")
    (tmp / "fake.c").write_text(FAKE_FMU)
    subprocess.run(["gcc", "-O2", "-shared", "-fPIC", "-I", sysconfig.get_paths()["include"],
                    "-o", str(tmp / "fake.so"), str(tmp / "fake.c")], check=True)
    lib = ctypes.PyDLL(str(tmp / "fake.so"))
    lib.call_time.restype = ctypes.c_double
    return lib


def _arguments(statuses):
    """Three fake components answering ``statuses``, a value to set and a slot to get into."""
    comps = [ctypes.c_int(s) for s in statuses]
    ptrs = [ctypes.c_void_p(ctypes.addressof(c)) for c in comps]
    values = (ctypes.c_double * 2)(7.5, 0.0)
    vr_set, vr_get = (ctypes.c_uint * 1)(11), (ctypes.c_uint * 1)(22)
    ptr = ctypes.cast(values, ctypes.POINTER(ctypes.c_double))
    out = ctypes.cast(ctypes.addressof(values) + 8, ctypes.POINTER(ctypes.c_double))
    return comps, ptrs, values, vr_set, vr_get, ptr, out


def _calls(lib, statuses, t, h):
    """set, doStep, get on three components answering ``statuses`` (the caller keeps the
    components alive)."""
    comps, ptrs, values, vr_set, vr_get, ptr, out = _arguments(statuses)
    calls = ((lib.fmi2SetReal, (ptrs[0], vr_set, ctypes.c_size_t(1), ptr)),
             (lib.fmi2DoStep, (ptrs[1], t, h, ctypes.c_int(1))),
             (lib.fmi2GetReal, (ptrs[2], vr_get, ctypes.c_size_t(1), out)))
    return calls, comps, values


def _calls3(lib, statuses, t, h):
    """The FMI 3.0 twins of ``_calls`` (nValues 3, unlike the count 1, so that a swap shows),
    and the doStep's outputs (``fmi.step_outputs``: the objects the master passes)."""
    comps, ptrs, values, vr_set, vr_get, ptr, out = _arguments(statuses)
    one, three = ctypes.c_size_t(1), ctypes.c_size_t(3)
    outputs, refs = fmi.step_outputs()
    calls = ((lib.fmi3SetFloat64, (ptrs[0], vr_set, one, ptr, three)),
             (lib.fmi3DoStep, (ptrs[1], t, h, ctypes.c_bool(True), *refs)),
             (lib.fmi3GetFloat64, (ptrs[2], vr_get, one, out, three)))
    return calls, (comps, refs), values, outputs


def _log(lib):
    return [(*(lib.call_log(k, i) for i in range(4)), lib.call_time(k))
            for k in range(lib.calls_made())]


def test_a_batch_makes_the_calls_the_loop_makes_reading_the_time_when_called(fake):
    t, h = ctypes.c_double(0.0), ctypes.c_double(0.1)
    calls, _alive, values = _calls(fake, [0, 0, 0], t, h)
    fake.reset()
    t.value = 2.5  # set after the batch was built: read when the call is made
    for fn, args in calls:
        assert fn(*args) == 0
    one_by_one = _log(fake)
    batch = phase_calls.batch(calls)
    fake.reset()
    values[1] = 0.0
    run, arguments, n, _, _ = batch
    assert run(*arguments) == n == 3
    assert _log(fake) == one_by_one
    assert one_by_one == [(1, 11, 1, 0, 7.5), (3, -1, 0, 1, 2.5 + 100.0), (2, 22, 1, 0, 0.0)]
    assert values[1] == 42.0


@pytest.mark.parametrize("status", [2, 3, 4])
def test_a_batch_stops_at_the_first_status_worse_than_warning(fake, status):
    t, h = ctypes.c_double(0.0), ctypes.c_double(0.1)
    calls, _alive, _ = _calls(fake, [1, status, 0], t, h)
    run, arguments, n, answer, _ = phase_calls.batch(calls)
    fake.reset()
    assert run(*arguments) == 1 and answer.value == status
    assert fake.calls_made() == 2  # the get after the failed step is never made


def test_a_python_error_left_by_a_call_surfaces_naming_that_call(fake):
    t, h = ctypes.c_double(0.0), ctypes.c_double(0.1)
    calls, _alive, _ = _calls(fake, [0, -1, 0], t, h)
    run, arguments, _, _, at = phase_calls.batch(calls)
    fake.reset()
    with pytest.raises(RuntimeError, match="raised in the FMU"):
        run(*arguments)
    assert at.value == 1 and fake.calls_made() == 2


def test_what_is_not_a_plain_call_of_reals_has_no_batch(fake):
    t, h = ctypes.c_double(0.0), ctypes.c_double(0.1)
    calls, _alive, _ = _calls(fake, [0, 0, 0], t, h)
    python = (lambda *a: 0, calls[0][1])  # a manipulator's function
    assert phase_calls.batch((python, *calls[1:])) is None
    calls3, _alive3, _, outputs = _calls3(fake, [0, 0, 0], t, h)
    assert phase_calls.batch(calls3) is not None
    odd = (calls3[2][0], (*calls3[2][1][:4], ctypes.c_int(3)))  # nValues not a size_t
    assert phase_calls.batch((calls3[0], odd)) is None
    fn, args = calls3[1]
    byref = (fn, (*args[:4], *(ctypes.byref(o) for o in outputs)))  # no address to read
    assert phase_calls.batch((calls3[0], byref)) is None
    wrong = (fn, (*args[:4], *args[5:], args[4]))  # lastSuccessfulTime where a flag goes
    assert phase_calls.batch((calls3[0], wrong)) is None


def _one_by_one3(lib, statuses, t, h):
    calls, alive, values, outputs = _calls3(lib, statuses, t, h)
    lib.reset()
    for fn, args in calls:
        fn(*args)
    return _log(lib), list(values), [o.value for o in outputs]


def test_fmi3_calls_made_by_c_are_the_calls_python_makes(fake):
    """nValues after the values, the flag as an fmi3Boolean, the doStep's outputs written where
    the master reads them; in a batch, in a program, and in a program between FMI 2.0 calls."""
    t, h = ctypes.c_double(2.5), ctypes.c_double(0.1)
    python_log, python_values, python_outputs = _one_by_one3(fake, [0, 0, 0], t, h)
    assert python_log == [(4, 11, 1, 3, 7.5), (6, -1, 0, 1, 2.5 + 100.0), (5, 22, 1, 3, 0.0)]
    assert python_values == [7.5, 43.0] and python_outputs == [True, False, True, 2.55]
    for how in ("batch", "program"):
        calls, _alive, values, outputs = _calls3(fake, [0, 0, 0], t, h)
        fake.reset()
        if how == "batch":
            run, arguments, n, _, _ = phase_calls.batch(calls)
            assert run(*arguments) == n == 3
        else:
            assert _program(calls).run(0) == 3
        assert _log(fake) == python_log, how
        assert list(values) == python_values and [o.value for o in outputs] == python_outputs
    calls2, _alive2, values2 = _calls(fake, [0, 0, 0], t, h)
    calls3, _alive3, values3, _ = _calls3(fake, [0, 0, 0], t, h)
    mixed = (calls2[0], calls3[1], calls2[2], calls3[2])
    fake.reset()
    for fn, args in mixed:
        fn(*args)
    one_by_one = _log(fake)
    fake.reset()
    values2[1] = values3[1] = 0.0
    assert _program(mixed).run(0) == 4 and _log(fake) == one_by_one
    assert [what for what, *_ in one_by_one] == [1, 6, 2, 5]
    assert (values2[1], values3[1]) == (42.0, 43.0)


@pytest.mark.parametrize("status", [1, 2, 3, 4, -1])
def test_an_fmi3_call_stops_c_where_it_fails_and_is_named(fake, status):
    """fmi3 statuses are FMI 2.0's numbers: Warning goes on, Discard, Error, Fatal stop, as a
    Python exception the call leaves does."""
    t, h = ctypes.c_double(0.0), ctypes.c_double(0.1)
    calls, _alive, _, _ = _calls3(fake, [0, status, 0], t, h)
    program = _program(calls)
    fake.reset()
    if status < 0:
        with pytest.raises(RuntimeError, match="raised in the FMU"):
            program.run(0)
        assert program.at.value == 1 and fake.calls_made() == 2
    elif status == 1:
        assert program.run(0) == 3 and fake.calls_made() == 3
    else:
        assert program.run(0) == 1 and program.status.value == status
        assert program.at.value == 1 and fake.calls_made() == 2


def test_an_fmi3_clock_stops_c_only_where_its_reported_time_is_off():
    t, reported = ctypes.c_double(2.0), ctypes.c_double(2.0)
    program = phase_calls.Program([phase_calls.reported_time_op(reported, t)], ())
    assert program.run(0) == 1
    reported.value = 2.0 + 1.5e-9  # within 1e-9 of t, relative: fine
    assert program.run(0) == 1
    reported.value = 2.0 + 2.5e-9
    assert program.run(0) == 0
    t.value = reported.value = 0.5
    assert program.run(0) == 1
    reported.value = 0.5 + 2e-9  # below 1 s: absolute
    assert program.run(0) == 0


def _program(calls, extra=()):
    ops = [phase_calls.call_op(e) for e in phase_calls.entries(calls)] + list(extra)
    return phase_calls.Program(ops, (calls,))


def test_a_program_makes_the_calls_and_stops_where_python_is_needed(fake):
    t, h = ctypes.c_double(2.5), ctypes.c_double(0.1)
    calls, _alive, values = _calls(fake, [0, 0, 0], t, h)
    fake.reset()
    for fn, args in calls:
        fn(*args)
    one_by_one = _log(fake)
    buf = np.array([1.0, 2.0, 3.0, 4.0])
    dst, src = np.array([0, 1], dtype=np.intp), np.array([3, 2], dtype=np.intp)
    program = _program(calls, [phase_calls.gather_op(buf, dst, src),
                               phase_calls.finite_op(buf, 4)])
    fake.reset()
    values[1] = 0.0
    assert program.run(0) == len(program) == 5
    assert _log(fake) == one_by_one and values[1] == 42.0
    assert buf.tolist() == [4.0, 3.0, 3.0, 4.0]  # buf[dst] = buf[src]
    buf[2] = np.inf
    assert program.run(0) == 4  # stops at the finite check, after the calls and the copy
    fake.reset()
    assert program.run(1) == 4 and fake.calls_made() == 2  # from op 1 on


@pytest.mark.parametrize("status", [2, 3, 4, -1])
def test_a_program_stops_at_a_failed_call_and_names_it(fake, status):
    t, h = ctypes.c_double(0.0), ctypes.c_double(0.1)
    calls, _alive, _ = _calls(fake, [1, status, 0], t, h)
    program = _program(calls)
    fake.reset()
    if status < 0:
        with pytest.raises(RuntimeError, match="raised in the FMU"):
            program.run(0)
    else:
        assert program.run(0) == 1 and program.status.value == status
    assert program.at.value == 1 and fake.calls_made() == 2


def test_steps_of_a_program_write_each_step_s_time_and_stop_where_a_call_fails(fake):
    t, h = ctypes.c_double(-1.0), ctypes.c_double(0.1)
    calls, comps, _ = _calls(fake, [0, 0, 0], t, h)  # set, doStep, get
    program = _program(calls)
    run = program.steps(t, 0.5)
    fake.reset()
    # step 2 from op 1 (its doStep: t was written by the caller), step 3 whole, step 4 up to op 1
    t.value = 2 * 0.5
    assert run(1, 1, 2, 4) == len(program) and program.k.value == 4 and t.value == 4 * 0.5
    log = _log(fake)
    assert [what for what, *_ in log] == [3, 2, 1, 3, 2, 1]  # step, get; set, step, get; set
    assert [time for what, *_, time in log if what == 3] == [1.0 + 100.0, 1.5 + 100.0]
    comps[1].value = 3  # the doStep answers fmi2Error
    fake.reset()
    t.value = 5 * 0.5
    assert run(0, 1, 5, 9) == 1 and program.k.value == 5 and program.status.value == 3
    assert fake.calls_made() == 2 and _log(fake)[1][4] == 2.5 + 100.0
    comps[1].value, comps[2].value = 0, -1  # the get raises a Python error
    fake.reset()
    with pytest.raises(RuntimeError, match="raised in the FMU"):
        run(1, 1, 7, 9)
    assert program.at.value == 2 and program.k.value == 7 and fake.calls_made() == 2


def test_the_checks_stop_when_a_typed_runner_would_make_calls():
    buf = np.array([0.0, 7.0, -0.0, np.nan])
    slots = np.array([1, 3], dtype=np.intp)
    last, primed = np.array([7.0, np.nan]), np.zeros(1, dtype=np.int64)
    seen, now = np.full(1, -1, dtype=np.int64), np.zeros(1, dtype=np.int64)
    changed = phase_calls.Program([phase_calls.changed_op(buf, slots, last, primed)], ())
    epoch = phase_calls.Program([phase_calls.epoch_op(seen, now)], ())
    stop = phase_calls.Program([phase_calls.stop_op()], ())
    assert changed.run(0) == 0  # never looked at
    primed[0] = 1
    assert changed.run(0) == 1  # the same bytes (NaN too)
    buf[1] = 7.5
    assert changed.run(0) == 0
    last[0] = 7.5
    buf[3] = -np.nan  # another NaN's bytes
    assert changed.run(0) == 0
    assert epoch.run(0) == 0
    seen[0] = 0
    assert epoch.run(0) == 1 and stop.run(0) == 0


def _unbatched(monkeypatch, how: str) -> None:
    """"phases": a C call per phase, no programs; "one by one": no C calls at all."""
    monkeypatch.setattr(phase_calls, "ops_runner", lambda: None)
    if how == "one by one":
        monkeypatch.setattr(phase_calls, "batch", lambda calls: None)


def _records(fmus, how: str, monkeypatch):
    if how != "program":
        _unbatched(monkeypatch, how)
    m = mission.load(ROOT / "examples" / "fig2_rendezvous.toml", ["simulation.stop_time=40"])
    master = Master(system.build(m), fmus)
    rows = []
    try:
        master.setup(0.0, 40.0)
        assert any(p.batch is not None for p in master._schedule) == (how != "one by one")
        assert (master._programs is not None) == (how == "program")
        master.run(m.simulation.step, m.simulation.n_steps, m.simulation.record_every,
                   lambda t, values: rows.append((t, {k: v.copy() for k, v in values.items()})))
    finally:
        master.close()
        monkeypatch.undo()
    return rows, master.steps_done


@pytest.mark.parametrize("other", ["phases", "one by one"])
def test_a_mission_records_the_same_bits_with_programs_batches_or_neither(fmus, monkeypatch,
                                                                          other):
    with_programs, steps = _records(fmus, "program", monkeypatch)
    without, steps_without = _records(fmus, other, monkeypatch)
    assert steps == steps_without > 0 and len(with_programs) == len(without) > 10
    for (t, a), (u, b) in zip(with_programs, without):
        assert t == u and a.keys() == b.keys()
        for key in a:
            assert np.array_equal(a[key], b[key], equal_nan=True), (t, key)
            assert a[key].tobytes() == b[key].tobytes()


def test_the_typed_calls_are_made_when_due_as_without_programs(fmus, monkeypatch):
    """An estimating mission whose drifters change phase (Integer outputs, guarded by their
    revision, and Integer inputs set when changed): the same typed calls at the same times."""
    STOP = 180.0  # the estimation ends at ~173 s, the consensus a second later

    def typed_calls(how):
        if how != "program":
            _unbatched(monkeypatch, how)
        m = mission.load(ROOT / "examples" / "fig2.toml", [f"simulation.stop_time={STOP}"])
        master = Master(system.build(m), fmus)
        made = []
        try:
            master.setup(0.0, STOP)
            typed = {(live.name, what) for p in master._schedule if p.typed is not None
                     for live, what in p.typed.who}
            for name, what in sorted(typed):
                master.manipulate(name, what, lambda call, t, name=name, what=what:
                                  made.append((t, name, what)) or call())
            phases = [p.typed is not None for p in master._schedule]
            master.run(m.simulation.step, m.simulation.n_steps, m.simulation.record_every,
                       lambda t, values: None)
        finally:
            master.close()
            monkeypatch.undo()
        return made, master.steps_done, phases

    made, steps, phases = typed_calls("program")
    assert any(phases) and max(t for t, *_ in made) > 170  # made again when the phases changed
    assert typed_calls("one by one") == (made, steps, phases)


def test_a_progress_bar_keeps_the_c_loop_and_the_same_records(fmus, monkeypatch):
    """With ``on_progress`` (a terminal's progress bar) the master still steps in its C loop, in
    stretches of at most PROGRESS_STEPS between records further apart than that: the records
    are the bits of a run without it, the progress reaches every stretch's end in order and
    ends at the last step."""
    m = mission.load(ROOT / "examples" / "fig2_rendezvous.toml",
                     ["simulation.stop_time=40", "simulation.record_interval=30"])

    def run(on_progress):
        master = Master(system.build(m), fmus)
        rows, stretches = [], []
        try:
            master.setup(0.0, 40.0)
            fast = master._through
            monkeypatch.setattr(master, "_through", lambda n, k, *a: stretches.append((n, k))
                                or fast(n, k, *a))
            master.run(m.simulation.step, m.simulation.n_steps, m.simulation.record_every,
                       lambda t, v: rows.append((t, {k: x.copy() for k, x in v.items()})),
                       on_progress)
        finally:
            master.close()
        return rows, stretches, master.steps_done

    plain, whole, steps = run(None)
    done = []
    rows, stretches, steps_with = run(done.append)
    assert steps_with == steps > 0 and len(rows) == len(plain) == 3
    for (t, a), (u, b) in zip(rows, plain):
        assert t == u and all(a[key].tobytes() == b[key].tobytes() for key in a), t
    assert len(whole) == 2 and len(stretches) > 3  # split between the records 0, 300, 400
    assert done == [k for _, k in stretches] and done[-1] == m.simulation.n_steps
    assert all(0 < k - n <= lockstep.PROGRESS_STEPS for n, k in stretches)
