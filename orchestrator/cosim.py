"""mission -> system graph -> master -> Results: the co-simulation data path in one function."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from . import build as fmu_build
from . import system as system_mod
from .autonomy import DONE, FAILED
from .master import Block, Fault, InterfaceError, Master
from .mission import Mission
from .observers.recorder import Recorder
from .results import Results


def blocks_for(mission: Mission, fmus: dict[str, Path] | None = None) -> dict[str, Block]:
    """Our FMUs (built if needed) for each role, replaced by the mission's ``[blocks.*]``."""
    blocks = {role: Block(path, built_here=True)
              for role, path in (fmus or fmu_build.ensure_built()).items()}
    for role, spec in mission.blocks:
        blocks[system_mod.BLOCK_ROLE[role]] = Block(spec.fmu, dict(spec.map), dict(spec.parameters),
                                                    built_here=fmu_build.is_project_fmu(spec.fmu))
    return blocks


def mission_over(phase: np.ndarray) -> str | None:
    """Why the run should stop at this record: "done" (all surfaced) or "failed", else None."""
    if np.any(phase == FAILED):
        return "failed"
    if phase.size and np.all(phase == DONE):
        return "done"
    return None


def simulate(mission: Mission, fmus: dict[str, Path] | None = None, progress=None,
             recorder: Recorder | None = None, processes: int = 1, transport=None) -> Results:
    """Co-simulate the mission on the FMUs; the run ends at stop_time, when every drifter has
    surfaced, or when an estimator fails (the error says which drifter and why).

    Records go to ``recorder`` (default: all kept in memory); it is closed here however the run
    ends, so its files hold every record made, also after a fault or a KeyboardInterrupt.
    ``processes`` > 1 cuts the line of drifters into that many shards run by local processes,
    ``transport`` (an ``orchestrator.transport.Transport`` of rank 0) into its ranks
    (orchestrator/shards.py); the results are the same.
    """
    system = system_mod.build(mission)
    recorder = recorder or Recorder(mission, "co-simulation")
    outcome = {}

    def on_record(t, values):
        recorder(t, values)
        outcome["why"] = mission_over(values["phase"])
        return outcome["why"]

    sim = mission.simulation
    if processes > 1 or transport is not None:
        from .shards import ShardedMaster

        master = ShardedMaster(system, blocks_for(mission, fmus), processes, transport)
    else:
        master = Master(system, blocks_for(mission, fmus))
    error, interrupted, started = "stopped by an unexpected error", False, time.perf_counter()
    try:
        try:
            try:
                master.setup(0.0, sim.n_steps * sim.step)
            except InterfaceError:
                recorder.discard()  # nothing ran: leave no empty trajectories file behind
                raise
            started = time.perf_counter()
            master.run(sim.step, sim.n_steps, sim.record_every, on_record, progress)
            error = (_estimation_failure(master, recorder) if outcome.get("why") == "failed"
                     else None)
        except Fault as exc:
            error = str(exc)
        except KeyboardInterrupt:
            error, interrupted = f"interrupted by the user at t={master.t:g} s", True
        finally:
            wall = time.perf_counter() - started
            master.close()
    finally:
        recorder.close(error, interrupted)
    return recorder.results(wall_s=wall, fmu_steps=master.steps_done, error=error,
                            interrupted=interrupted)


def _estimation_failure(master: Master, recorder: Recorder) -> str:
    phase = recorder.results().final["phase"]
    lines = []
    for i in np.nonzero(phase == FAILED)[0]:
        reason = master.read_string(system_mod.names(int(i))[2], "failure") or "no reason given"
        lines.append(f"drifter {i}: {reason}")
    return (f"estimation failed at t={recorder.last_t:g} s, mission stopped before the "
            f"rendezvous: " + "; ".join(lines))
