"""Ocean flow probe FMU: the internal wave (1) sampled at one drifter's position."""
import importlib.util
import pathlib


def _bundled(name):
    """Load a module bundled beside this script under a name private to this FMU."""
    spec = importlib.util.spec_from_file_location(f"{__name__}__{name}", pathlib.Path(__file__).with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


physics, fmu_base = _bundled("physics"), _bundled("fmu_base")


class WaveField(fmu_base.Slave):
    author = "drifters project"
    description = "Mode-1 internal wave flowfield (1), probed at (x, z); z up, surface 0, bottom -H"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("H", 100.0, "water depth", "m")
        self.parameter("alpha", 10.0, "ordering parameter, proportional to the wave amplitude", "m2/s")
        self.parameter("k", 0.12566370614359174, "horizontal wavenumber", "rad/m")
        self.parameter("omega", 0.12566370614359174, "wave frequency", "rad/s")
        self.parameter("phi", 0.0, "initial phase", "rad")
        self.input("x", 0.0, "probe position along the wave propagation direction", "m")
        self.input("z", -50.0, "probe height (surface 0, bottom -H)", "m")
        self.output("fx", "horizontal water velocity at (x, z, t)", "m/s")
        self.output("fz", "vertical water velocity at (x, z, t), positive up", "m/s")
        self.refresh()

    def refresh(self):
        self.fx, self.fz = physics.flow(self.x, self.z, self._time,
                                        self.H, self.alpha, self.k, self.omega, self.phi)
