"""One drifter's mission logic: estimate -> consensus -> rendezvous -> surface -> done.

Pure Python (stdlib, numpy via its siblings): bundled into the controller FMU and used, one object
per drifter, by the monolithic reference, so both run the same decisions.  Per communication step
the owner calls ``command(...)`` (the vertical command at t, a pure function of the state) as often
as it likes, then ``advance(...)`` once with the signals sampled at t.

Everything a drifter learns about the others comes from its two line-graph neighbours' broadcasts
(``Broadcast``), one step old:

- consensus: the exact average of all estimates, in N - 1 steps: partial sums along the line,
  S_L_i = own_i + S_L_(i-1) and S_R_i = own_i + S_R_(i+1), so the average is
  (S_L_(i-1) + own_i + S_R_(i+1)) / N (consensus.estimate_terms / average_of_terms: the phase is
  averaged on the circle). They travel with the "everybody has an estimate" chain, so they are
  complete when it is (iterative Laplacian averaging needs ~N^2 steps on a line);
- "everybody has an estimate" / "everybody is ready": two chains along the line, L_i = own_i and
  L_(i-1) (from the left), R_i = own_i and R_(i+1) (from the right); all_i = L_i and R_i;
- fleet size: hop counts from each end (n_left_i = n_left_(i-1) + 1), so each drifter knows N;
- a common surfacing time: each drifter that sees "all ready" proposes t + (N + 1) h, and the
  minimum floods along the line; it reaches everyone within N - 1 steps, before it is due, so all
  rise together.

Over acoustic links (``Settings.links``, fmus/model/link.py) the neighbours' signals are the last
message that arrived, stamped with its send time: positions are carried forward from the send time
(dead reckoning on the neighbour's own velocity), a side nothing has arrived from yet does not
count, readiness latches once reached, and the surfacing time leaves ``hop_time`` per hop (with
``ascent = TOGETHER`` a drifter holds the fleet's schedule from the step it holds that time).
Why the protocol still completes (monotone flags, consistent snapshots, exact sums): docs/links.md.
"""
from __future__ import annotations

import collections
import math

from . import ascent, consensus, control, layered, link, mode_law, modes, navigation, positioning, \
    relative, sensors, stratification, superposed, vehicle, wave_position
from .broadcast import (BROADCAST, CONSENSUS, DONE, ESTIMATE, FAILED, NEVER, PHASES,  # noqa: F401
                        RENDEZVOUS, SURFACE, WAVE_SUMS, Broadcast)
from .estimation import estimator, multiwave, structured, twolayer
from .settings import Settings

SUMS_L = tuple(f"{term}_L" for term in consensus.SUM_TERMS)  # partial sums from the left end
SUMS_R = tuple(f"{term}_R" for term in consensus.SUM_TERMS)  # ... and from the right end
# what a controller reads of each neighbour's broadcast
FROM_LEFT = ("estimated_L", "ready_L", "count_L", "t_surface", *SUMS_L)
FROM_RIGHT = ("estimated_R", "ready_R", "count_R", "t_surface", *SUMS_R)
# several waves (docs/multiwave.md): the sums of waves 2..4 too, slot by slot
WAVES_L = tuple(n for n in WAVE_SUMS if n.endswith("_L"))
WAVES_R = tuple(n for n in WAVE_SUMS if n.endswith("_R"))


def heard_from(side: str, waves: int) -> tuple:
    """What a controller reads of its ``side`` neighbour's broadcast in a mission whose
    controllers model ``waves`` waves (0: as many as the data show)."""
    one, more = (FROM_LEFT, WAVES_L) if side == "left" else (FROM_RIGHT, WAVES_R)
    return one if waves == 1 else (*one, *more)


def layer_waves(estimate):
    """A two-layer estimate (twolayer.TwoLayerEstimator) as the two consensus slots
    (U_u, k, omega, phi) and (U_l, k, omega, phi): the layers' speeds average slot by slot,
    k, omega and phi with them."""
    e = estimate
    return ((e["upper_speed"], e["k"], e["omega"], e["phi"]),
            (e["lower_speed"], e["k"], e["omega"], e["phi"]))


def chain(own: bool, from_left: float, from_right: float, has_left: bool, has_right: bool):
    """(L, R): own and everything to the left / right true (missing neighbours count as true)."""
    left = own and (not has_left or from_left > 0.5)
    right = own and (not has_right or from_right > 0.5)
    return left, right


class DrifterLogic:
    """The mission of one drifter; ``broadcast`` is what its neighbours see."""

    def __init__(self, s: Settings):
        self.s = s
        self.broadcast = Broadcast()
        #: changes (at least) whenever a flag or count of the broadcast or the phase does: its
        #: owner compares those only then (the FMU's discrete_revision, per step no more)
        self.revision = 0
        self.phase_end: dict[int, float] = {}
        self.failure = ""
        self.params = None  # (alpha, k, omega, phi) the laws use
        self.own_estimate = None  # this drifter's own (alpha, k, omega, phi), before consensus
        self.estimator = None
        self.met_since = None
        self.ready = False  # over links: latched once reached
        self.track = collections.deque()  # over links: own (t, x) back to the oldest held message
        self.z_hold = None
        self.formation = None  # ascent = TOGETHER: the fleet's common depth schedule
        self._has = float(s.has_left), float(s.has_right)  # the laws' has_left, has_right
        self.sensors = sensors.Sensors(s.noise, s.seed, dict(zip(sensors.SIGNALS, s.scales)))
        # the controller's model of its vehicle, chosen once from the Settings, and its law
        self.vehicle = vehicle.from_code(s.model, s.cd_over_m, vehicle.Engine(s.u_max))
        # a buoyancy profile (docs/stratification.md): the law and the estimator on its mode
        self.profile = None if not s.profile else stratification.Profile(
            [p[0] for p in s.profile], [p[1] ** 2 for p in s.profile], s.H, "controller profile")
        if self.profile is None:
            self.law = control.Law(self.vehicle, s.A, s.C, s.M, s.H)
        else:
            self.law = mode_law.ModeLaw(self.vehicle, s.A, s.C, s.M, s.H, self.profile,
                                        s.coriolis_f)
        # law = relative / switching: the ranges and the local wave phase (fmus/model/relative.py)
        ranging = s.law in (relative.RELATIVE, relative.SWITCHING)
        self.observer = relative.Observer() if ranging else None
        self.switching = relative.SwitchingState() if s.law == relative.SWITCHING else None
        # law = layered: the layer decisions in the two-layer wave (fmus/model/layered.py)
        # (estimated: built once the fleet agrees on the layers, _adopt_layers)
        self.layers = layered.LayeredState(layered.Layers(
            s.H, s.interface, s.upper_speed, s.lower_speed, s.layer_margin, s.layer_band, s.k,
            s.omega, s.phi)) if s.law == relative.LAYERED and not s.estimate else None
        self.waves = None  # several waves: all the law models (superposed.ordered)
        self.own_waves = None
        self.nw = None  # ... normalised for the law (control.Law.superposed)
        self.wave_position = None  # relative law, several waves: the position read from fz
        if s.estimate and s.law == relative.LAYERED:  # the two-layer wave (docs/layered.md)
            self.phase = ESTIMATE
            self.estimator = twolayer.TwoLayerEstimator(s.H, self.vehicle, s.z1, s.z2,
                                                        z_start=s.z_start)
        elif s.estimate and s.waves != 1:
            self.phase = ESTIMATE
            self.estimator = multiwave.MultiWaveEstimator(
                s.H, self.vehicle, K=s.waves or None, record_time=s.record_time, z1=s.z1,
                z2=s.z2, z_start=s.z_start)
        elif s.estimate:
            self.phase = ESTIMATE
            if self.profile is None:
                self.estimator = estimator.WaveEstimator(s.H, self.vehicle, s.z1, s.z2,
                                                         z_start=s.z_start,
                                                         current=s.current_model)
            else:
                self.estimator = structured.StructuredEstimator(
                    s.H, self.vehicle, self.profile, s.coriolis_f, s.z1, s.z2, z_start=s.z_start,
                    current=s.current_model)
        else:
            self.phase = RENDEZVOUS
            self.params = tuple(s.wave)
            if s.waves != 1 and s.more_waves:  # several waves given (docs/multiwave.md)
                self.waves = superposed.ordered((s.wave, *s.more_waves))
                self.params = max(self.waves, key=lambda w: w[0])
                self.nw = superposed.normalised(self.waves)
            self._adopt()
            self._publish_estimate()
        self.broadcast.phase = self.phase
        self.nav = None  # [sensors]: the own position from fixes and a filter, a noisy depth
        if (s.position_period > 0.0 or s.depth_sigma > 0.0 or s.fz_sigma > 0.0 or s.fz_bias
                or s.depth_bias or s.surface_depth is not None):
            array = None if not s.positioning else positioning.Positioning(
                s.beacons, s.sound_speed, s.sound_speed_error, s.timing_sigma, s.max_range,
                s.outages, rng=None)  # (Navigation gives it the fixes' stream)
            # the filter's wave model: (1), or mode 1 of the profile at the known wave's k
            flow = navigation.flow_x if self.profile is None else navigation.ModeFlow(
                lambda k: modes.Mode(self.profile, k, s.coriolis_f))
            self.nav = navigation.Navigation(
                self.vehicle, s.H, s.position_sigma, s.position_period, s.depth_sigma,
                s.sensors_seed, s.nav_q_free, s.nav_q_model,
                v_sigma=s.scales[sensors.SIGNALS.index("v")], wave=self.flow_model,
                x_start=s.x_start, fz_sigma=s.fz_sigma, fz_bias=s.fz_bias,
                depth_bias=s.depth_bias, positioning=array, flow=flow, z_start=s.z_start)
        #: where this drifter says it is (signals.NAVIGATED): its filter's x for the next
        #: communication point; without fixes the x it read last (at deployment: x_start)
        self.navigated_x = float(s.x_start)
        #: and how it says it moves (signals.NAVIGATED_MOTION): its filter's (v, a) for that
        #: point; without fixes the (v, a) it read last (at deployment: at rest)
        self.navigated_v = self.navigated_a = 0.0
        if self.nav is not None and self.nav.position() is not None:
            self.navigated_x = self.nav.position()
            self.navigated_v, self.navigated_a = self.nav.motion()

    # -- the vertical command at time t (pure) -------------------------------------------------
    def heard(self, t, x, v, a, t_sent, present: bool):
        """A neighbour's (x, v, a) as the laws take it at t, and 1.0 if it counts (0.0: no such
        neighbour, or over links nothing has arrived from it yet).  Over links the held message
        is from ``t_sent``: its position is carried forward to t on its velocity (and, for the
        drag model, its velocity on its acceleration; a Lagrangian drifter's acceleration is the
        flow's change along its path, which the laws do not use)."""
        if not present:
            return x, v, a, 0.0
        if not self.s.links:
            return x, v, a, 1.0
        if t_sent <= link.NOT_SENT / 2:
            return x, v, a, 0.0
        x, v = self.vehicle.dead_reckoning(x, v, a, t - t_sent)
        return x, v, a, 1.0

    def command(self, t, x, z, v, a, fz, xl, vl, al, xr, vr, ar, tl=link.NOT_SENT,
                tr=link.NOT_SENT, ranges=None):
        """(u, w, e) at t: u is the vertical speed through the water, never more than the
        vehicle's u_max (Settings.M is already capped by it).  ``tl``, ``tr``: send times of the
        neighbours' signals (used over links only).  ``ranges`` = (range_left, t_sent_left,
        range_right, t_sent_right): what the relative laws read instead of x, v, a and the
        neighbours' x, v, a (which they never touch)."""
        s = self.s
        if s.links:
            xl, vl, al, hl = self.heard(t, xl, vl, al, tl, s.has_left)
            xr, vr, ar, hr = self.heard(t, xr, vr, ar, tr, s.has_right)
        else:
            hl, hr = self._has
        if self.nav is not None:  # the controller acts on what its sensors give
            x, z, v, a = self.nav.sensed(t, x, z, v, a)
            fz = self.nav.vertical(t, fz)
        phase = self.phase
        if self.formation is not None and (phase == RENDEZVOUS or phase == SURFACE):  # held, rising
            u, w, e = self.formation.command(t, z, fz), 0.0, 0.0
        elif phase == RENDEZVOUS:
            if self.observer is not None:
                u, w, e = self._relative_command(t, z, fz, ranges)
            elif self.nw is not None:
                u, w, e = self.law.superposed(t, self.nw, x, z, v, a, fz, xl, vl, al, xr, vr, ar,
                                              hl, hr)
            elif self.layers is not None:
                u, w, e = self.law.layered(self.layers, t, z, fz, s.keep_gain)
            else:
                u, w, e = self.law.paper(t, self.params, x, z, v, a, fz, xl, vl, al, xr, vr, ar,
                                         hl, hr)
        elif phase == SURFACE:
            u, w, e = -fz + s.M, 0.0, 0.0
        elif phase == DONE:
            u, w, e = -fz, 0.0, 0.0
        else:  # estimating, agreeing (or failed): keep the estimator's depth, then the last one
            target = self.estimator.target_depth() if phase == ESTIMATE else self.z_hold
            if target is None:
                target = z
            u, w, e = control.depth_keeping_command(z, target, fz, s.keep_gain, s.M), 0.0, 0.0
        if s.u_max is not None:  # (no limit: nothing to clip)
            u = self.vehicle.engine.command(u)
        return u, w, e

    def _keeps(self):
        """(U, d'(z_c)) for the formation's cluster keeping: the laws whose depth is
        w = -A tanh(s) sin(theta) of one wave (the paper's, its mode's, the relative law's);
        None for the switching, layered and several-waves laws."""
        if self.switching is not None or self.layers is not None or self.nw is not None or (
                self.observer is not None and self.profile is not None):  # (phase: cos(pi z/H))
            return None
        z_c, _ = ascent.band(self.law, self.s.A)
        return self.law.surface_speed(self.params), self.law.slope_at(z_c)

    def _keeping(self, t, x, z, fz, xl, xr, stamps, ranges):
        """The formation's cluster-keeping offset at t from the sum of the neighbour gaps
        s = sum (x_i - x_j) (positions, for either vehicle model: a slow keeping needs only
        the direction) and the wave's phase at the own x; the relative law: s = -R from the
        ranges and the phase read from the water, as its own depth formula has them."""
        f, s = self.formation, self.s
        if not f.keep_A:
            return 0.0
        if self.observer is not None:
            alpha, k, omega, _ = self.params
            R, _, _, heard = self.observer.range_sum(t, self._sides(ranges))
            _, theta = self.observer.local_phase(t, z, fz, s.H, alpha, k, omega)
            return f.offset(t, -R, math.sin(theta)) if heard and theta is not None else 0.0
        if s.links:  # the held messages, carried forward to t
            tl, vl, al, tr, vr, ar = stamps if stamps is not None else (link.NOT_SENT, 0.0,
                                                                          0.0) * 2
            xl, _, _, hl = self.heard(t, xl, vl, al, tl, s.has_left)
            xr, _, _, hr = self.heard(t, xr, vr, ar, tr, s.has_right)
        else:
            hl, hr = float(s.has_left), float(s.has_right)
        _, k, omega, phi = self.params
        return f.offset(t, hl * (x - xl) + hr * (x - xr), math.sin(k * x - omega * t + phi))

    def _sides(self, ranges):
        """((present, range, t_sent) left, (...) right) for relative.Observer."""
        rl, tl, rr, tr = ranges if ranges is not None else (0.0, relative.NOT_SENT) * 2
        return (self.s.has_left, rl, tl), (self.s.has_right, rr, tr)

    def _relative_command(self, t, z, fz, ranges):
        """law = relative / switching in the rendezvous phase: no absolute position read."""
        s, ob = self.s, self.observer
        alpha, k, omega, _ = self.params  # phi is meaningless without x: never used
        sides = self._sides(ranges)
        R, R_dot, R_ddot, heard = ob.range_sum(t, sides)
        if not heard:  # a neighbour not heard from yet: keep the depth, wait for its range
            return control.depth_keeping_command(z, z, fz, s.keep_gain, s.M), 0.0, 0.0
        if self.switching is not None:
            return self.law.switching(self.switching.layer_at(t), z, fz, R, R_dot)
        if self.wave_position is not None and self.nw is not None:  # several waves
            xi, v = self.wave_position.state(t, z)
            return self.law.superposed_relative(t, self.nw, xi, v, z, fz, R, R_dot, R_ddot)
        _, theta = ob.local_phase(t, z, fz, s.H, alpha, k, omega)
        # phase not known yet (the first step, or at the surface): w = 0, towards mid-depth
        sin_t, cos_t = (0.0, 0.0) if theta is None else (math.sin(theta), math.cos(theta))
        return self.law.relative(self.params, z, fz, sin_t, cos_t, R, R_dot, R_ddot)

    # -- the decisions at the end of a step ----------------------------------------------------
    def advance(self, t, h, x, z, v, a, fz, xl, xr, left: Broadcast, right: Broadcast,
                sample=None, ranges=None, *, stamps=None) -> None:
        """Take the step's samples (all at t) and the neighbours' broadcasts; decide for t + h.

        ``sample``: what the estimator takes. None: the own signals (t, x, z, v, a, fz), all of one
        instant; else a stamped flow sample (t_s, x_s, z_s, fx_s, fz_s), an exact point of the wave
        field whoever ran the blocks in whatever order (fmus/model/sampling.py), or () when this
        step brought no new one.  ``ranges`` as in ``command`` (the relative laws).  ``stamps``
        (over links): (t_sent, v, a) of the left and of the right neighbour's held message,
        ``(tl, vl, al, tr, vr, ar)``, to bring their positions to t."""
        s, b = self.s, self.broadcast
        true_x, true_z = x, z
        if self.nav is not None:  # decisions on the sensed state too
            x, z, v, a = self.nav.sensed(t, x, z, v, a)
            fz = self.nav.vertical(t, fz)
        if self.observer is not None:
            self._observe(t, z, fz, ranges)
        count_L = left.count_L + 1.0 if s.has_left else 0.0
        count_R = right.count_R + 1.0 if s.has_right else 0.0
        estimated_L, estimated_R = chain(self.phase >= CONSENSUS, left.estimated_L,
                                         right.estimated_R, s.has_left, s.has_right)
        if (count_L != b.count_L or count_R != b.count_R or estimated_L != b.estimated_L
                or estimated_R != b.estimated_R):
            self.revision += 1
        b.count_L, b.count_R, b.estimated_L, b.estimated_R = (count_L, count_R, estimated_L,
                                                              estimated_R)
        phase = self.phase  # (the phase this step began in decides what it does)
        if phase == ESTIMATE:  # the estimator's samples come through the sensor model
            if sample is None or self.nav is not None:  # [sensors]: the sensed state, not
                self._estimate(t, *self.sensors.measure(x, z, v, a, fz))  # the probe's truth
            elif sample:
                t_s, x_s, z_s, fx_s, fz_s = sample
                # the sample's water velocity as the own sensors give it (the vehicle's v and a
                # where the water moves at fx_s: the estimator inverts them)
                veh = self.vehicle
                v_s, a_s = veh.velocity(v, fx_s), veh.acceleration(v, fx_s)
                self._estimate(t_s, *self.sensors.measure(x_s, z_s, v_s, a_s, fz_s))
        elif phase == CONSENSUS:
            self._consensus(t, left, right)
        elif phase == RENDEZVOUS:
            if s.links:
                self.track.append((t, x))
            if self.layers is not None:  # the layer for after t, from s = (L x)_i
                agreement = (s.has_left * (x - xl) if s.has_left else 0.0) + \
                    (s.has_right * (x - xr) if s.has_right else 0.0)
                ready = self.met_since is not None and t - self.met_since >= s.dwell_time
                self.layers.update(t, h, x, z, v, agreement, s.A, s.M, s.keep_gain, ready)
            if s.surface:  # (else nothing to decide: the rendezvous goes on until stop_time)
                n = int(round(count_L + count_R)) + 1  # the fleet's size
                self._rendezvous(t, h, n, x, xl, xr, left, right, ranges, stamps)
        if self.formation is not None and (phase == SURFACE or phase == RENDEZVOUS and s.links):
            self.formation.advance(t, z, self._keeping(t, x, z, fz, xl, xr, stamps, ranges))
        if phase == SURFACE and self._surfaced(true_z, z):
            self._enter(DONE, t)
        b.phase = self.phase
        navigated = None
        if self.nav is not None:  # the fix due at t, the prediction to t + h with the wave known
            self.nav.advance(t, h, true_x, true_z, self.flow_model)
            navigated = self.nav.position()
        if navigated is None:
            self.navigated_x, self.navigated_v, self.navigated_a = true_x, v, a
        else:
            self.navigated_x = navigated
            self.navigated_v, self.navigated_a = self.nav.motion()
        wp = self.wave_position
        if wp is not None:  # the fz of t read, the prediction to t + h on the waves known
            if self.waves is not None and len(self.waves) > 1 and \
                    wp.waves != navigation.model_of(self.waves):
                wp.use_waves(self.waves, t, z)
            wp.advance(t, h, z, fz)

    @property
    def flow_model(self):
        """The water as the drifter knows it, for its navigation filter: the waves (the fleet's,
        else its own estimate) when it models several, else the one wave (None: not known yet)."""
        for waves in (self.waves, self.own_waves):
            if waves is not None and len(waves) > 1:
                return waves
        return self.params

    def _surfaced(self, true_z, z_measured) -> bool:
        """At the surface: the antenna's GPS fix says so (the true z >= 0), or with
        ``surface_depth`` the pressure sensor does (measured depth within it of 0)."""
        if self.s.surface_depth is None:
            return true_z >= 0.0
        return z_measured >= -self.s.surface_depth

    def _gap_at(self, t, x, xj, vj, aj, t_sent, present):
        """(|x_j - x_i|, heard) over links: like with like, the neighbour's position at its send
        time against the own position then (kept in ``track``), so the meeting test carries no
        prediction error; carried forward to t only where the own past is not kept."""
        if not present:
            return 0.0, 1.0
        tol = link.EPS * max(1.0, abs(t_sent))
        for ts, xs in self.track:
            if abs(ts - t_sent) <= tol:
                return abs(xs - xj), 1.0
        xj, _, _, heard = self.heard(t, xj, vj, aj, t_sent, present)
        return abs(x - xj), heard

    def _prune(self, oldest: float) -> None:
        track = self.track
        while track and track[0][0] < oldest - link.EPS * max(1.0, abs(oldest)):
            track.popleft()

    @property
    def recover(self) -> bool:
        """True from the surfacing on: the vehicle is recovered once at the surface (the
        recovery model, fmus/model/sampling.recovered), so it stays where it surfaced."""
        return self.phase in (SURFACE, DONE)

    def _enter(self, phase: int, t: float) -> None:
        self.phase_end[self.phase] = t
        self.phase = phase
        self.revision += 1

    def _adopt(self) -> None:
        """The law on the mode of the wave it now follows (a profile only: its structure
        depends on k)."""
        if self.profile is not None:
            self.law.adopt(self.params)

    def _publish_estimate(self) -> None:
        b = self.broadcast
        b.alpha_hat, b.k_hat, b.omega_hat, b.phi_hat = self.params
        b.has_estimate = 1.0
        self.revision += 1

    def _estimate(self, t, x, z, v, a, fz) -> None:
        est = self.estimator
        est.observe(t, x, z, v, a, fz)
        if est.status == estimator.CONVERGED and self.s.law == relative.LAYERED:
            self.own_waves = layer_waves(est.estimate)
            self.params = self.own_estimate = self.own_waves[0]
            self.z_hold = est.target_depth()
            self._publish_estimate()
            self._enter(CONSENSUS, t)
        elif est.status == estimator.CONVERGED and self.s.waves != 1:
            self.own_waves = est.waves
            if self.observer is not None and len(est.waves) > 1:  # the last x it reads
                self.wave_position = wave_position.WavePosition(
                    self.vehicle, self.s.H, est.waves, t, x, fz_sigma=self.s.fz_sigma)
            self.params = self.own_estimate = max(est.waves, key=lambda w: w[0])
            self.z_hold = est.target_depth()
            self._publish_estimate()
            self._enter(CONSENSUS, t)
        elif est.status == estimator.CONVERGED:
            e = est.estimate
            self.params = self.own_estimate = (e["alpha"], e["k"], e["omega"], e["phi"])
            self.z_hold = est.target_depth()
            self._publish_estimate()
            self._enter(CONSENSUS, t)
        elif est.status == estimator.FAILED:
            self.failure = est.failure
            self._enter(FAILED, t)

    def _consensus(self, t, left: Broadcast, right: Broadcast) -> None:
        """Pass the partial sums on; once both chains say everybody has an estimate they hold all
        of them: take the average.  Nobody reads a drifter's sums before it has an estimate, and
        they are final once it leaves this phase, so no other phase updates them."""
        s, b = self.s, self.broadcast
        several = s.waves != 1 or s.law == relative.LAYERED  # (layered: a slot per layer)
        if several:  # slot by slot (docs/multiwave.md)
            own = consensus.waves_terms(self.own_waves)
            sums_l, sums_r = (*SUMS_L, *WAVES_L), (*SUMS_R, *WAVES_R)
        else:
            own = consensus.estimate_terms(self.own_estimate)
            sums_l, sums_r = SUMS_L, SUMS_R
        from_left = [getattr(left, k) if s.has_left else 0.0 for k in sums_l]
        from_right = [getattr(right, k) if s.has_right else 0.0 for k in sums_r]
        for names, other in ((sums_l, from_left), (sums_r, from_right)):
            for name, mine, theirs in zip(names, own, other):
                setattr(b, name, mine + theirs)
        self.revision += 1  # (the estimates' counts among the sums)
        if b.estimated_L and b.estimated_R:
            total = [o + l + r for o, l, r in zip(own, from_left, from_right)]
            if s.law == relative.LAYERED:
                self.params = self._adopt_layers(consensus.average_of_waves(total))
            elif several:
                self.waves = consensus.average_of_waves(total)
                self.params = max(self.waves, key=lambda w: w[0])
                self.nw = superposed.normalised(self.waves) if len(self.waves) > 1 else None
            else:
                self.params = consensus.average_of_terms(total)
                self._adopt()
            self._publish_estimate()
            self._enter(RENDEZVOUS, t)

    def _adopt_layers(self, slots):
        """The layered law on the fleet's average two-layer wave: slot 1 the upper layer's
        (U_u, k, omega, phi), slot 2 the lower's U_l; the interface from no net flux.  Returns
        the parameters the broadcast shows, (U_u, k, omega, phi)."""
        s = self.s
        (U_u, k, omega, phi), (U_l, _, _, _) = slots
        interface = twolayer.interface_of(s.H, U_u, U_l)
        # the targets inside their layers (as mission.py requires of a given interface): a
        # margin not below the thinner layer found is cut to half of it
        thinner = min(-interface, s.H + interface)
        margin = s.layer_margin if s.layer_margin < thinner else 0.5 * thinner
        self.layers = layered.LayeredState(layered.Layers(
            s.H, interface, U_u, U_l, margin, s.layer_band, k, omega, phi))
        return U_u, k, omega, phi

    def _observe(self, t, z, fz, ranges) -> None:
        """The relative laws' samples of t: the local phase (once the wave is known) and ranges;
        the switching law decides its layer for the next step."""
        s, ob = self.s, self.observer
        wave = None if self.params is None else self.params[:3]
        sides = self._sides(ranges)
        if self.switching is not None and self.phase == RENDEZVOUS:
            R, R_dot, _, heard = ob.range_sum(t, sides)
            if heard:
                self.switching.update(t, R, R_dot, relative.switch_dwell(s.A, s.C))
        ob.record(t, z, fz, s.H, wave, sides)

    def _rendezvous(self, t, h, n, x, xl, xr, left: Broadcast, right: Broadcast,
                    ranges=None, stamps=None) -> None:
        s, b = self.s, self.broadcast
        unheard = False
        if self.observer is not None:  # the ranges, brought to t; a neighbour not heard from yet is not met
            gaps = self.observer.gaps(t, self._sides(ranges))
            gap = math.inf if gaps is None else max(gaps, default=0.0)
        elif s.links:  # a side not heard from is not met
            tl, vl, al, tr, vr, ar = stamps if stamps is not None else (link.NOT_SENT, 0.0, 0.0) * 2
            gl, hl = self._gap_at(t, x, xl, vl, al, tl, s.has_left)
            gr, hr = self._gap_at(t, x, xr, vr, ar, tr, s.has_right)
            unheard = (s.has_left and not hl) or (s.has_right and not hr)
            gap = max(gl, gr)
            self._prune(min(tl if s.has_left else t, tr if s.has_right else t))
        else:
            gap = max(abs(x - xl) if s.has_left else 0.0, abs(x - xr) if s.has_right else 0.0)
        # the spread is at most the sum of the N - 1 gaps along the line: gaps below
        # tolerance / (N - 1) everywhere guarantee the fleet's spread is below the tolerance
        if gap < s.tolerance / max(1, n - 1) and not unheard:
            self.met_since = t if self.met_since is None else self.met_since
        else:
            self.met_since = None
        ready = self.met_since is not None and t - self.met_since >= s.dwell_time
        if s.links:  # latched: a flag that travels over lossy links must never be taken back
            ready = self.ready = self.ready or ready
        ready_L, ready_R = chain(ready, left.ready_L, right.ready_R, s.has_left, s.has_right)
        if ready_L != b.ready_L or ready_R != b.ready_R:
            self.revision += 1
        b.ready_L, b.ready_R = ready_L, ready_R
        proposal = t + (n + 1) * h if (b.ready_L and b.ready_R) else NEVER
        if proposal < NEVER and s.hop_time > 0.0:  # time for it to reach the far end
            proposal += (n - 1) * s.hop_time
        b.t_surface = min(proposal, b.t_surface,
                          left.t_surface if s.has_left else NEVER,
                          right.t_surface if s.has_right else NEVER)
        rise = t + h >= b.t_surface - 1e-9 * max(1.0, abs(t))
        if s.ascent == ascent.TOGETHER and b.t_surface < NEVER and (s.links or rise):
            self._hold(b.t_surface, h)
        if rise:
            self._enter(SURFACE, t + h)

    def _hold(self, t_surface, h) -> None:
        """ascent = TOGETHER: the fleet's schedule from the agreed time (the same for all), from
        the rise on; over links from the step the drifter holds that time, levelling and keeping
        the cluster until the rise: the law would swing the met fleet apart again over the hop
        budget (docs/mission.md, "The ascent", item 4).  The held time only falls (the minimum
        floods)."""
        s = self.s
        if self.formation is None:
            z_c, reach = ascent.band(self.law, s.A, None if self.layers is None
                                     else self.layers.p)
            self.formation = ascent.Formation(t_surface, z_c, reach, s.M, s.keep_gain, h,
                                              self._keeps(), s.A)
        self.formation.t0 = float(t_surface)
