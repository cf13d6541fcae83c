"""Ocean flow probe FMU: up to four superposed mode-1 internal waves (1) (the paper's future work)."""
from ..model import wave
from ..slave_base import DEPTH_MAX, DEPTH_MIN, Slave

WAVES = 4


class WaveSuperposition(Slave):
    author = "drifters project"
    description = "Sum of up to 4 mode-1 internal waves (1), probed at (x, z); alpha_i = 0 switches wave i off"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.parameter("H", 100.0, "water depth", "m", DEPTH_MIN, DEPTH_MAX)
        for i in range(1, WAVES + 1):
            self.parameter(f"alpha{i}", 10.0 if i == 1 else 0.0, f"wave {i}: ordering parameter", "m2/s",
                           0.0)
            self.parameter(f"k{i}", 0.12566370614359174, f"wave {i}: wavenumber", "rad/m", 0.0)
            self.parameter(f"omega{i}", 0.12566370614359174, f"wave {i}: frequency", "rad/s", 0.0)
            self.parameter(f"phi{i}", 0.0, f"wave {i}: initial phase", "rad")
        self.ocean_probe_signals()
        self._waves = ()
        self.start()

    def start(self):
        self._waves = tuple((getattr(self, f"alpha{i}"), getattr(self, f"k{i}"),
                             getattr(self, f"omega{i}"), getattr(self, f"phi{i}"))
                            for i in range(1, WAVES + 1))

    def refresh(self):
        self.stamp_probe()
        args = (self.x, self.z, self._time, self.H, self._waves)
        self.fx, self.fz = wave.flow_superposition(*args)
        (self.dfx_dx, self.dfx_dz, self.dfx_dt, self.dfz_dx, self.dfz_dz,
         self.dfz_dt) = wave.flow_gradient_superposition(*args)
