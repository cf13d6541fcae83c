"""Baseline (a) of `make bench`: the obvious fmpy master, one FMI call per variable.

Same FMUs, same ``System`` (instances, wiring, call order) as ``orchestrator.master``, but written
the way a first fmpy master usually is: values live in a dict keyed by (instance, variable), every
``set`` is ``FMU2Slave.setReal([vr], [value])`` and every ``get`` is ``FMU2Slave.getReal([vr])``
per variable, and ``doStep`` goes through fmpy's checked wrapper.  No batching, no preallocation,
no shared library loading.  It must give the same trajectories as our master (the benchmark
asserts the meeting point to 1e-9); it is only here to be timed against.
"""
from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path

import numpy as np

from orchestrator import system as system_mod
from orchestrator.mission import Mission
from orchestrator.observers.recorder import Recorder
from orchestrator.results import Results


class NaiveMaster:
    def __init__(self, system: system_mod.System, fmus: dict[str, Path]):
        self.system = system
        self.fmus = fmus
        self.slaves = {}
        self.vrs = {}  # instance -> {variable name -> (type, value reference)}
        self.unzipdirs = []
        self.steps_done = 0

    def setup(self, start_time: float, stop_time: float) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        path_before = list(sys.path)
        images = {}
        for role, path in self.fmus.items():
            md = read_model_description(str(path))
            unzipdir = extract(str(path))
            self.unzipdirs.append(unzipdir)
            images[role] = (md, unzipdir)
        for inst in self.system.instances:
            md, unzipdir = images[inst.role]
            slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                              modelIdentifier=md.coSimulation.modelIdentifier,
                              instanceName=inst.name)
            slave.instantiate()
            slave.setupExperiment(startTime=start_time, stopTime=stop_time)
            slave.enterInitializationMode()
            variables = {v.name: (v.type, v.valueReference) for v in md.modelVariables}
            for name, value in inst.parameters.items():
                kind, vr = variables[name]
                if kind == "Real":
                    slave.setReal([vr], [float(value)])
                elif kind == "Integer":
                    slave.setInteger([vr], [int(value)])
                else:
                    slave.setBoolean([vr], [bool(value)])
            slave.exitInitializationMode()
            self.slaves[inst.name] = slave
            self.vrs[inst.name] = variables
        added = [p for p in dict.fromkeys(sys.path) if p not in path_before]
        sys.path[:] = added + path_before

    def run(self, step: float, n_steps: int, record_every: int, on_record) -> None:
        feeds = {c.dst: c.src for c in self.system.connections}
        values: dict[tuple[str, str], float] = {}

        def phase(p, t):
            for name, variables in p.calls:
                slave = self.slaves[name]
                vrs = self.vrs[name]
                if p.kind == "step":
                    slave.doStep(t, step)
                    self.steps_done += 1
                elif p.kind == "get":  # one call per variable, with its type's function
                    for var in variables:
                        kind, vr = vrs[var]
                        get = (slave.getReal if kind == "Real" else slave.getInteger
                               if kind == "Integer" else slave.getBoolean)
                        values[(name, var)] = float(get([vr])[0])
                else:
                    for var in variables:
                        src = feeds[(name, var)]
                        values[(name, var)] = values[src]
                        kind, vr = vrs[var]
                        if kind == "Real":
                            slave.setReal([vr], [values[src]])
                        elif kind == "Integer":
                            slave.setInteger([vr], [int(values[src])])
                        else:
                            slave.setBoolean([vr], [bool(values[src])])

        for p in self.system.prologue:
            phase(p, 0.0)
        for n in range(n_steps + 1):
            t = n * step
            for i, p in enumerate(self.system.schedule):
                phase(p, t)
                if i == self.system.record_after:
                    if n % record_every == 0 or n == n_steps:
                        on_record(t, {sig: [values[key] for key in keys]
                                      for sig, keys in self.system.records.items()})
                    if n == n_steps:
                        return

    def close(self) -> None:
        for slave in self.slaves.values():
            slave.terminate()
            slave.freeInstance()
        for unzipdir in self.unzipdirs:
            shutil.rmtree(unzipdir, ignore_errors=True)


def simulate(mission: Mission, fmus: dict[str, Path]) -> Results:
    """Co-simulate the mission with the naive master; ``wall_s`` is the stepping loop only."""
    system = system_mod.build(mission)
    recorder = Recorder(mission, "naive co-simulation")
    sim = mission.simulation
    master = NaiveMaster(system, fmus)
    try:
        started = time.perf_counter()
        master.setup(0.0, sim.n_steps * sim.step)
        setup_s = time.perf_counter() - started
        started = time.perf_counter()
        master.run(sim.step, sim.n_steps, sim.record_every,
                   lambda t, v: recorder(t, {s: np.asarray(q) for s, q in v.items()}))
        wall = time.perf_counter() - started
    finally:
        master.close()
    recorder.close()
    results = recorder.results(wall_s=wall, fmu_steps=master.steps_done)
    results.extra["setup_s"] = setup_s
    return results
