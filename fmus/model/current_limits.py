"""Where moving water defeats the strategy: the go/no-go lines of a current (currents.Current)
against the estimation (Lemma 4.2 + fit) and the rendezvous law (9)/(12) (docs/currents.md).

- Estimation: a drifter held at z is carried at U(z); it sees the wave at the Doppler-shifted
  frequency omega - k U(z), so its periods are longer or shorter by k U/omega = U/c.  The
  still-water estimator (mission.current_aware = false) refuses the estimate once the measured
  and predicted periods differ by more than its ``period_tol``: the line is
  max |U(z_i, t)| / c = period_tol at the two depths.  The current-aware estimator (the default
  with a [current]) fits the current with the wave and predicts the Doppler-shifted periods; it
  needs the phase to turn at each held depth, |omega - k U| > k a(z_i) (a the wave's horizontal
  speed there): |1 - U/c| > r(z_i) = k alpha (pi/H) |cos(pi z_i/H)| / omega for every U the
  current takes at z_i (docs/estimation.md, "Estimation in a current").
- In a stratified column (``structure``, modes.Structure) the cosine becomes the mode's: the
  wave's horizontal speed at z is alpha U_ref u(z) (u = W'/U_ref), the law parks the fleet where
  u = 0 and swings it by A / u'(z) in depth there; each line below reads these in place of
  pi/H, cos(pi z/H), mid-depth and pi/H.
- Law, barotropic part: it carries every drifter alike; the phase the fleet sees turns at
  |omega - k U|, and the wave's own speed k alpha (pi/H) A can hold it still once
  |1 - U/c| < k alpha (pi/H) A / omega (the fleet surfs the wave).
- Law, shear: the law swings a drifter's depth by (H/pi) A tanh(s) sin(theta); a shear S adds
  S (H/pi) d to fx, in phase with d instead of d sin(theta).  Its first-order mean is zero; at
  second order (the phase dwells where fx slows it) it adds (k/omega) <fx^2>, the same sign for
  every drifter: it pushes the fleet's far end away once R^2 (k alpha (pi/H) A / omega) is of
  order one, R = S H^2 / (alpha pi^2) the shear's velocity over the swing against the wave's
  (the line's constant, SHEAR_LINE, from simulation).
"""
from __future__ import annotations

import math

from .control import depth_from_d
from .estimation.lemma42 import as_structure

#: the shear's line in R sqrt(k alpha (pi/H) A / omega): the derivation gives the scaling, Fig. 2's
#: runs the constant (met at 0.47, barely at 0.62, not at 0.94; docs/currents.md)
SHEAR_LINE = 0.5
PERIOD_TOL = 0.05  #: the estimator's period_tol (estimation/estimator.py's default)
START_COS, DEPTH2_RATIO = 0.5, 0.5  #: the estimator's default depths (cos(pi z/H))


def estimation_depths(H, z1=None, z2=None) -> list[float]:
    """The depths the estimator may hold: the given ones, else its defaults on either side of
    mid-depth (a drifter picks the side it starts on)."""
    if z1 is not None and z2 is not None:
        return [z1, z2]
    ds = (START_COS, START_COS * DEPTH2_RATIO)
    return [float(depth_from_d(s * d, H)) for d in ds for s in (1.0, -1.0)]


def _bounds(current):
    """(barotropic speeds' lo, hi; largest shear-turning factor)."""
    tide = abs(current.m2_u) + abs(current.s2_u)
    return current.current_u - tide, current.current_u + tide, 1.0


def largest_speed_at(current, z) -> float:
    """max over t of |U(z, t)| (the tides' amplitudes add at worst)."""
    lo, hi, g = _bounds(current)
    p, _ = current.sheared_profile(z)
    return max(abs(lo - g * abs(p)), abs(hi + g * abs(p)), abs(lo + g * abs(p)),
               abs(hi - g * abs(p)))


def largest_shear(current) -> float:
    """max |du/dz| over the column and time [1/s]."""
    slopes = [abs(s) for s in current._slopes]
    return abs(current.shear) + (max(slopes) if slopes else 0.0)


def _closest_to(c, lo, hi):
    """min |1 - U/c| over U in [lo, hi] (0 if c is inside)."""
    return 0.0 if lo <= c <= hi else min(abs(1.0 - lo / c), abs(1.0 - hi / c))


def speeds_at(current, z) -> tuple[float, float]:
    """(lowest, highest) U(z, t) over t."""
    lo, hi, g = _bounds(current)
    p = abs(current.sheared_profile(z)[0]) * g
    return lo - p, hi + p


def _centre(structure, H):
    """(height, d'(z) there) where the law parks the fleet: d = 0, mid-depth for the cosine."""
    if structure is None:
        return -H / 2.0, math.pi / H
    z = structure.z_of(0.0)
    return z, structure.d(z)[1]


def verdict(current, alpha, k, omega, A, estimate=True, z1=None, z2=None,
            current_aware=True, structure=None) -> dict:
    """The three lines and whether the mission is on the go side of each; ``current_aware``:
    the estimator models the current (the default with a [current]) or not; ``structure``: a
    stratified column's mode (modes.Structure), None for uniform N."""
    H = current.H
    shape = as_structure(H if structure is None else structure)  # r(z) of a held drifter
    U_ref = math.pi / H if structure is None else structure.U_ref
    c = omega / k
    # the wave's share of the phase rate the law sees
    swing = k * alpha * U_ref * A / omega
    zs = estimation_depths(H, z1, z2)
    u_est = max(largest_speed_at(current, z) for z in zs)
    lo, hi, _ = _bounds(current)
    z_centre, slope = _centre(structure, H)
    p_mid = abs(current.sheared_profile(z_centre)[0])  # where the law parks the fleet
    u_mid = [lo - p_mid, hi + p_mid]
    closest = min(abs(1.0 - u / c) for u in u_mid) if not (u_mid[0] <= c <= u_mid[1]) else 0.0
    S = largest_shear(current)
    R = S / (alpha * U_ref * slope)  # uniform N: S H^2 / (alpha pi^2)
    # current-aware: the phase must turn at every held depth, |1 - U/c| > r(z_i)
    turning = [(_closest_to(c, *speeds_at(current, z)),
                abs(float(shape.ratio(alpha, k, omega, z)))) for z in zs]
    turns = all(closest > r for closest, r in turning)
    est = {"applies": bool(estimate), "current_aware": bool(current_aware), "depths_m": zs,
           "max_speed_m_s": u_est, "doppler": u_est / c}
    if current_aware:
        est.update(closest_to_c=min(t[0] for t in turning), band=max(t[1] for t in turning),
                   go=(not estimate) or turns)
    else:
        est.update(limit=PERIOD_TOL, max_speed_allowed_m_s=PERIOD_TOL * c,
                   go=(not estimate) or u_est / c < PERIOD_TOL)
    out = {
        "phase_speed_m_s": c,
        "estimation": est,
        "structure": "cosine" if structure is None else "mode",
        "surfing": {"speeds_at_mid_depth_m_s": u_mid, "centre_z_m": z_centre,
                    "closest_to_c": closest, "band": swing, "go": closest > swing},
        "shear": {"max_shear_1_s": S, "R": R, "line": SHEAR_LINE / math.sqrt(swing) if swing > 0
                  else math.inf, "go": R * math.sqrt(swing) < SHEAR_LINE},
    }
    out["go"] = all(out[key]["go"] for key in ("estimation", "surfing", "shear"))
    out["max_shear_allowed_1_s"] = alpha * U_ref * slope * out["shear"]["line"] \
        if swing > 0 else math.inf
    return out
