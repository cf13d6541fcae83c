"""Ocean flow probe FMU: the internal wave (1) sampled at one drifter's position."""
from ..model import wave
from ..slave_base import DEPTH_MAX, DEPTH_MIN, Slave


class WaveField(Slave):
    author = "drifters project"
    description = "Mode-1 internal wave flowfield (1), probed at (x, z); z up, surface 0, bottom -H"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("H", 100.0, "water depth", "m", DEPTH_MIN, DEPTH_MAX)
        self.parameter("alpha", 10.0, "ordering parameter, proportional to the wave amplitude", "m2/s", 0.0)
        self.parameter("k", 0.12566370614359174, "horizontal wavenumber", "rad/m", 0.0)
        self.parameter("omega", 0.12566370614359174, "wave frequency", "rad/s", 0.0)
        self.parameter("phi", 0.0, "initial phase", "rad")
        self.ocean_probe_signals()

    def refresh(self):
        self.stamp_probe()
        (self.fx, self.fz, self.dfx_dx, self.dfx_dz, self.dfx_dt, self.dfz_dx, self.dfz_dz,
         self.dfz_dt) = wave.flow_and_gradient_scalar(
            self.x, self.z, self._time, self.H, self.alpha, self.k, self.omega, self.phi)
