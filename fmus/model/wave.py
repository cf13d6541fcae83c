"""The ocean: the mode-1 internal wave (1), its partial derivatives, and the other wave models
that meet the ocean contract (two-layer, superposition).

Convention (docs/math.md): x along wave propagation, z is height, surface z = 0, bottom
z = -H.  The ``*_scalar`` functions are float-only copies, bit-for-bit equal, of those the
FMUs call at every step.
"""
from __future__ import annotations

import math

import numpy as np

from .numerics import ArrayMath, math_for


def wave_phase(x, t, k, omega, phi):
    """theta = k x - omega t + phi [rad]."""
    return k * x - omega * t + phi


def flow(x, z, t, H, alpha, k, omega, phi):
    """Water velocity (fx, fz) [m/s] of the mode-1 internal wave (1) at (x, z, t).

    fx = alpha pi/H cos(pi z/H) sin(theta), fz = -alpha k sin(pi z/H) cos(theta).  It derives from
    the stream function psi = alpha sin(pi z/H) sin(theta) (fx = dpsi/dz, fz = -dpsi/dx), so it is
    divergence free, and fz = 0 at the surface (z = 0) and at the bottom (z = -H).
    """
    m = math_for(x, z, t)
    th = k * x - omega * t + phi
    q = math.pi / H * z
    return (alpha * math.pi / H * m.cos(q) * m.sin(th),
            -alpha * k * m.sin(q) * m.cos(th))


def flow_gradient(x, z, t, H, alpha, k, omega, phi):
    """Partial derivatives of flow (1) at (x, z, t), in the order of ``signals.GRADIENT`` [1/s, m/s^2].

    With theta = k x - omega t + phi, q = pi z/H, p = pi/H: dfx/dx = alpha p k cos q cos theta,
    dfx/dz = -alpha p^2 sin q sin theta, dfx/dt = -alpha p omega cos q cos theta, dfz/dx =
    alpha k^2 sin q sin theta, dfz/dz = -alpha k p cos q cos theta (= -dfx/dx: divergence free),
    dfz/dt = -alpha k omega sin q sin theta.
    """
    m = math_for(x, z, t)
    th = k * x - omega * t + phi
    p = math.pi / H
    q = p * z
    cq, sq, ct, st = m.cos(q), m.sin(q), m.cos(th), m.sin(th)
    return (alpha * p * k * cq * ct, -alpha * p * p * sq * st, -alpha * p * omega * cq * ct,
            alpha * k * k * sq * st, -alpha * k * p * cq * ct, -alpha * k * omega * sq * st)


def flow_and_gradient_scalar(x, z, t, H, alpha, k, omega, phi, _sin=math.sin, _cos=math.cos,
                             _pi=math.pi):
    """(*flow(), *flow_gradient()) for floats, the trigonometry shared."""
    th = k * x - omega * t + phi
    p = _pi / H
    q = p * z
    cq, sq, ct, st = _cos(q), _sin(q), _cos(th), _sin(th)
    return (alpha * _pi / H * cq * st, -alpha * k * sq * ct,
            alpha * p * k * cq * ct, -alpha * p * p * sq * st, -alpha * p * omega * cq * ct,
            alpha * k * k * sq * st, -alpha * k * p * cq * ct, -alpha * k * omega * sq * st)


def flow_two_layer(x, z, t, H, a, z_u, k, omega, phi):
    """Water velocity (fx, fz) [m/s] of the linear two-layer interfacial wave behind (4).

    Upper layer (thickness z_u, -z_u < z <= 0) moves uniformly at (a omega/(z_u k)) sin(theta), the
    lower one (thickness H - z_u) at -(a omega/((H - z_u) k)) sin(theta), so the column carries no
    net flux; the interface sits at -z_u - a sin(theta).  fz is linear in depth in each layer, 0 at
    the surface and the bottom, a omega cos(theta) at the interface (continuity holds in each layer).
    """
    m = math_for(x, z, t)
    th = k * x - omega * t + phi
    s, c = m.sin(th), m.cos(th)
    z_l = H - z_u
    upper = z > -z_u
    fx_up, fz_up = a * omega / (z_u * k) * s, -z / z_u * a * omega * c
    fx_lo, fz_lo = -a * omega / (z_l * k) * s, (z + H) / z_l * a * omega * c
    if m is ArrayMath:
        return np.where(upper, fx_up, fx_lo), np.where(upper, fz_up, fz_lo)
    return (fx_up, fz_up) if upper else (fx_lo, fz_lo)


def flow_gradient_two_layer(x, z, t, H, a, z_u, k, omega, phi):
    """flow_two_layer's partial derivatives, in the order of ``signals.GRADIENT`` (each layer's own:
    fx jumps at the interface, which no linearisation bridges)."""
    m = math_for(x, z, t)
    th = k * x - omega * t + phi
    s, c = m.sin(th), m.cos(th)
    z_l = H - z_u
    upper = z > -z_u
    au, al = a * omega / z_u, a * omega / z_l
    up = (au * c, 0.0 * s, -au * omega / k * c, z / z_u * a * omega * k * s, -au * c,
          -z / z_u * a * omega * omega * s)
    lo = (-al * c, 0.0 * s, al * omega / k * c, -(z + H) / z_l * a * omega * k * s, al * c,
          (z + H) / z_l * a * omega * omega * s)
    if m is ArrayMath:
        return tuple(np.where(upper, g_up, g_lo) for g_up, g_lo in zip(up, lo))
    return up if upper else lo


def flow_superposition(x, z, t, H, waves):
    """Sum of mode-1 waves (1); ``waves`` is a sequence of (alpha, k, omega, phi)."""
    fx = fz = 0.0
    for alpha, k, omega, phi in waves:
        if alpha != 0.0:
            gx, gz = flow(x, z, t, H, alpha, k, omega, phi)
            fx, fz = fx + gx, fz + gz
    return fx, fz


def flow_gradient_superposition(x, z, t, H, waves):
    """flow_superposition's partial derivatives: the sum of each wave's flow_gradient."""
    total = (0.0,) * 6
    for alpha, k, omega, phi in waves:
        if alpha != 0.0:
            total = tuple(g + h for g, h in zip(total, flow_gradient(x, z, t, H, alpha, k, omega, phi)))
    return total
