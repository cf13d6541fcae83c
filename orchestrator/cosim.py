"""mission -> system graph -> master -> Results: the co-simulation data path in one function."""
from __future__ import annotations

from pathlib import Path

from . import build as fmu_build
from . import system as system_mod
from .master import Block, run_system
from .mission import Mission
from .results import SIGNALS, Results


def simulate(mission: Mission, fmus: dict[str, Path] | None = None, progress=None) -> Results:
    """Co-simulate the mission on the FMUs (default: ours, built if needed; the mission's
    ``[blocks.*]`` replace single roles)."""
    blocks = {role: Block(path) for role, path in (fmus or fmu_build.ensure_built()).items()}
    for role, spec in mission.blocks:
        blocks[system_mod.BLOCK_ROLE[role]] = Block(spec.fmu, dict(spec.map),
                                                    dict(spec.parameters))
    system = system_mod.build(mission)
    results = Results.empty(mission, source="co-simulation")

    def on_record(t, values):
        results.append(t, *(values[s] for s in SIGNALS))

    sim = mission.simulation
    steps, wall, fault = run_system(system, blocks, sim.step, sim.n_steps * sim.step,
                                    sim.record_every, on_record, progress)
    results.finish(wall_s=wall, fmu_steps=steps, error=str(fault) if fault else None)
    return results
