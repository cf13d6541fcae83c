"""The one run driver: records, the stop rule and errors, over a stepper (FMI master or reference).

A stepper advances a whole fleet over communication steps and knows nothing of records or of
when a mission is over; this driver knows nothing of FMI or of integrators.  Per step n
(t = n h):

``lockstep`` samples every signal at t, hands ``stepper.values()`` to the recorder at record
times, where the stop rule reads the phases (the run ends when every drifter has surfaced,
"done", or one estimator failed), then advances to t + h.

However the run ends (stop time, mission over, a fault, Ctrl-C) the recorder is closed with the
reason, so its files hold every record made.
"""
from __future__ import annotations

import time
from typing import Protocol

import numpy as np

from fmus.model.autonomy import DONE, FAILED
from .lockstep import lockstep
from .master import Fault, InterfaceError
from .mission import Mission
from .observers.recorder import Recorder
from .results import Results


class Stepper(Protocol):
    steps_done: int  #: FMU steps made (0 for the reference)
    t: float  #: the communication point being worked on

    def setup(self) -> None: ...  # everything before t = 0; InterfaceError: nothing ran

    def begin(self, step: float) -> None: ...  # once, before the first sample

    def sample(self, t: float, check: bool) -> None: ...

    def values(self) -> dict[str, np.ndarray]: ...  # signal -> per drifter, in mission order

    def advance(self, t: float) -> None: ...

    def failures(self) -> dict[int, str]: ...  # drifter index -> why its estimator failed

    def close(self) -> None: ...


def mission_over(phase: np.ndarray) -> str | None:
    """Why the run should stop at this record: "done" (all surfaced) or "failed", else None."""
    if np.any(phase == FAILED):
        return "failed"
    if phase.size and np.all(phase == DONE):
        return "done"
    return None


def drive(mission: Mission, stepper: Stepper, recorder: Recorder, progress=None) -> Results:
    """Run ``stepper`` through the mission; returns the recorder's results."""
    sim = mission.simulation
    error, interrupted = "stopped by an unexpected error", False
    started = time.perf_counter()
    try:
        try:
            try:
                stepper.setup()
            except InterfaceError:
                recorder.discard()  # nothing ran: leave no empty trajectories file behind
                raise
            started = time.perf_counter()
            outcome = {}

            def on_record(t, values):
                recorder(t, values)
                outcome["why"] = mission_over(values["phase"])
                return outcome["why"]

            stepper.begin(sim.step)
            lockstep(stepper, sim.step, sim.n_steps, sim.record_every, on_record, progress)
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
    return recorder.results(wall_s=wall, fmu_steps=stepper.steps_done, error=error,
                            interrupted=interrupted)


def _estimation_failure(t: float, failures: dict[int, str]) -> str:
    lines = [f"drifter {i}: {reason or 'no reason given'}" for i, reason in sorted(failures.items())]
    return (f"estimation failed at t={t:g} s, mission stopped before the rendezvous: "
            + "; ".join(lines))


from .api import make_callable  # noqa: E402 - orchestrator.run(...) is api.run

make_callable(__name__)
