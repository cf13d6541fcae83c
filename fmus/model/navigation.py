"""Own navigation under imperfect sensing ([sensors], docs/sensing.md): an acoustic position fix
every ``position_period`` s with error ``position_sigma``, a pressure depth with error
``depth_sigma`` at every step, and the Kalman filter that carries the position and velocity
between fixes.  Pure numpy; the controller FMU and the monolithic reference both run it inside
``autonomy.DrifterLogic``, so the same seed draws the same fixes and depths in both.

The filter (docs/sensing.md derives it) is an extended Kalman filter on

    Lagrangian (3):  s = (x, b),     dx/dt = f(x, t) + b,               db/dt = w
    drag (2):        s = (x, v, b),  dx/dt = v, dv/dt = -c (v - f(x, t) - b), db/dt = w

with f(x, t) = fx(x, z_meas, t) of the wave (or the superposed waves) the drifter knows (given,
or its estimate once it has one) and f = 0 before that (then b is the water velocity itself: the constant-velocity model); b
is the part of the water velocity the model does not explain, a random walk of intensity q
(E[w(t) w(s)] = q delta(t - s)).  One prediction per communication step (exact for the linearised
model: matrix exponentials), one update per fix (y = x + N(0, position_sigma^2)).

In a stratified column ([stratification], docs/stratification.md) the wave the drifter knows is
mode 1 of its profile: f = alpha W'(z) sin(theta), W the mode's structure at the wave's k (the one
the controller's law and estimator use), in place of the wave (1)'s alpha (pi/H) cos(pi z/H).
"""
from __future__ import annotations

import math

import numpy as np

from .ocean import Mode1Wave, StratifiedWave

R_MIN = 1e-12  #: [m^2] floor of the fix variance, so a perfect fix (sigma = 0) is still a division
TIME_TOL = 1e-6  #: fraction of a step within which two times are the same instant


def expm(a: np.ndarray) -> np.ndarray:
    """exp(a) of a small square matrix: scaling and squaring of a 13-term Taylor series (norm <= 1/2: error < 1e-13) (numpy
    only: the FMUs carry no scipy).  Accurate to rounding for the well-scaled blocks used here."""
    norm = float(np.max(np.sum(np.abs(a), axis=1))) if a.size else 0.0
    squarings = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    m = a / 2.0 ** squarings
    out = np.eye(a.shape[0])
    term = np.eye(a.shape[0])
    for j in range(1, 14):
        term = term @ m / j
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out


def phis(y: float):
    """(e^y, phi1, phi2, psi)(y): phi1 = (e^y - 1)/y, phi2 = (e^y - 1 - y)/y^2 and
    psi = ((e^(2y) - 1)/2 - 2 (e^y - 1) + y)/y^3, the integrals of the 2-state prediction
    (series near 0, where the closed forms cancel)."""
    ey = math.exp(y)
    if abs(y) > 0.1:
        return (ey, (ey - 1.0) / y, (ey - 1.0 - y) / (y * y),
                (0.5 * (ey * ey - 1.0) - 2.0 * (ey - 1.0) + y) / (y * y * y))
    p1 = p2 = ps = 0.0
    term = 1.0  # y^j / j!
    for j in range(0, 14):
        if j >= 1:
            term *= y / j
        # phi1 = sum y^j/(j+1)!, phi2 = sum y^j/(j+2)!, psi = sum (2^(j+2) - 2) y^j/(j+3)!
        p1 += term / (j + 1)
        p2 += term / ((j + 1) * (j + 2))
        ps += (2.0 ** (j + 2) - 2.0) * term / ((j + 1) * (j + 2) * (j + 3))
    return ey, p1, p2, ps


def flow_x(x, z, t, H, wave):
    """(fx, dfx/dx, dfx/dz, dfx/dt) at one point of the filter's model of the water: the mode-1
    wave (1) ``wave`` = (alpha, k, omega, phi), or several superposed, ((alpha, k, omega, phi),
    ...) (docs/multiwave.md: their sum, term by term)."""
    if not isinstance(wave[0], tuple):
        f = Mode1Wave(H, *wave).flow_and_gradient(x, z, t)
        return f[0], f[2], f[3], f[4]
    out = (0.0, 0.0, 0.0, 0.0)
    for one in wave:
        out = tuple(a + b for a, b in zip(out, flow_x(x, z, t, H, one)))
    return out


def model_of(wave) -> tuple:
    """A wave model as the filter holds it (floats; one wave or a tuple of waves): comparable
    with ``==``."""
    if isinstance(wave[0], (tuple, list)):
        return tuple(tuple(float(q) for q in w) for w in wave)
    return tuple(float(q) for q in wave)


class ModeFlow:
    """The filter's model of the water in a stratified column: ``flow_x`` of mode 1 of the
    profile, the mode at each wave's k from ``mode_of(k)`` (modes.Mode; solved once per wave)."""

    def __init__(self, mode_of):
        self.mode_of = mode_of
        self._waves = {}  # wave -> its StratifiedWave (the current one and the one before)

    def __call__(self, x, z, t, H, wave):
        ocean = self._waves.get(wave)
        if ocean is None:
            alpha, k, omega, phi = wave
            ocean = StratifiedWave.of_mode(self.mode_of(abs(k)), alpha, k, omega, phi)
            if len(self._waves) > 1:
                self._waves.pop(next(iter(self._waves)))
            self._waves[wave] = ocean
        f = ocean.flow_and_gradient(float(x), float(z), float(t))
        return f[0], f[2], f[3], f[4]


class PositionFilter:
    """The Kalman filter of one drifter's own horizontal position and velocity.

    vehicle: the drifter's model (fmus/model/vehicle.py; ``order`` 2 gives the drag filter with
    its ``c``, drag parameter over mass [1/s]); H [m];
    fix_sigma [m]; depth_sigma [m] (how wrong the depth the flow is evaluated at may be: its
    effect enters the process noise); q_free, q_model [m^2/s^3]: intensity of the velocity walk
    without and with a wave model; flow: the wave model's (fx, dfx/dx, dfx/dz, dfx/dt) at
    (x, z, t, H, wave) (``flow_x``: the wave (1); ``ModeFlow``: mode 1 of a profile).
    """

    def __init__(self, vehicle, H, fix_sigma, depth_sigma, q_free, q_model, flow=flow_x):
        self._flow_x = flow
        self.second_order = vehicle.order == 2
        self.c, self.H = float(vehicle.c), float(H)
        self.R = max(float(fix_sigma) ** 2, R_MIN)
        self.depth_var = float(depth_sigma) ** 2
        self.q_free, self.q_model = float(q_free), float(q_model)
        self.n = 3 if self.second_order else 2
        self.s = np.zeros(self.n)  #: the state estimate (x, b) or (x, v, b)
        self.P = np.zeros((self.n, self.n))  #: its covariance
        self.wave = None  #: (alpha, k, omega, phi) the prediction uses (None: constant velocity)

    # -- set-up ---------------------------------------------------------------------------------
    def start(self, x_fix: float, v_sigma: float, b_sigma: float) -> None:
        """First fix x_fix at deployment; the velocity (drag: v) 0 with standard deviation
        v_sigma, the unexplained water velocity b 0 with b_sigma."""
        self.s = np.zeros(self.n)
        self.s[0] = x_fix
        self.P = np.diag([self.R] + [v_sigma ** 2] * (self.n - 2) + [b_sigma ** 2])

    def use_wave(self, wave, t: float, z: float) -> None:
        """From now on predict with the wave (alpha, k, omega, phi), or the waves ((alpha, k,
        omega, phi), ...): b becomes the part of the
        water velocity it does not explain (the velocity estimate is unchanged)."""
        if wave is None:
            return
        wave = model_of(wave)
        if wave == self.wave:
            return
        old = 0.0 if self.wave is None else self._flow_x(self.s[0], z, t, self.H, self.wave)[0]
        self.wave = wave
        self.s[-1] += old - self._flow_x(self.s[0], z, t, self.H, self.wave)[0]

    # -- what the filter says -------------------------------------------------------------------
    def flow(self, t, z, s=None, wave=None):
        """(f, df/dx, df/dz, df/dt) of the model at the estimate (all 0 without a wave)."""
        s, wave = (self.s, self.wave) if s is None else (s, wave)
        if wave is None:
            return 0.0, 0.0, 0.0, 0.0
        return self._flow_x(s[0], z, t, self.H, wave)

    def state(self, t, z, s=None, wave=None):
        """(x, v, a) at the estimate (or at a saved estimate ``s`` with its ``wave``): position,
        horizontal velocity and its rate, the flow taken at depth z."""
        s, wave = (self.s, self.wave) if s is None else (s, wave)
        f = self.flow(t, z, s, wave)[0]
        if self.second_order:
            x, v, b = s
            return float(x), float(v), float(-self.c * (v - f - b))
        return float(s[0]), float(f + s[1]), 0.0

    # -- the two steps of a Kalman filter -------------------------------------------------------
    def predict(self, t: float, h: float, z: float) -> None:
        """From t to t + h, the flow taken at the measured depth z (held over the step)."""
        if self.second_order:
            self.predict_expm(t, h, z)
        else:
            self._predict_lagrangian(t, h, z)

    def predict_expm(self, t: float, h: float, z: float) -> None:
        """predict() by matrix exponentials, for either model (the drag model's path; for the
        Lagrangian one it checks the closed form)."""
        n = self.n
        f, f_x, f_z, f_t = self.flow(t, z)
        a = np.zeros((n, n))
        g = np.zeros(n)  # ds/dt at the estimate
        g_t = np.zeros(n)  # its explicit rate in time (the wave moves during the step)
        gz = np.zeros(n)  # where a depth error enters: d(ds/dt)/dz
        if self.second_order:
            x, v, b = self.s
            c = self.c
            a[0, 1] = 1.0
            a[1, 0], a[1, 1], a[1, 2] = c * f_x, -c, c
            g[:] = v, -c * (v - f - b), 0.0
            g_t[1], gz[1] = c * f_t, c * f_z
        else:
            a[0, 0], a[0, 1] = f_x, 1.0
            g[0], g_t[0], gz[0] = f + self.s[1], f_t, f_z
        # ds/dtau = A ds + g + g_t tau over the step, and the response to a constant depth error:
        # one exponential of the augmented system [ds, tau, 1, dz] (exact for the linear model)
        m = np.zeros((n + 3, n + 3))
        m[:n, :n], m[:n, n], m[:n, n + 1], m[:n, n + 2] = a, g_t, g, gz
        m[n, n + 1] = 1.0
        e = expm(m * h)
        phi, step, depth = e[:n, :n], e[:n, n + 1], e[:n, n + 2]
        # Van Loan: the covariance the velocity walk adds over the step.  Its block exp(-A h)
        # grows as e^(c h): for a stiff drag (c h > 1) take it over h / 2^j and double j times,
        # Q(2 r) = Phi(r) Q(r) Phi(r)^T + Q(r), Phi(2 r) = Phi(r)^2
        q = self.q_free if self.wave is None else self.q_model
        norm = float(np.max(np.sum(np.abs(a), axis=1))) * h
        j = max(0, int(math.ceil(math.log2(norm)))) if norm > 1.0 else 0
        vl = np.zeros((2 * n, 2 * n))
        vl[:n, :n], vl[n:, n:] = -a, a.T
        vl[n - 1, 2 * n - 1] = q
        ev = expm(vl * (h / 2.0 ** j))
        trans = ev[n:, n:].T
        walk = trans @ ev[:n, n:]
        for _ in range(j):
            walk = trans @ walk @ trans.T + walk
            trans = trans @ trans
        self.s = self.s + step
        P = phi @ self.P @ phi.T + 0.5 * (walk + walk.T) + self.depth_var * np.outer(depth, depth)
        self.P = 0.5 * (P + P.T)

    def _predict_lagrangian(self, t, h, z) -> None:
        """predict() for s = (x, b) in closed form: with l = df/dx, dx/dtau = l dx + b + f +
        f_t tau (+ f_z dz) gives x(h) = x + h phi1(l h) (f + b) + h^2 phi2(l h) f_t, the
        transition [[e^(l h), h phi1], [0, 1]] and the walk's covariance
        q [[h^3 psi, h^2 phi2], [h^2 phi2, h]] (docs/sensing.md)."""
        f, f_x, f_z, f_t = self.flow(t, z)
        x, b = float(self.s[0]), float(self.s[1])
        ey, p1, p2, ps = phis(f_x * h)
        q = self.q_free if self.wave is None else self.q_model
        g = h * p1  # response of x to a constant rate over the step
        x_new = x + g * (f + b) + h * h * p2 * f_t
        (p00, p01), (_, p11) = self.P
        # P <- Phi P Phi^T + walk + depth error, Phi = [[ey, g], [0, 1]]
        n00 = ey * ey * p00 + 2.0 * ey * g * p01 + g * g * p11 + q * h ** 3 * ps \
            + self.depth_var * (g * f_z) ** 2
        n01 = ey * p01 + g * p11 + q * h * h * p2
        n11 = p11 + q * h
        self.s = np.array([x_new, b])
        self.P = np.array([[n00, n01], [n01, n11]])

    def update(self, y: float) -> None:
        """A fix y of the position (Joseph form: the covariance stays symmetric and positive)."""
        if not self.second_order:  # the same in floats
            (p00, p01), (_, p11) = self.P
            R = self.R
            s = p00 + R
            k0, k1 = p00 / s, p01 / s
            r = y - float(self.s[0])
            self.s = np.array([float(self.s[0]) + k0 * r, float(self.s[1]) + k1 * r])
            # (I - K H) P (I - K H)^T + R K K^T with H = (1, 0)
            a = 1.0 - k0
            n00 = a * a * p00 + R * k0 * k0
            n01 = a * (p01 - k1 * p00) + R * k0 * k1
            n11 = p11 - 2.0 * k1 * p01 + k1 * k1 * p00 + R * k1 * k1
            self.P = np.array([[n00, n01], [n01, n11]])
            return
        P = self.P
        gain = P[:, 0] / (P[0, 0] + self.R)
        self.s = self.s + gain * (y - self.s[0])
        i_kh = np.eye(self.n)
        i_kh[:, 0] -= gain
        P = i_kh @ P @ i_kh.T + self.R * np.outer(gain, gain)
        self.P = 0.5 * (P + P.T)


class Navigation:
    """One drifter's sensed own state: the fixes and depths drawn from seeded generators, the
    filter, and what the controller reads at each communication point.

    The controller reads ``sensed(t, ...)`` (pure: any number of times per step), then calls
    ``advance(t, h, ...)`` once: it takes the fix due at t (so a fix acts from the next step on:
    one step of processing latency), predicts to t + h and draws the depth error of t + h.  The
    reading of t stays available until the next advance, so a caller asking at t before or after
    the advance at t gets the same values (the co-simulation asks before, the reference after).
    """

    def __init__(self, vehicle, H, position_sigma, position_period, depth_sigma, seed,
                 q_free, q_model, v_sigma, wave=None, x_start=0.0, t_start=0.0,
                 fz_sigma=0.0, fz_bias=0.0, depth_bias=0.0, positioning=None, flow=flow_x,
                 z_start=None):
        self.sigma, self.period = float(position_sigma), float(position_period)
        self.depth_sigma = float(depth_sigma)
        self.depth_bias = float(depth_bias)
        self.fz_sigma, self.fz_bias = float(fz_sigma), float(fz_bias)
        #: where the fixes come from (fmus/model/positioning.py; None: the true x + sigma N)
        self.positioning = positioning
        self.wave = wave  # the wave known at deployment (None: constant velocity until estimated)
        # the velocity's prior spread is the flow's scale; b's is that without a model, the
        # model's error (sqrt(q_model / q_free) of it) with one
        self.v_sigma = float(v_sigma)
        self.b_sigma = self.v_sigma * (1.0 if wave is None or q_free <= 0.0
                                       else math.sqrt(q_model / q_free))
        self.filter = (PositionFilter(vehicle, H, position_sigma, depth_sigma, q_free, q_model,
                                      flow) if self.period > 0.0 else None)
        self._fixes = np.random.default_rng([int(seed), 1])  # one stream per sensor, so the depth
        self._depths = np.random.default_rng([int(seed), 2])  # sigma leaves the fixes alone
        self._fzs = np.random.default_rng([int(seed), 3])  # the measured fz's errors
        if positioning is not None:  # its travel times draw from the fixes' stream
            positioning.rng = self._fixes
        self.next_fix = None  #: time of the next fix [s]
        self.fixes = 0  #: fixes taken
        self._now = None  # (t, depth error, filter state, its wave, fz error): what is read at t
        self._before = None  # the same for the previous communication point
        # the first fix at deployment (x_start: where the ship put the drifter), so the estimate
        # does not depend on whatever inputs a master sets before the first step
        self._start(t_start, x_start)
        #: the measured depth the last prediction held (``motion`` takes the flow there); at
        #: deployment the start height's measured (mid-depth if none is given)
        self._held_depth = (-0.5 * float(H) if z_start is None else float(z_start)) + \
            self._now[1]

    def _snapshot(self, t):
        f = self.filter
        dz = self.depth_sigma * float(self._depths.standard_normal())
        if self.depth_bias:
            dz += self.depth_bias
        dfz = self.fz_bias
        if self.fz_sigma > 0.0:
            dfz += self.fz_sigma * float(self._fzs.standard_normal())
        return (t, dz, None, None, dfz) if f is None else (t, dz, f.s.copy(), f.wave, dfz)

    def _start(self, t, x) -> None:
        if self.filter is not None:
            self.filter.start(x + self.sigma * float(self._fixes.standard_normal()), self.v_sigma,
                              self.b_sigma)
            if self.wave is not None:  # the velocity is the flow at the fix, b = 0
                self.filter.wave = model_of(self.wave)
            self.fixes, self.next_fix = 1, t + self.period
        self._now = self._snapshot(t)

    def _at(self, t):
        before, now = self._before, self._now
        if before is not None and abs(t - before[0]) < abs(t - now[0]):
            return before
        return now

    def sensed(self, t, x, z, v, a):
        """(x, z, v, a) as the controller knows them at t: the filter's position, velocity and
        acceleration (the true x, v, a without fixes) and the measured depth."""
        _, dz, s, wave, _ = self._at(t)
        zm = z + dz
        if s is None:
            return x, zm, v, a
        xe, ve, ae = self.filter.state(t, zm, s, wave)
        return xe, zm, ve, (ae if self.filter.second_order else a)

    def position(self):
        """The filter's x at the latest communication point it has predicted to (what ``sensed``
        gives there), or None without position fixes."""
        s = self._now[2]
        return None if s is None else float(s[0])

    def motion(self):
        """The filter's (v, a) at the latest communication point it has predicted to, the flow
        taken at the measured depth the prediction held (the step's: the next depth is not
        measured yet), or None without position fixes."""
        t, _, s, wave, _ = self._now
        if s is None:
            return None
        _, v, a = self.filter.state(t, self._held_depth, s, wave)
        return v, a

    def depth(self, t, z):
        """The measured depth at t."""
        return z + self._at(t)[1]

    def vertical(self, t, fz):
        """The measured vertical water speed at t: fz + bias + sigma N(0, 1), one draw per
        communication point (so every use at t sees the same value)."""
        error = self._at(t)[4]
        return fz + error if error else fz  # (fz itself without an error: -0.0 stays -0.0)

    def advance(self, t, h, x, z, wave=None) -> None:
        """Take the fix due at t (the true x plus its error), switch the filter to ``wave`` (the
        wave the drifter now knows, or None), predict to t + h with the depth measured at t, and
        draw the depth error of t + h."""
        zm = z + self._at(t)[1]
        f = self.filter
        if f is not None:
            f.use_wave(wave, t, zm)
            if t >= self.next_fix - TIME_TOL * h:
                if self.positioning is None:
                    y = x + self.sigma * float(self._fixes.standard_normal())
                else:  # travel times from the array, solved at the measured depth
                    y = self.positioning.fix(t, x, z, zm, float(f.s[0]))
                if y is not None:
                    f.update(y)
                    self.fixes += 1
                self.next_fix += self.period
            f.predict(t, h, zm)
            self._held_depth = zm
        self._before = self._now
        self._now = self._snapshot(t + h)
