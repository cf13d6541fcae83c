"""Lemma 4.1/4.2 corrected (ERRATA 3): period and drift of a depth-keeping drifter, and
the wave's parameters from two periods and one drift (docs/estimation.md).
"""
from __future__ import annotations

import math

import numpy as np


TWO_PI = 2.0 * math.pi


def wrap_angle(a):
    """a wrapped to [-pi, pi) [rad]; floats or arrays."""
    return (a + math.pi) % TWO_PI - math.pi


def depth_ratio(H, alpha, k, omega, z):
    """r = k alpha pi cos(pi z/H) / (omega H) (dimensionless, ERRATA 3): periodic iff |r| < 1."""
    return k * alpha * math.pi * np.cos(math.pi * z / H) / (omega * H)


def period_and_drift(H, alpha, k, omega, z):
    """(r, T, dX) of a Lagrangian drifter held at depth z: the forward form of (6)-(7), corrected.

    T = 2 pi / (omega sqrt(1 - r^2)) [s], dX = (2 pi / k)(1 / sqrt(1 - r^2) - 1) [m] per period;
    T = inf and dX = nan where |r| >= 1 (trapped).  Scalars.
    """
    r = float(depth_ratio(H, alpha, k, omega, z))
    if abs(r) >= 1.0:
        return r, math.inf, math.nan
    root = math.sqrt(1.0 - r * r)
    return r, TWO_PI / (omega * root), TWO_PI / k * (1.0 / root - 1.0)


def lemma42(H, z1, z2, T1, T2, dX1):
    """Corrected Lemma 4.2: (alpha, k, omega) from the periods T1, T2 [s] held at z1, z2 [m] and the
    displacement dX1 [m] over one period at z1.  Returns a dict; raises ValueError with the reason.

    With c_i = cos(pi z_i/H) and K = k alpha pi / H, (6) reads (2 pi/T_i)^2 = omega^2 - K^2 c_i^2,
    so K^2 = ((2 pi/T1)^2 - (2 pi/T2)^2) / (c2^2 - c1^2) and omega^2 = (2 pi/T1)^2 + K^2 c1^2;
    (7) reads k dX1 = omega T1 - 2 pi.  alpha = |K| H / (|k| pi) > 0 (the sign of alpha is a shift
    of phi by pi); omega > 0 by convention, and the sign of k (propagation) is the sign of dX1.
    """
    c1, c2 = math.cos(math.pi * z1 / H), math.cos(math.pi * z2 / H)
    if abs(c1 * c1 - c2 * c2) < 1e-9:
        raise ValueError(f"cos^2(pi z/H) equal at z1 = {z1:g} and z2 = {z2:g} m: "
                         "the periods carry no K")
    if not (T1 > 0.0 and T2 > 0.0 and math.isfinite(T1) and math.isfinite(T2)):
        raise ValueError(f"periods must be positive and finite (T1 = {T1:g}, T2 = {T2:g} s)")
    w1, w2 = TWO_PI / T1, TWO_PI / T2
    K2 = (w1 * w1 - w2 * w2) / (c2 * c2 - c1 * c1)
    if not K2 > 0.0:
        raise ValueError(f"periods T1 = {T1:.6g} s, T2 = {T2:.6g} s are not ordered as (6) "
                         "requires (the depth nearer mid-depth, smaller |cos(pi z/H)|, has the "
                         "shorter period)")
    omega = math.sqrt(w1 * w1 + K2 * c1 * c1)
    lead = omega * T1 - TWO_PI  # > 0 whenever K2 > 0
    if dX1 == 0.0 or not math.isfinite(dX1):
        raise ValueError("no net displacement over the period at z1: k undetermined by (7)")
    k = lead / dX1
    alpha = math.sqrt(K2) * H / (abs(k) * math.pi)
    return {"alpha": alpha, "k": k, "omega": omega}


def lemma42_phase(H, alpha, k, omega, t, x, z, fx, fz):
    """phi [rad] from samples (t, x, z, fx, fz) given alpha, k, omega: the last step of Lemma 4.2.

    fx / (alpha pi/H cos(pi z/H)) = sin(theta) alone leaves theta or pi - theta (the arcsin
    ambiguity); fz / (-alpha k sin(pi z/H)) = cos(theta) resolves it, so theta_n = atan2 of the two
    and phi is the circular mean of theta_n - k x_n + omega t_n.
    """
    q = math.pi / H * np.asarray(z, float)
    ax = alpha * math.pi / H * np.cos(q)
    bz = -alpha * k * np.sin(q)
    ax = np.where(np.abs(ax) < 1e-300, 1e-300, ax)
    bz = np.where(np.abs(bz) < 1e-300, 1e-300, bz)
    theta = np.arctan2(np.asarray(fx) / ax, np.asarray(fz) / bz)
    psi = theta - k * np.asarray(x) + omega * np.asarray(t)
    return float(np.angle(np.mean(np.exp(1j * psi))))
