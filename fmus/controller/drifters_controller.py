"""Controller FMU, one per drifter: estimation, consensus, rendezvous laws (9)/(14) + (12), surfacing.

The mission logic is orchestrator/autonomy.py (bundled); this class only binds FMI variables to it.
"""
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Variability, String

from ..model import autonomy
from ..model.settings import PARAMETERS, Settings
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
        for p in PARAMETERS:  # the Settings' one encoding (fmus/model/settings.py)
            self.parameter(p.name, p.default(), p.description, p.unit, kind=p.kind)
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
        self.logic = autonomy.DrifterLogic(Settings.from_parameters(self))
        self._publish()

    def _neighbour(self, side, names):
        b = autonomy.Broadcast()
        for name in names:
            setattr(b, name, getattr(self, f"{name}_{side}"))
        return b

    def advance(self, t, dt):
        self.logic.advance(t, dt, self.x, self.z, self.v, self.a, self.fz, self.x_left, self.x_right,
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
