"""Controller FMU, one per drifter: estimation, consensus, rendezvous laws (9)/(14) + (12), surfacing.

The mission logic is orchestrator/autonomy.py (bundled); this class only binds FMI variables to it.
"""
import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Variability, String

from ..model import autonomy, sensors, vehicle
from ..slave_base import Slave

OWN = (("x", "own position", "m"), ("z", "own height (surface 0, bottom -H)", "m"),
       ("v", "own horizontal velocity", "m/s"), ("a", "own horizontal acceleration", "m/s2"),
       ("fz", "vertical water velocity at the drifter", "m/s"))
NEIGHBOUR = (("x", "position", "m"), ("v", "velocity", "m/s"), ("a", "acceleration", "m/s2"))
BROADCAST_UNITS = {"alpha_hat": "m2/s", "k_hat": "rad/m", "omega_hat": "rad/s", "phi_hat": "rad",
                   "t_surface": "s"}


class Controller(Slave):
    author = "drifters project"
    description = ("Distributed controller of one drifter: wave estimation, consensus, rendezvous "
                   "laws (9)/(14) with depth law (12), synchronous surfacing")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        p = self.parameter
        p("model", vehicle.LAGRANGIAN, "0 = Lagrangian (3), law (9); 1 = drag (2), law (14)", kind="integer")
        p("A", 0.3, "magnitude of the virtual law, < 1/(1 + epsilon)", "1")
        p("C", 0.2, "depth-law convergence rate", "1/s")
        p("M", 10.0, "bound on the depth-rate command after cancelling fz", "m/s")
        p("H", 100.0, "water depth (known to the drifter)", "m")
        p("cd_over_m", 0.0, "own drag parameter over mass (drag model)", "1/s")
        p("has_left", True, "a left neighbour exists (smaller initial x)", kind="boolean")
        p("has_right", True, "a right neighbour exists (larger initial x)", kind="boolean")
        p("estimate", True, "estimate the wave first (false: use alpha, k, omega, phi below)", kind="boolean")
        p("surface", True, "surface with the others once met", kind="boolean")
        p("alpha", 10.0, "wave ordering parameter, used when estimate is false", "m2/s")
        p("k", 0.12566370614359174, "wavenumber, used when estimate is false", "rad/m")
        p("omega", 0.12566370614359174, "wave frequency, used when estimate is false", "rad/s")
        p("phi", 0.0, "wave initial phase, used when estimate is false", "rad")
        p("tolerance", 0.05, "distance to each neighbour that counts as met", "m")
        p("dwell_time", 60.0, "time met before the drifter is ready to surface", "s")
        p("z1", 0.0, "first estimation depth (0: the estimator chooses)", "m")
        p("z2", 0.0, "second estimation depth (0: the estimator chooses)", "m")
        p("noise", 0.0, "simulated sensor noise on the estimator's samples, fraction of each scale", "1")
        p("seed", 0, "seed of the simulated sensor noise", kind="integer")
        for name in ("x", "z", "v", "fz", "a"):
            p(f"scale_{name}", 1.0, f"scale of the {name} signal for the noise model (docs/estimation.md)")
        for name, description, unit in OWN:
            self.input(name, -50.0 if name == "z" else 0.0, description, unit)
        for side in ("left", "right"):
            for name, description, unit in NEIGHBOUR:
                self.input(f"{name}_{side}", 0.0, f"{side} neighbour's {description}", unit)
            for name in (autonomy.FROM_LEFT if side == "left" else autonomy.FROM_RIGHT):
                start = autonomy.NEVER if name == "t_surface" else 0.0
                self.input(f"{name}_{side}", start, f"{side} neighbour's broadcast {name}",
                           BROADCAST_UNITS.get(name, "1"))
        self.output("u", "vertical speed command through the water", "m/s")
        self.output("w", "virtual control: the transformed depth d = cos(pi z/H) to track", "1")
        self.output("e", "tracking error d - w", "1")
        for name in autonomy.BROADCAST:
            self.output(name, f"broadcast to the neighbours: {name}", BROADCAST_UNITS.get(name, "1"),
                        derived=False)  # written by advance(), not refresh()
        self.failure = ""
        self.register_variable(String("failure", causality=Fmi2Causality.output,
                                      variability=Fmi2Variability.discrete,
                                      initial=Fmi2Initial.exact,
                                      description="why the estimation failed (empty if it did not)"))
        self.logic = None
        self.start()

    def start(self):
        z1, z2 = (None if z == 0.0 else z for z in (self.z1, self.z2))
        self.logic = autonomy.DrifterLogic(autonomy.Settings(
            model=self.model, H=self.H, cd_over_m=self.cd_over_m, A=self.A, C=self.C, M=self.M,
            has_left=bool(self.has_left), has_right=bool(self.has_right),
            tolerance=self.tolerance, dwell_time=self.dwell_time, estimate=bool(self.estimate),
            surface=bool(self.surface), wave=(self.alpha, self.k, self.omega, self.phi),
            z1=z1, z2=z2))
        self._rng = np.random.default_rng(self.seed) if self.noise > 0 else None
        self._scales = {n: getattr(self, f"scale_{n}") for n in ("x", "z", "v", "fz", "a")}
        self._publish()

    def _neighbour(self, side, names):
        b = autonomy.Broadcast()
        for name in names:
            setattr(b, name, getattr(self, f"{name}_{side}"))
        return b

    def advance(self, t, dt):
        s = dict(x=self.x, z=self.z, v=self.v, a=self.a, fz=self.fz)
        if self._rng is not None and self.logic.phase == autonomy.ESTIMATE:
            s = sensors.add_noise(self._rng, s, self.noise, self._scales)
        self.logic.advance(t, dt, s["x"], s["z"], s["v"], s["a"], s["fz"], self.x_left, self.x_right,
                           self._neighbour("left", autonomy.FROM_LEFT),
                           self._neighbour("right", autonomy.FROM_RIGHT))
        self._publish()

    def _publish(self):
        b = self.logic.broadcast
        for name in autonomy.BROADCAST:
            setattr(self, name, float(getattr(b, name)))
        self.failure = self.logic.failure

    def refresh(self):
        if self.logic is None:
            return
        self.u, self.w, self.e = self.logic.command(
            self._time, self.x, self.z, self.v, self.a, self.fz, self.x_left, self.v_left,
            self.a_left, self.x_right, self.v_right, self.a_right)
