"""The Integer and Boolean calls of a phase, made only when needed.

Integer and Boolean values (flags, counts, codes) change a few times a run: an instance is set
them only when they changed, and read them only when its ``discrete_revision`` output (if it has
one, docs/interfaces.md) changed, so the typed calls cost nothing in most steps.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np


class TypedCalls(NamedTuple):
    """A phase's fmi2Set/GetInteger and fmi2Set/GetBoolean calls, made only when needed
    (``runner`` turns them into the phase's ``run_typed``).

    A set phase (``src`` given) copies ``ibuffer[src]`` to the calls' input slots ``dst`` and
    makes the calls whose values changed since it last made them (call k's values start at
    ``starts[k]``); it looks only after a typed value was fetched or received (``epoch``
    moved).  A get phase makes the ``guarded`` calls of an instance only when its
    ``discrete_revision``, read by the phase's Real call just before (``buffer[revisions]``, one
    per guarded call), changed, and the ``always`` calls (instances without one) every time.
    """
    calls: tuple  #: (function, arguments), as CompiledPhase.calls
    who: tuple
    src: np.ndarray | None = None
    dst: np.ndarray | None = None
    starts: np.ndarray | None = None
    guarded: np.ndarray | None = None  #: indices into calls
    revisions: np.ndarray | None = None  #: buffer slot of each guarded call's revision
    always: tuple = ()  #: indices into calls


def runner(part: TypedCalls, ib: np.ndarray, buf: np.ndarray, epoch: list, raise_failed):
    """``run(t)``: the calls of ``part`` that are due, as a closure over prebuilt arrays (the hot
    loop's cost while nothing changed: an integer compare for a set phase, one gather and a bytes
    compare for a get phase).  ``epoch[0]`` moves whenever typed values may have changed in
    ``ib``; ``raise_failed(calls, who, args, stepping, t, status, exc)`` raises the Fault of a
    failed call.

    ``run.due`` says how to tell, without calling ``run``, that it would make no call (for the
    master's C loop, phase_calls.py): ``("epoch", seen)``: not while ``seen[0] == epoch[0]``;
    ``("changed", revisions, last, primed)``: not while ``primed[0]`` and ``buf[revisions]``
    holds the bytes of ``last``; None: it may make calls every time."""
    calls, who = part.calls, part.who
    memo = [None, None]  # a set phase's last bytes, last values
    seen = np.full(1, -1, dtype=np.int64)  # the epoch a set phase last looked at
    primed = np.zeros(1, dtype=np.int64)  # a get phase: its revisions looked at (in ``last``)

    def make(due, t):
        status, args = 0, None
        try:
            for k in due:
                fn, args = calls[k]
                status = fn(*args)
                if status > 1:
                    break
            else:
                return
            exc = None
        except Exception as error:  # noqa: BLE001 - as in _run_phases
            exc = error
        memo[0] = memo[1] = None  # not all made: make them all next time
        primed[0] = 0
        raise_failed(calls, who, args, False, t, status if exc is None else None, exc)

    if part.src is not None:
        src, dst, starts, every = part.src, part.dst, part.starts, range(len(calls))

        def run_set(t):
            if seen[0] == epoch[0]:
                return  # no typed value fetched or received since: none changed
            seen[0] = epoch[0]
            values = ib[src]
            key = values.tobytes()
            if key == memo[0]:
                return
            due = (every if memo[0] is None else
                   np.flatnonzero(np.logical_or.reduceat(values != memo[1], starts)))
            ib[dst] = values
            memo[0], memo[1] = key, values
            make(due, t)

        run_set.due = ("epoch", seen)
        return run_set
    always, guarded, revisions = part.always, part.guarded, part.revisions
    if guarded is None or not len(guarded):
        def run_always(t):
            epoch[0] += 1
            make(always, t)

        run_always.due = None
        return run_always
    last = np.zeros(len(revisions))  # the revisions last looked at, valid once primed

    def run_get(t):
        values = buf[revisions]
        if primed[0] and values.tobytes() == last.tobytes():
            if always:
                epoch[0] += 1
                make(always, t)
            return
        due = guarded[values != last] if primed[0] else guarded
        last[:], primed[0] = values, 1
        epoch[0] += 1
        make((*due.tolist(), *always), t)

    run_get.due = None if always else ("changed", revisions, last, primed)
    return run_get
