"""The phase tracker, fed a chunk of records at a time, against its definition record by record."""
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus.model.autonomy import DONE, FAILED, PHASES, SURFACE
from orchestrator.results import PhaseTracker

TOLERANCE = 0.5
CODES = sorted(PHASES)  # -1 failed, 0 estimate ... 4 done


def by_definition(t, x, z, phase):
    """Phase ends, meeting and surfacing from the docstrings' definitions, one record at a time,
    in plain Python (drifter by drifter)."""
    n = len(x[0])
    been = {p: [False] * n for p in CODES if p not in (DONE, FAILED)}
    left = {p: [None] * n for p in been}
    meeting, surfaced, rising = None, None, False

    def point(r):
        xs, zs = [float(v) for v in x[r]], [float(v) for v in z[r]]
        return {"t": t[r], "x": sum(xs) / n, "z": sum(zs) / n, "spread_m": max(xs) - min(xs)}

    for r in range(len(t)):
        for p in been:
            for i in range(n):
                code = phase[r][i]
                been[p][i] = been[p][i] or code == p
                if been[p][i] and left[p][i] is None and (code > p or code == FAILED):
                    left[p][i] = t[r]
        xs = [float(v) for v in x[r]]
        apart = any(math.isnan(v) for v in xs) or not max(xs) - min(xs) < TOLERANCE
        if not rising:
            if meeting is not None and all(code >= SURFACE for code in phase[r]):
                rising = True
            elif apart:
                meeting = None
            elif meeting is None:
                meeting = point(r)
        if surfaced is None and all(code == DONE for code in phase[r]):
            surfaced = point(r)
    ends = {PHASES[p]: (max(left[p][i] for i in range(n) if been[p][i])
                        if any(been[p]) and all(left[p][i] is not None
                                                for i in range(n) if been[p][i]) else None)
            for p in been}
    return ends, meeting, surfaced


def same_point(a, b):
    if a is None or b is None:
        return a is None and b is None
    return a["t"] == b["t"] and all(
        math.isnan(a[k]) and math.isnan(b[k])
        or math.isclose(a[k], b[k], rel_tol=1e-12, abs_tol=1e-12) for k in ("x", "z", "spread_m"))


@st.composite
def runs(draw):
    """Records of a small fleet whose phases move forward now and then (or fail), whose spread
    goes in and out of the tolerance, with NaN positions now and then, cut into chunks."""
    n = draw(st.integers(1, 4))
    m = draw(st.integers(1, 60))
    phase = [draw(st.lists(st.sampled_from(CODES[1:4]), min_size=n, max_size=n))]
    for _ in range(m - 1):
        row = list(phase[-1])
        for i in range(n):
            move = draw(st.integers(0, 9))
            if move == 0 and row[i] not in (DONE, FAILED):
                row[i] += 1
            elif move == 1 and draw(st.booleans()) and draw(st.booleans()):
                row[i] = FAILED
        phase.append(row)
    base = draw(st.lists(st.floats(-10, 10), min_size=n, max_size=n))
    scale = draw(st.lists(st.sampled_from([0.0, 0.01, 0.2, 1.0, 3.0, math.nan]),
                          min_size=m, max_size=m))
    x = [[b * s for b in base] for s in scale]
    z = [[-1.0 - r - i for i in range(n)] for r in range(m)]
    t = [0.1 * r for r in range(m)]
    cuts = sorted(set(draw(st.lists(st.integers(0, m), max_size=5))) | {0, m})
    return t, x, z, phase, cuts


@settings(max_examples=300, deadline=None)
@given(runs())
def test_chunks_give_what_the_definition_gives_record_by_record(run):
    t, x, z, phase, cuts = run
    tracker = PhaseTracker(len(x[0]), TOLERANCE)
    T, X, Z, P = (np.array(a, dtype=float) for a in (t, x, z, phase))
    for lo, hi in zip(cuts, cuts[1:]):
        tracker.update(T[lo:hi], X[lo:hi], Z[lo:hi], P[lo:hi])
    ends, meeting, surfaced = by_definition(t, x, z, phase)
    assert tracker.phase_ends() == ends
    assert same_point(tracker.meeting, meeting), (tracker.meeting, meeting)
    assert same_point(tracker.surfaced, surfaced), (tracker.surfaced, surfaced)


def test_one_record_at_a_time_is_a_chunk_of_one():
    """``tracker(t, x, z, phase)`` is ``update`` on one record: met at 0.1, apart at 0.2, met
    again at 0.3 until all rise at 0.5; the first drifter's rendezvous ends at 0.4."""
    tracker = PhaseTracker(2, TOLERANCE)
    records = [(0.0, [0.0, 2.0], [2, 2]), (0.1, [0.0, 0.1], [2, 2]), (0.2, [0.0, 1.0], [2, 2]),
               (0.3, [0.0, 0.2], [2, 2]), (0.4, [0.0, 0.1], [3, 2]), (0.5, [0.0, 3.0], [3, 3])]
    for t, x, phase in records:
        tracker(t, np.array(x), np.array([-1.0, -2.0]), np.array(phase, dtype=float))
    assert tracker.meeting["t"] == 0.3 and math.isclose(tracker.meeting["spread_m"], 0.2)
    assert tracker.phase_ends()["rendezvous"] == 0.5 and tracker.surfaced is None


@given(st.lists(st.sampled_from([*CODES, math.nan]), max_size=6))
def test_the_mission_is_over_when_one_failed_or_every_drifter_is_done(codes):
    from orchestrator.driver import mission_over

    why = mission_over(np.array(codes, dtype=float))
    if any(c == FAILED for c in codes):
        assert why == "failed"
    elif codes and all(c == DONE for c in codes):
        assert why == "done"
    else:
        assert why is None
