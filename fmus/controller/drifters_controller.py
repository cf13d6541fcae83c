"""Controller FMU, one per drifter: estimation, consensus, rendezvous laws (9)/(14) + (12), surfacing.

The mission logic is fmus/model/autonomy.py; this class only binds FMI variables to it.
"""
import operator

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Variability, String

from ..model import autonomy, link, relative, sampling, signals
from ..model.settings import APPENDED_PARAMETERS, LEADING_PARAMETERS, Settings, default_parameters
from ..slave_base import Slave

#: the broadcast's flags and counts (its Integer and Boolean outputs), as one tuple
_FLAGS = operator.attrgetter(*(s.name for s in signals.BROADCAST if s.type != signals.REAL))

class Controller(Slave):
    author = "drifters project"
    description = ("Distributed controller of one drifter: wave estimation, consensus, rendezvous "
                   "laws (9)/(14) with depth law (12), synchronous surfacing")
    input_stamp = "_t_in"  # a Real set stamps when the inputs were set (refresh reads how late)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._parameters(LEADING_PARAMETERS)  # the Settings' one encoding (fmus/model/settings.py)
        for sig in signals.OWN:
            self.input(sig.name, -50.0 if sig.name == "z" else 0.0, f"own {sig.description}",
                       sig.unit)
        broadcast = signals.by_name(signals.BROADCAST)
        # each neighbour's broadcast inputs live in one Broadcast object, written in place by set
        self._heard = {side: autonomy.Broadcast() for side in signals.SIDES}
        for side in signals.SIDES:
            heard = autonomy.heard_from(side, 0)  # every wave's sums (a mission wires its own)
            for sig in signals.NEIGHBOUR:
                self.input(signals.neighbour_input(sig.name, side), 0.0,
                           f"{side} neighbour's {sig.description}", sig.unit)
            for name in heard:  # Reals, and the flags and counts as Boolean and Integer
                start = autonomy.NEVER if name == "t_surface" else 0.0
                self.signal_input(broadcast[name], signals.neighbour_input(name, side), start,
                                  f"{side} neighbour's {broadcast[name].description}")
                self.route(signals.neighbour_input(name, side), self._heard[side], name)
            # optional: the held message's send time and the range measured with it (a link
            # block's outputs); the relative laws read these instead of any position
            for sig, start in zip(signals.MESSAGE, (relative.NOT_SENT, 0.0)):
                self.input(signals.neighbour_input(sig.name, side), start,
                           f"{side} neighbour's link: {sig.description}", sig.unit)
        # optional: the flow sample fz came with (the water velocity fx and its stamps), so the
        # estimator takes one consistent sample whoever runs the blocks (fmus/model/sampling.py)
        self.input(signals.FLOW[0].name, 0.0, f"{signals.FLOW[0].description} of the flow sample",
                   signals.FLOW[0].unit)
        self.sample_inputs("fx and fz")
        # optional: fz's partial derivatives, to bring a stale fz to the controller's own instant
        for sig in signals.GRADIENT[3:]:
            self.input(sig.name, 0.0, f"{sig.description} of the flow sample", sig.unit)
        for sig in signals.CONTROL:
            self.output(sig.name, sig.description, sig.unit)
        self.signal_output(signals.RECOVER, derived=False)
        for sig in signals.BROADCAST:  # written by advance(), not refresh()
            self.signal_output(sig, description=f"{sig.description} (to the neighbours)",
                               derived=False)
        # the broadcast's flags and counts change a few times a mission: say when, so that a
        # master need not read them at every step (signals.DISCRETE_REVISION)
        self.revision_output(derived=False)
        self.failure = ""
        self.register_variable(String("failure", causality=Fmi2Causality.output,
                                      variability=Fmi2Variability.discrete,
                                      initial=Fmi2Initial.exact,
                                      description="why the estimation failed (empty if it did not)"))
        self._parameters(APPENDED_PARAMETERS)  # last: the others keep their value references
        # after them: where this drifter says it is (its navigated x, for the neighbours that
        # hear positions from what is sent: [sensors] neighbours = "navigated")
        # and how it says it moves (after x_nav: x_nav keeps its value reference)
        for sg in signals.NAVIGATED_STATE:
            self.output(sg.name, sg.description, sg.unit, derived=False)
        self.logic = None
        self._t_in = 0.0  # this FMU's time when its inputs were last set
        self._dt = 0.0  # the last communication step
        self.start()

    def _parameters(self, parameters):
        defaults = default_parameters()  # worked out once per process
        for p in parameters:
            self.parameter(p.name, defaults[p.name], p.description, p.unit, kind=p.kind,
                           minimum=p.minimum, maximum=p.maximum)

    def start(self):
        self.logic = autonomy.DrifterLogic(Settings.from_parameters(self))
        self.discrete_revision += 1.0  # a new logic: its broadcast may differ from what was read
        # the typed outputs' values at that revision: the flags and counts, and recover, as of
        # the logic's own revision
        self._shown = (_FLAGS(self.logic.broadcast), self.logic.recover)
        self._seen = self.logic.revision
        # the broadcast outputs are the logic's own Broadcast, read in place at every get
        for name in autonomy.BROADCAST:
            self.route(name, self.logic.broadcast)
        self.failure = self.logic.failure
        self.recover = self.logic.recover
        self.x_nav = self.logic.navigated_x
        self.v_nav, self.a_nav = self.logic.navigated_v, self.logic.navigated_a
        self._last_sample = sampling.NO_STAMP

    def _absolute(self) -> bool:
        """Whether this controller reads absolute signals now: the paper's law always, a relative
        one only while it estimates the wave.  Otherwise its x, v, a, the neighbours' and the flow
        sample's fx and x_sample may be unconnected (start values) or garbage: none is read."""
        return self.logic.observer is None or self.logic.phase == autonomy.ESTIMATE

    def _speed(self):
        """A bound on how fast the drifter moves [m/s] (to tell its own flow sample): water,
        command and engine speeds, and its horizontal speed where it reads one."""
        return ((abs(self.v) if self._absolute() else 0.0) + abs(self.fz) + abs(self.u)
                + abs(self.logic.s.M))

    def _sample(self, dt):
        """The estimator's sample: None (the own signals: the flow was taken here and now, or
        carries no stamp), the stamped flow sample, or () if it is not new or not this drifter's."""
        t_s = self.t_sample
        if t_s <= sampling.NO_STAMP or self.logic.phase != autonomy.ESTIMATE:
            return None  # (only the estimation takes samples)
        if t_s == self._t_in and self.x_sample == self.x and self.z_sample == self.z:
            if t_s <= self._last_sample:
                return ()
            self._last_sample = t_s
            return None  # taken here and now (our master): the own signals, per step no more
        off = sampling.offset(self._t_in, self.x, self.z, self.t_sample, self.x_sample,
                              self.z_sample, 2.0 * dt, self._speed())
        if off is None or self.t_sample <= self._last_sample:
            return ()
        self._last_sample = self.t_sample
        if off[0] == 0.0 and off[1] == 0.0 and abs(off[2]) <= 1e-9 * max(1.0, abs(self._t_in)):
            return None  # taken at the own instant: the own signals (bit for bit as before)
        return (self.t_sample, self.x_sample, self.z_sample, self.fx, self.fz)

    def _fz_at(self, t, x, z):
        """The vertical water velocity at (t, x, z): the fz input, brought there to first order
        with its gradient when its stamps say it was taken elsewhere or at another time (a Jacobi
        master); as given in our master, or without stamps or gradient.  ``x`` None: at the
        sample's own x (a controller without absolute position: no x offset, none read)."""
        t_s = self.t_sample
        x, x_s = (0.0, 0.0) if x is None else (x, self.x_sample)
        if t_s <= sampling.NO_STAMP or (t_s == t and x_s == x and self.z_sample == z):
            return self.fz  # no stamp, or taken here and now (our master): per step, no more
        off = sampling.offset(t, x, z, t_s, x_s, self.z_sample, 2.0 * self._dt, self._speed())
        if off is None or off == (0.0, 0.0, 0.0):
            return self.fz
        dx, dz, dt = off
        return self.fz + self.dfz_dx * dx + self.dfz_dz * dz + self.dfz_dt * dt

    def ranges(self):
        """(range, t_sent) of the left and right neighbour: what the relative laws read."""
        return self.range_left, self.t_sent_left, self.range_right, self.t_sent_right

    def advance(self, t, dt):
        self._dt = dt
        logic = self.logic
        stamps = ((self.t_sent_left, self.v_left, self.a_left, self.t_sent_right, self.v_right,
                   self.a_right) if logic.s.links else None)
        # the estimator's sample (none outside the estimation: _sample's first test, inline)
        sample = (None if self.t_sample <= sampling.NO_STAMP or logic.phase != autonomy.ESTIMATE
                  else self._sample(dt))
        logic.advance(t, dt, self.x, self.z, self.v, self.a, self.fz, self.x_left, self.x_right,
                      self._heard["left"], self._heard["right"], sample,
                      ranges=None if logic.observer is None else self.ranges(), stamps=stamps)
        if logic.revision != self._seen:  # only the logic writes its broadcast and recover,
            self._seen = logic.revision  # and says when a flag or count may have changed
            now = (_FLAGS(logic.broadcast), logic.recover)
            if now != self._shown:
                self._shown = now
                self.discrete_revision += 1.0
            self.recover = logic.recover
        self.failure = logic.failure
        self.x_nav = logic.navigated_x
        self.v_nav, self.a_nav = logic.navigated_v, logic.navigated_a

    def refresh(self):
        logic = self.logic
        if logic is None:
            return
        absolute = logic.observer is None or logic.phase == autonomy.ESTIMATE  # _absolute()
        x, z, v, xl, vl, xr, vr = (self.x, self.z, self.v, self.x_left, self.v_left, self.x_right,
                                   self.v_right)
        t_in = self._t_in
        late = self._time - t_in
        t_s = self.t_sample
        if t_s <= sampling.NO_STAMP or (t_s == t_in and self.z_sample == z
                                        and (not absolute or self.x_sample == x)):
            fz = self.fz  # _fz_at's first test, inline: no stamp, or taken here and now
        else:
            fz = self._fz_at(t_in, x if absolute else None, z)
        if late != 0.0:
            # inputs set before the last step (a Jacobi master): the state they describe, brought
            # to this FMU's time to first order (own depth rate: the flow plus the last command),
            # and fz to where that puts the drifter
            x, z, v = x + v * late, z + (fz + self.u) * late, v + self.a * late
            if not logic.s.links:  # over links their send times say how old they are
                xl, vl = xl + vl * late, vl + self.a_left * late
                xr, vr = xr + vr * late, vr + self.a_right * late
            fz = self._fz_at(self._time, x if absolute else None, z)
        # (the ranges: read by the relative laws only, which have an observer)
        self.u, self.w, self.e = logic.command(
            self._time, x, z, v, self.a, fz, xl, vl, self.a_left, xr, vr, self.a_right,
            self.t_sent_left, self.t_sent_right,
            ranges=None if logic.observer is None else self.ranges())
