"""The communication-step loop, written once for every stepper (FMI master, reference, shards).

Per step n (t = n h): ``sample(t, check)`` brings every signal to t (``check``: also verify the
blocks' clocks, at records after the first); at record times ``on_record(t, values())`` runs and a
truthy return ends the loop there; then ``advance(t)`` steps to t + h.  A run resumed from a
checkpoint taken at the record of step ``start`` begins with that step's ``advance``.

Between two records the loop makes only ``advance`` and ``sample`` calls; a stepper whose
``through`` is not None (the FMI master with its C loop) makes them itself, from one record to
the next; with an ``on_progress`` (a progress bar) in stretches of at most ``PROGRESS_STEPS``
steps, ``on_progress`` called after each (a step-by-step stepper calls it after every step).
"""
from __future__ import annotations

PROGRESS_STEPS = 128  #: steps between two progress calls on a stepper's own loop (a bar's tick)


def lockstep(stepper, step: float, n_steps: int, record_every: int, on_record,
             on_progress=None, start: int = 0) -> float | None:
    """Run n_steps steps; returns the time at which on_record asked to stop, else None."""
    through = getattr(stepper, "through", None)
    if through is None:
        def through(n, m, step, check):
            one_by_one(stepper, n, m, step, check, on_progress)
    elif on_progress is not None:
        through = _reporting(through, on_progress)

    if not start:  # (resumed: step start was sampled and recorded before)
        stepper.sample(0 * step, False)
        if on_record(0 * step, stepper.values()):
            return 0 * step
    n = start
    while n < n_steps:
        m = min((n // record_every + 1) * record_every, n_steps)  # the next record
        through(n, m, step, True)
        if on_record(m * step, stepper.values()):
            return m * step
        n = m
    return None


def _reporting(through, on_progress):
    """``through`` in stretches of PROGRESS_STEPS, ``on_progress`` after each: the clocks are
    checked where the whole stretch would have checked them, at its end."""
    def stretches(n, m, step, check):
        while n < m:
            k = min(n + PROGRESS_STEPS, m)
            through(n, k, step, check and k == m)
            on_progress(k)
            n = k
    return stretches


def one_by_one(stepper, n: int, m: int, step: float, check: bool, on_progress=None) -> None:
    """From step n's advance to step m's sample (``check`` there), step by step."""
    for k in range(n, m):
        stepper.advance(k * step)
        if on_progress is not None:
            on_progress(k + 1)
        if k + 1 < m:
            stepper.sample((k + 1) * step, False)
    stepper.sample(m * step, check)
