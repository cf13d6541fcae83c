"""The vehicle: drifter dynamics (2), (3) and quadratic drag over one step, the water velocity
held or extrapolated along the path; depth held in the water column [-H, 0].
"""
from __future__ import annotations

import math

from .numerics import math_for, sgn


LAGRANGIAN = 0  #: first-order model (3): the drifter moves with the water


DRAG = 1  #: second-order model (2): linear (Stokes) drag accelerates the drifter


MODELS = {"lagrangian": LAGRANGIAN, "drag": DRAG}


def drifter_step(model, x, z, v, fx, fz, u, dt, H, cd_over_m, rx=0.0, rz=0.0):
    """State (x, z, v) after dt, the water velocity extrapolated linearly, integrated exactly.

    Over the step the drifter sees fx + rx tau and fz + rz tau (rx, rz: the flow's rates of change
    along its path, ``path_rates``; 0 is the zero-order hold, first order in dt; with the rates the
    coupling is second order) and holds u.  Lagrangian (3): dx/dt = fx.  Drag (2):
    dv/dt = -cd_over_m (v - fx), dx/dt = v, so with q = v - fx + rx/c,
    v(dt) = fx + rx dt - rx/c + q e^(-c dt) and x gains fx dt + rx dt^2/2 - rx dt/c + q (1 - e^(-c dt))/c.
    Both: dz/dt = fz + u, and z is held in the water column [-H, 0].
    """
    m = math_for(x, z, v)
    half = 0.5 * dt * dt
    if model == DRAG:
        decay = m.exp(-cd_over_m * dt)
        lag = rx / cd_over_m
        q = v - fx + lag
        x_new = x + fx * dt + rx * half - lag * dt + q * (1.0 - decay) / cd_over_m
        v_new = fx + rx * dt - lag + q * decay
    else:
        x_new = x + fx * dt + rx * half
        v_new = fx + rx * dt
    z_new = m.clip(z + (fz + u) * dt + rz * half, -H, 0.0)
    return x_new, z_new, v_new


def drifter_step_scalar(model, x, z, v, fx, fz, u, dt, H, cd_over_m, rx=0.0, rz=0.0,
                        _exp=math.exp):
    """drifter_step() for floats."""
    half = 0.5 * dt * dt
    if model == DRAG:
        decay = _exp(-cd_over_m * dt)
        lag = rx / cd_over_m
        q = v - fx + lag
        x_new = x + fx * dt + rx * half - lag * dt + q * (1.0 - decay) / cd_over_m
        v_new = fx + rx * dt - lag + q * decay
    else:
        x_new = x + fx * dt + rx * half
        v_new = fx + rx * dt
    z_new = z + (fz + u) * dt + rz * half
    lo = -H
    z_new = lo if z_new < lo else 0.0 if z_new > 0.0 else z_new  # ScalarMath.clip(z, -H, 0)
    return x_new, z_new, v_new


def path_rates(gradient, vx, vz):
    """(rx, rz): d/dt of (fx, fz) along a path moving at (vx, vz) [m/s^2], from the flow's
    partial derivatives ``gradient`` = (dfx/dx, dfx/dz, dfx/dt, dfz/dx, dfz/dz, dfz/dt)."""
    gxx, gxz, gxt, gzx, gzz, gzt = gradient
    return gxt + vx * gxx + vz * gxz, gzt + vx * gzx + vz * gzz


def drifter_velocity(model, v_state, fx):
    """Horizontal velocity [m/s]: the water's for the Lagrangian model, the state for drag."""
    return v_state if model == DRAG else fx


def drag_acceleration(v, fx, cd_over_m):
    """dv/dt = -cd_over_m (v - fx) [m/s^2] of the drag model (2b)."""
    return -cd_over_m * (v - fx)


def water_velocity_from_drag(v, a, cd_over_m):
    """Invert (2b): the water velocity fx = v + a / cd_over_m seen by a drag drifter [m/s]."""
    return v + a / cd_over_m


def quadratic_drag_step(x, z, v, fx, fz, u, dt, H, cq_over_m):
    """State after dt of dv/dt = -c (v - fx)|v - fx| (quadratic drag), inputs held, exactly.

    With r = v - fx: r(t) = r0 / (1 + c |r0| t), and x gains fx t + sgn(r0) ln(1 + c |r0| t) / c.
    """
    m = math_for(x, z, v)
    r0 = v - fx
    grow = 1.0 + cq_over_m * abs(r0) * dt
    x_new = x + fx * dt + sgn(r0) * m.log(grow) / cq_over_m
    v_new = fx + r0 / grow
    return x_new, m.clip(z + (fz + u) * dt, -H, 0.0), v_new


def quadratic_drag_acceleration(v, fx, cq_over_m):
    """dv/dt = -c (v - fx)|v - fx| [m/s^2]."""
    return -cq_over_m * (v - fx) * abs(v - fx)


# --- the buoyancy engine: largest speed and first-order response (docs/sea.md) ----------------

NO_LIMIT = 0.0  #: u_max encoding of "no speed limit" (an FMU parameter cannot be infinite)


def engine_command(u, u_max):
    """The vertical speed through the water the engine can be asked for: u clipped to
    [-u_max, u_max]; u_max <= 0 (``NO_LIMIT``) leaves u as it is."""
    if u_max <= 0.0:
        return u
    return math_for(u, u_max).clip(u, -u_max, u_max)


def engine_step(u_state, u, dt, u_max, tau, _exp=math.exp):
    """(speed at the end of the step, mean speed over it) [m/s] of an engine holding the command
    u over dt, exactly: du_w/dt = (u_c - u_w) / tau with u_c = engine_command(u, u_max), so
    u_w(s) = u_c + (u_state - u_c) e^(-s/tau) and its mean over dt is
    u_c + (u_state - u_c) tau (1 - e^(-dt/tau)) / dt.  tau <= 0: u_w = u_c at once.  Both stay
    within [-u_max, u_max] when u_state does (convex combinations).  Floats."""
    u_c = engine_command(u, u_max)
    if tau <= 0.0:
        return u_c, u_c
    decay = _exp(-dt / tau)
    gap = u_state - u_c
    return u_c + gap * decay, u_c + gap * tau * (1.0 - decay) / dt


def engine_rate(u_state, u, u_max, tau):
    """du_w/dt = (engine_command(u, u_max) - u_state) / tau [m/s^2] (tau > 0), for integrators."""
    return (engine_command(u, u_max) - u_state) / tau
