"""Control laws: the rendezvous law ``Law`` ((9), (14), the depth law (12); its paper, relative,
switching and layered variants) and depth keeping, in the project's depth convention
(d = cos(pi z / H): 1 at the surface, 0 at mid-depth, -1 at the bottom).  The gain conditions
of Theorems 5.4 and 6.4: fmus/model/gains.py.
"""
from __future__ import annotations

import math

import numpy as np

from .numerics import TINY_ROOT, sat
from .relative import phase_rate
from .vehicle import Lagrangian


def depth_from_d(d, H):
    """Inverse of d = cos(pi z / H) on z in [-H, 0]: z = -(H/pi) arccos(d)."""
    return -H / math.pi * np.arccos(np.clip(d, -1.0, 1.0))


class Law:
    """The rendezvous law of one drifter, written once: the virtual law w = -A tanh(s) sin(theta)
    ((9), (14)), the depth law (12) that makes d = cos(pi z/H) track w at rate C (saturated at
    M) after cancelling the water's vertical speed, and the agreement signal s from the
    vehicle's ``agreement`` quantity y (x for (9), c x + v for (14)).

    Its variants differ only in where s and the phase theta come from: ``paper`` (absolute
    positions: s = (L y)_i over the line graph, theta = k x - omega t + phi), ``relative`` (the
    signed ranges to the neighbours and the phase read from the water, fmus/model/relative.py)
    and ``switching`` (ranges only: w = layer A |tanh(s)|, no phase).  Each returns (u, w, e):
    the vertical command, the virtual control and the tracking error e = d - w.  Floats only
    (the FMUs' per-step path; the reference and the tests call the same code).
    """

    __slots__ = ("vehicle", "A", "C", "M", "H", "_agreement", "_positions")

    def __init__(self, vehicle, A, C, M, H):
        self.vehicle = vehicle
        self._agreement = vehicle.agreement  # bound once: it runs three times per command
        # law (9): the agreement quantity is the position itself (y = x, dy/dt = v), so
        # ``disagreement`` reads the positions and velocities without calling it
        self._positions = type(vehicle).agreement is Lagrangian.agreement
        self.A, self.C, self.M, self.H = float(A), float(C), float(M), float(H)

    def track(self, d, fz, w, w_dot, _sqrt=math.sqrt, _pi=math.pi):
        """(u, w, e): u = -fz + the depth law (12) for our convention, saturated at M [m/s].

        With dd/dt = (pi/H) sqrt(1 - d^2) dz/dt (ERRATA 2), dz/dt = H (dw/dt - C sgn(d - w)) /
        (pi sqrt(1 - d^2)) gives de/dt = -C sgn(e) for e = d - w while unsaturated;
        sqrt(1 - d^2) is floored at TINY_ROOT (the surface and the bottom)."""
        r = 1.0 - d * d
        root = _sqrt(0.0 if r < 0.0 else r)
        if root < TINY_ROOT:
            root = TINY_ROOT
        e = d - w
        sign = 1.0 if e > 0.0 else -1.0 if e < 0.0 else 0.0  # sgn(e) (numerics.sgn)
        H, M = self.H, self.M
        raw = H / (_pi * root) * (w_dot - self.C * sign)
        raw = -M if raw < -M else M if raw > M else raw  # sat(raw, M)
        return -fz + raw, w, e

    def virtual(self, s, s_dot, sin_t, cos_t, theta_dot, _tanh=math.tanh):
        """(w, dw/dt) of w = -A tanh(s) sin(theta): dw/dt = -A (sech^2(s) ds/dt sin(theta) +
        tanh(s) cos(theta) dtheta/dt), the exact total derivative (no finite differences)."""
        A = self.A
        ts = _tanh(s)
        return -A * ts * sin_t, -A * ((1.0 - ts * ts) * s_dot * sin_t + ts * cos_t * theta_dot)

    def depth(self, z, _cos=math.cos, _pi=math.pi):
        """d = cos(pi z / H)."""
        return _cos(_pi * z / self.H)

    def depth_at(self, d) -> float:
        """The height where the law's d is ``d`` (``depth``'s inverse)."""
        return float(depth_from_d(d, self.H))

    def slope_at(self, z) -> float:
        """dd/dz at z: (pi/H) sqrt(1 - d^2) = -(pi/H) sin(pi z/H)."""
        return -math.pi / self.H * math.sin(math.pi * z / self.H)

    def surface_speed(self, wave) -> float:
        """The wave's fx per unit d: alpha pi/H (fx = alpha (pi/H) d sin(theta))."""
        return wave[0] * math.pi / self.H

    def disagreement(self, x, v, a, xl, vl, al, xr, vr, ar, has_left, has_right):
        """(s, ds/dt): s = (L y)_i = sum over the existing neighbours j of (y_i - y_j), y the
        agreement quantity of (x, v, a); has_left/has_right as 0.0 / 1.0."""
        if self._positions:  # y = x (law (9)): the same numbers, three calls fewer
            return (has_left * (x - xl) + has_right * (x - xr),
                    has_left * (v - vl) + has_right * (v - vr))
        agreement = self._agreement
        y, y_dot = agreement(x, v, a)
        yl, yl_dot = agreement(xl, vl, al)
        yr, yr_dot = agreement(xr, vr, ar)
        return (has_left * (y - yl) + has_right * (y - yr),
                has_left * (y_dot - yl_dot) + has_right * (y_dot - yr_dot))

    def paper(self, t, wave, x, z, v, a, fz, xl, vl, al, xr, vr, ar, has_left, has_right,
              _sin=math.sin, _cos=math.cos, _tanh=math.tanh):
        """Laws (9)/(14): s = (L y)_i = sum over the existing neighbours j of (y_i - y_j), its
        rate from dy/dt; theta = k x - omega t + phi, dtheta/dt = k v - omega.
        ``wave`` = (alpha, k, omega, phi); has_left/has_right as 0.0 / 1.0.

        That is ``track(depth(z), fz, *virtual(*disagreement(...), sin(theta), cos(theta),
        dtheta/dt))`` with ``virtual`` (and law (9)'s ``disagreement``) written out: the FMU's
        per-step path, two calls fewer, the same operations in the same order
        (tests/test_vehicle_law.py, bit for bit); ``depth`` and ``track`` are called (a law on
        a mode, mode_law.ModeLaw, has its own)."""
        if self._positions:  # law (9): y = x
            s = has_left * (x - xl) + has_right * (x - xr)
            s_dot = has_left * (v - vl) + has_right * (v - vr)
        else:
            s, s_dot = self.disagreement(x, v, a, xl, vl, al, xr, vr, ar, has_left, has_right)
        _, k, omega, phi = wave
        theta = k * x - omega * t + phi  # ocean.wave_phase
        A, sin_t, ts = self.A, _sin(theta), _tanh(s)
        w_dot = -A * ((1.0 - ts * ts) * s_dot * sin_t + ts * _cos(theta) * (k * v - omega))
        return self.track(self.depth(z), fz, -A * ts * sin_t, w_dot)

    def superposed(self, t, nw, x, z, v, a, fz, xl, vl, al, xr, vr, ar, has_left, has_right):
        """The law on K superposed waves (docs/multiwave.md): track ``superposed_virtual``.
        ``nw``: superposed.normalised(waves).  One wave: ``paper`` to the last bit."""
        return self.track(self.depth(z), fz, *self.superposed_virtual(
            t, nw, x, v, a, xl, vl, al, xr, vr, ar, has_left, has_right))

    def superposed_virtual(self, t, nw, x, v, a, xl, vl, al, xr, vr, ar, has_left, has_right,
                           _sin=math.sin, _cos=math.cos, _tanh=math.tanh):
        """(w, dw/dt) of w = -A tanh(s) g, g = sum_i c_i sin(theta_i), c_i = alpha_i / sum alpha
        (|g| <= 1), s as in ``paper``: dw/dt = -A (sech^2(s) ds/dt g + tanh(s) sum_i c_i
        cos(theta_i) (k_i v - omega_i)), exact.  One wave (c = 1.0) gives ``virtual``'s numbers
        bit for bit: the sums start at 0.0 and every product is taken in its order."""
        s, s_dot = self.disagreement(x, v, a, xl, vl, al, xr, vr, ar, has_left, has_right)
        A = self.A
        ts = _tanh(s)
        g = rate = 0.0
        for c, k, omega, phi in nw:
            theta = k * x - omega * t + phi
            g += c * _sin(theta)
            rate += ts * (c * _cos(theta)) * (k * v - omega)
        return -A * ts * g, -A * ((1.0 - ts * ts) * s_dot * g + rate)

    def relative(self, wave, z, fz, sin_t, cos_t, R, R_dot, R_ddot):
        """The relative law: s = -(the agreement quantity of R), R = the sum of the signed
        ranges x_j - x_i to the neighbours ((L x)_i = -R), with its rates; (sin_t, cos_t) the
        local phase read from the water, dtheta/dt from the model (relative.phase_rate)."""
        alpha, k, omega = wave[:3]
        d = self.depth(z)
        y, y_dot = self._agreement(R, R_dot, R_ddot)
        w, w_dot = self.virtual(-y, -y_dot, sin_t, cos_t,
                                phase_rate(sin_t, d, alpha, k, omega, self.H))
        return self.track(d, fz, w, w_dot)

    def superposed_relative(self, t, nw, xi, v, z, fz, R, R_dot, R_ddot, _sin=math.sin,
                            _cos=math.cos, _tanh=math.tanh):
        """The relative law on K superposed waves (docs/relative_law.md, "Several waves"): s from
        the ranges as in ``relative``, g = sum_i c_i sin(theta_i) and its rate at xi, the
        position in the waves' frame read from fz (wave_position.py), v the model's velocity
        there; w = -A tanh(s) g tracked by the depth law (12)."""
        y, y_dot = self._agreement(R, R_dot, R_ddot)
        s, s_dot = -y, -y_dot
        ts = _tanh(s)
        g = rate = 0.0
        for c, k, omega, phi in nw:
            theta = k * xi - omega * t + phi
            g += c * _sin(theta)
            rate += c * _cos(theta) * (k * v - omega)
        A = self.A
        return self.track(self.depth(z), fz, -A * ts * g,
                          -A * ((1.0 - ts * ts) * s_dot * g + ts * rate))

    def layered(self, state, t, z, fz, gain):
        """The layered law (the two-layer wave, fmus/model/layered.py): keep the depth target of
        the layer ``state`` (a layered.LayeredState) aims for at t, ``margin`` off the interface,
        by depth keeping at rate ``gain`` bounded by M.  w is that layer (+1 upper, -1 lower), e
        the depth error over H."""
        layer = state.layer_at(t, z)
        target = state.p.target(layer)
        return depth_keeping_command(z, target, fz, gain, self.M), layer, (z - target) / self.H

    def switching(self, layer, z, fz, R, R_dot, _tanh=math.tanh):
        """The switching law: track w = layer A |tanh(s)| (no phase; dw/dt taken as 0), s from
        the ranges as in ``relative``; ``layer`` (+1 above mid-depth, -1 below) is
        relative.SwitchingState's."""
        y, _ = self._agreement(R, R_dot, 0.0)
        return self.track(self.depth(z), fz, layer * self.A * abs(_tanh(-y)), 0.0)


def depth_keeping_command(z, z_target, fz, gain, M):
    """u = -fz + sat(-gain (z - z_target), M) [m/s]: cancel the wave's vertical velocity, then
    close the depth error at rate ``gain`` [1/s] with the remaining rate bounded by M [m/s].

    With dz/dt = fz + u the error obeys d(z - z_target)/dt = -gain (z - z_target) while unsaturated;
    with Euler steps of dt (inputs held) it shrinks by (1 - gain dt) per step: 0 < gain dt < 2.
    Floats or numpy arrays.
    """
    return -fz + sat(-gain * (z - z_target), M)
