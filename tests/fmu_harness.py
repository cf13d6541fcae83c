"""Drive one FMU alone through fmpy, the way any FMI master would (test helper)."""
from __future__ import annotations

import shutil

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


class Harness:
    """``with Harness(path, **parameters) as h: h.set(x=1); h.get("fx"); h.step(0.1)``."""

    def __init__(self, path, **parameters):
        self.md = read_model_description(str(path), validate=True)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.unzipdir = extract(str(path))
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName="test")
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        self._set(parameters)
        self.slave.exitInitializationMode()
        self.t = 0.0

    def _set(self, values):
        for name, value in values.items():
            var = self.vars[name]
            vr = [var.valueReference]
            {"Real": lambda: self.slave.setReal(vr, [float(value)]),
             "Integer": lambda: self.slave.setInteger(vr, [int(value)]),
             "Boolean": lambda: self.slave.setBoolean(vr, [bool(value)])}[var.type]()

    def set(self, **values):
        self._set(values)

    def get(self, *names):
        """Values of ``names``, each read with its type's call (Integers and Booleans as
        numbers: a flag is 0 or 1)."""
        read = {"Real": self.slave.getReal, "Integer": self.slave.getInteger,
                "Boolean": self.slave.getBoolean}
        values = [float(read[self.vars[n].type]([self.vars[n].valueReference])[0])
                  for n in names]
        return values[0] if len(names) == 1 else values

    def step(self, h):
        self.slave.doStep(self.t, h)
        self.t += h

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.slave.terminate()
        self.slave.freeInstance()
        shutil.rmtree(self.unzipdir, ignore_errors=True)
