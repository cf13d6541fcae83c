"""Ocean flow probe FMU: a two-layer interfacial internal wave (the model behind (4))."""
from ..model import wave
from ..slave_base import DEPTH_MAX, DEPTH_MIN, Slave


class TwoLayerWave(Slave):
    author = "drifters project"
    description = "Two-layer interfacial internal wave, probed at (x, z); z up, surface 0, bottom -H"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("H", 100.0, "water depth", "m", DEPTH_MIN, DEPTH_MAX)
        self.parameter("a", 5.0, "interface displacement amplitude", "m", 0.0)
        self.parameter("z_u", 30.0, "upper-layer thickness (interface at rest at z = -z_u)", "m",
                       0.0, DEPTH_MAX)
        self.parameter("k", 0.12566370614359174, "horizontal wavenumber", "rad/m", 0.0)
        self.parameter("omega", 0.12566370614359174, "wave frequency", "rad/s", 0.0)
        self.parameter("phi", 0.0, "initial phase", "rad")
        self.ocean_probe_signals()

    def refresh(self):
        self.stamp_probe()
        args = (self.x, self.z, self._time, self.H, self.a, self.z_u, self.k, self.omega, self.phi)
        self.fx, self.fz = wave.flow_two_layer(*args)
        (self.dfx_dx, self.dfx_dz, self.dfx_dt, self.dfz_dx, self.dfz_dz,
         self.dfz_dt) = wave.flow_gradient_two_layer(*args)
