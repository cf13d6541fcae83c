"""The one run driver: records, the stop rule and errors, over a stepper (FMI master, shards or
the reference).

A stepper advances a whole fleet over communication steps and knows nothing of records or of
when a mission is over; this driver knows nothing of FMI, processes or integrators.  The stepper's
``run`` calls ``on_record(t, values)`` at every record time (``lockstep`` for the master and the
reference; a protocol step across processes for shards), where the driver records and applies
the stop rule: the run ends when every drifter has surfaced ("done") or one estimator failed.

However the run ends (stop time, mission over, a fault, Ctrl-C) the recorder is closed with the
reason, so its files hold every record made.
"""
from __future__ import annotations

import time
from typing import Protocol

import numpy as np

from fmus.model.autonomy import DONE, FAILED
from .faults import Fault, InterfaceError
from .mission import Mission, MissionError
from .observers.recorder import Recorder
from .results import Results


class Stepper(Protocol):
    steps_done: int  #: FMU steps made (0 for the reference)
    t: float  #: the communication point being worked on

    def setup(self) -> None: ...  # everything before t = 0; InterfaceError: nothing ran

    def run(self, step: float, n_steps: int, record_every: int, on_record,
            on_progress=None) -> float | None: ...  # on_record(t, signal -> per drifter)

    def failures(self) -> dict[int, str]: ...  # drifter index -> why its estimator failed

    def close(self) -> None: ...


def mission_over(phase: np.ndarray) -> str | None:
    """Why the run should stop at this record: "done" (all surfaced) or "failed", else None."""
    codes = set(np.asarray(phase).tolist())  # (a few drifters: cheaper than numpy's reductions)
    if FAILED in codes:
        return "failed"
    if codes == {DONE}:
        return "done"
    return None


def drive(mission: Mission, stepper: Stepper, recorder: Recorder, progress=None,
          checkpoints=None) -> Results:
    """Run ``stepper`` through the mission; returns the recorder's results.  ``checkpoints``
    (orchestrator/checkpoint.py) saves the run's state as it goes, or resumes a saved one."""
    sim = mission.simulation
    error, interrupted = "stopped by an unexpected error", False
    started = time.perf_counter()
    start = 0
    try:
        try:
            try:
                stepper.setup()
                if checkpoints is not None:  # checkpoint hook: can the FMUs save? resumed?
                    start = checkpoints.begin(stepper, recorder)
            except (InterfaceError, MissionError):  # (a resume refused: checkpoint.py)
                recorder.discard()  # nothing ran: leave no empty trajectories file behind
                raise
            started = time.perf_counter()
            outcome = {}

            def on_record(t, values):
                recorder(t, values)
                outcome["why"] = mission_over(values["phase"])
                if checkpoints is not None and outcome["why"] is None:  # checkpoint hook
                    checkpoints.at_record(t, round(t / sim.step), sim.n_steps, stepper, recorder)
                return outcome["why"]

            resumed = {"start": start} if start else {}
            stepper.run(sim.step, sim.n_steps, sim.record_every, on_record, progress, **resumed)
            why = outcome.get("why")
            error = _estimation_failure(stepper.t, stepper.failures()) if why == "failed" else None
        except Fault as exc:
            error = str(exc)
        except KeyboardInterrupt:
            error, interrupted = f"interrupted by the user at t={stepper.t:g} s", True
        finally:
            wall = time.perf_counter() - started
            stepper.close()
    finally:
        recorder.close(error, interrupted)
    if checkpoints is not None:  # checkpoint hook: a completed run needs none
        checkpoints.end(error is None and not interrupted)
    return recorder.results(wall_s=wall, fmu_steps=stepper.steps_done, error=error,
                            interrupted=interrupted)


def _estimation_failure(t: float, failures: dict[int, str]) -> str:
    lines = [f"drifter {i}: {reason or 'no reason given'}" for i, reason in sorted(failures.items())]
    return (f"estimation failed at t={t:g} s, mission stopped before the rendezvous: "
            + "; ".join(lines))

