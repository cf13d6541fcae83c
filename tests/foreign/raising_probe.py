"""RaisingProbe: a pythonfmu ocean probe whose do_step raises a Python exception after fault_time.

A test FMU for the master's fault handling, independent of the project's code (pythonfmu and the
standard library only).  Same ocean interface as the project's wave_field (parameters H, alpha, k,
omega, phi; inputs x, z; outputs fx, fz of the internal wave (1), direct feedthrough) plus the Real
parameter ``fault_time``: the first do_step whose current_time >= fault_time raises RuntimeError.
What the host then sees is pythonfmu's doing (0.7.0: fmi2DoStep returns fmi2Fatal, see
docs/foreign_fmus.md); a master must not call the instance again.

tests/foreign/build_fmu.py builds it under the unique module name ``drifters_raising_probe``.
"""
import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class RaisingProbe(Fmi2Slave):
    author = "drifters project (tests)"
    description = "Internal wave probe (1) whose do_step raises RuntimeError once t >= fault_time"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.H, self.alpha, self.k, self.omega, self.phi = 100.0, 10.0, 0.12566370614359174, \
            0.12566370614359174, 0.0
        self.fault_time = 1.0
        self.x, self.z = 0.0, -50.0
        self.time = 0.0
        for name, text in [("H", "water depth [m]"), ("alpha", "wave amplitude parameter [m2/s]"),
                           ("k", "wavenumber [rad/m]"), ("omega", "frequency [rad/s]"),
                           ("phi", "phase [rad]"),
                           ("fault_time", "do_step raises from this time on [s]")]:
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed,
                                        initial=Fmi2Initial.exact, description=text))
        for name, text in [("x", "probe position along the wave [m]"),
                           ("z", "probe height, surface 0, bottom -H [m]")]:
            self.register_variable(Real(name, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous, description=text))
        self.register_variable(Real("fx", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact, getter=lambda: self._flow()[0],
                                    description="horizontal water velocity [m/s]"))
        self.register_variable(Real("fz", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.continuous,
                                    initial=Fmi2Initial.exact, getter=lambda: self._flow()[1],
                                    description="vertical water velocity, positive up [m/s]"))

    def _flow(self):
        th = self.k * self.x - self.omega * self.time + self.phi
        q = math.pi / self.H * self.z
        return (self.alpha * math.pi / self.H * math.cos(q) * math.sin(th),
                -self.alpha * self.k * math.sin(q) * math.cos(th))

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = start_time

    def do_step(self, current_time, step_size):
        if current_time >= self.fault_time - 1e-9 * max(1.0, abs(self.fault_time)):
            raise RuntimeError(f"RaisingProbe: injected exception at t={current_time!r}")
        self.time = current_time + step_size
        return True
