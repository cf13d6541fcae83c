"""Controller FMU, one per drifter: estimation, consensus, rendezvous laws (9)/(14) + (12), surfacing.

The mission logic is fmus/model/autonomy.py; this class only binds FMI variables to it.
"""
from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Variability, String

from ..model import autonomy, relative, signals
from ..model.settings import PARAMETERS, Settings
from ..slave_base import Slave

class Controller(Slave):
    author = "drifters project"
    description = ("Distributed controller of one drifter: wave estimation, consensus, rendezvous "
                   "laws (9)/(14) with depth law (12), synchronous surfacing")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for p in PARAMETERS:  # the Settings' one encoding (fmus/model/settings.py)
            self.parameter(p.name, p.default(), p.description, p.unit, kind=p.kind,
                           minimum=p.minimum, maximum=p.maximum)
        for sig in signals.OWN:
            self.input(sig.name, -50.0 if sig.name == "z" else 0.0, f"own {sig.description}",
                       sig.unit)
        broadcast = signals.by_name(signals.BROADCAST)
        # each neighbour's broadcast inputs live in one Broadcast object, written in place by set
        self._heard = {side: autonomy.Broadcast() for side in signals.SIDES}
        for side, heard in zip(signals.SIDES, (autonomy.FROM_LEFT, autonomy.FROM_RIGHT)):
            for sig in signals.NEIGHBOUR:
                self.input(signals.neighbour_input(sig.name, side), 0.0,
                           f"{side} neighbour's {sig.description}", sig.unit)
            for name in heard:
                start = autonomy.NEVER if name == "t_surface" else 0.0
                self.input(signals.neighbour_input(name, side), start,
                           f"{side} neighbour's {broadcast[name].description}", broadcast[name].unit)
                self.route(signals.neighbour_input(name, side), vars(self._heard[side]), name)
            # optional: the held message's send time and the range measured with it (a link
            # block's outputs); the relative laws read these instead of any position
            for sig, start in zip(signals.MESSAGE, (relative.NOT_SENT, 0.0)):
                self.input(signals.neighbour_input(sig.name, side), start,
                           f"{side} neighbour's link: {sig.description}", sig.unit)
        for sig in signals.CONTROL:
            self.output(sig.name, sig.description, sig.unit)
        for sig in signals.BROADCAST:
            self.output(sig.name, f"{sig.description} (to the neighbours)", sig.unit,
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
        # the broadcast outputs are the logic's own Broadcast, read in place at every get
        for name in autonomy.BROADCAST:
            self.route(name, vars(self.logic.broadcast))
        self.failure = self.logic.failure

    def ranges(self):
        """(range, t_sent) of the left and right neighbour: what the relative laws read."""
        return self.range_left, self.t_sent_left, self.range_right, self.t_sent_right

    def advance(self, t, dt):
        self.logic.advance(t, dt, self.x, self.z, self.v, self.a, self.fz, self.x_left, self.x_right,
                           self._heard["left"], self._heard["right"], ranges=self.ranges())
        self.failure = self.logic.failure

    def refresh(self):
        if self.logic is None:
            return
        self.u, self.w, self.e = self.logic.command(
            self._time, self.x, self.z, self.v, self.a, self.fz, self.x_left, self.v_left,
            self.a_left, self.x_right, self.v_right, self.a_right, ranges=self.ranges())
