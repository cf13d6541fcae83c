"""mission -> system graph -> master -> Results: the co-simulation data path in one function."""
from __future__ import annotations

from pathlib import Path

from . import build as fmu_build
from . import system as system_mod
from .master import Interrupted, run_system
from .mission import Mission
from .observers.recorder import Recorder
from .results import Results


def simulate(mission: Mission, fmus: dict[str, Path] | None = None, progress=None,
             recorder: Recorder | None = None) -> Results:
    """Co-simulate the mission on the FMUs (default: ours, built if needed).

    Records go to ``recorder`` (default: all kept in memory); it is closed here however the run
    ends, so its files hold every record made, also after a fault or a KeyboardInterrupt.
    """
    fmus = fmus or fmu_build.ensure_built()
    system = system_mod.build(mission)
    recorder = recorder or Recorder(mission, "co-simulation")
    sim = mission.simulation
    error = "stopped by an unexpected error"
    steps, wall, interrupted = 0, 0.0, False
    try:
        steps, wall, fault = run_system(system, fmus, sim.step, sim.n_steps * sim.step,
                                        sim.record_every, recorder, progress)
        error = str(fault) if fault else None
        interrupted = isinstance(fault, Interrupted)
    finally:
        recorder.close(error, interrupted)
    return recorder.results(wall_s=wall, fmu_steps=steps, error=error, interrupted=interrupted)
