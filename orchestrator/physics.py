"""The paper's equations as pure functions, in the project's depth convention.

Convention (docs/math.md): x along wave propagation, z is height, surface z = 0, bottom z = -H,
d = cos(pi z / H) (d = 1 at the surface, 0 at mid-depth, -1 at the bottom).

This is the one place the physics lives.  The FMUs bundle a copy of this file (as the module
``drifters_physics``), the master's reference model imports it directly.  It depends on the standard
library and numpy only, and every function takes Python floats (fast path, ``math``) or numpy arrays
(vectorised path, used by the reference) alike -- except the ``*_scalar`` functions at the end:
float-only copies, bit-for-bit equal, of those the FMUs call at every step.
"""
from __future__ import annotations

import math

import numpy as np

LAGRANGIAN = 0  #: first-order model (3): the drifter moves with the water
DRAG = 1  #: second-order model (2): linear (Stokes) drag accelerates the drifter
MODELS = {"lagrangian": LAGRANGIAN, "drag": DRAG}

_TINY = 1e-12  # floor for sqrt(1 - d^2) at the surface and the bottom, where (12) divides by zero


class _Scalar:
    sin, cos, tanh, sqrt, exp, log = math.sin, math.cos, math.tanh, math.sqrt, math.exp, math.log

    @staticmethod
    def clip(x, lo, hi):
        return lo if x < lo else hi if x > hi else x

    @staticmethod
    def maximum(x, lo):
        return lo if x < lo else x


class _Array:
    sin, cos, tanh, sqrt, exp, log = np.sin, np.cos, np.tanh, np.sqrt, np.exp, np.log
    clip, maximum = staticmethod(np.clip), staticmethod(np.maximum)


def _ns(*values):
    """math for plain floats, numpy as soon as one argument is an array."""
    for v in values:
        if isinstance(v, np.ndarray):
            return _Array
    return _Scalar


# --- sign and saturation (Section II, ERRATA 1) -------------------------------------------------

def sgn(x):
    """sgn(x) = 1, -1, 0 for x > 0, x < 0, x = 0 (the paper's sign function, sgn(0) = 0)."""
    return (x > 0) * 1.0 - (x < 0) * 1.0


def sat(x, M):
    """sat(x, M) = M if x > M, -M if x < -M, else x (ERRATA 1 fixes the printed x < M)."""
    return _ns(x).clip(x, -M, M)


# --- the internal wave (1) ----------------------------------------------------------------------

def wave_phase(x, t, k, omega, phi):
    """theta = k x - omega t + phi [rad]."""
    return k * x - omega * t + phi


def flow(x, z, t, H, alpha, k, omega, phi):
    """Water velocity (fx, fz) [m/s] of the mode-1 internal wave (1) at (x, z, t).

    fx = alpha pi/H cos(pi z/H) sin(theta), fz = -alpha k sin(pi z/H) cos(theta).  It derives from
    the stream function psi = alpha sin(pi z/H) sin(theta) (fx = dpsi/dz, fz = -dpsi/dx), so it is
    divergence free, and fz = 0 at the surface (z = 0) and at the bottom (z = -H).
    """
    m = _ns(x, z, t)
    th = k * x - omega * t + phi
    q = math.pi / H * z
    return (alpha * math.pi / H * m.cos(q) * m.sin(th),
            -alpha * k * m.sin(q) * m.cos(th))


GRADIENT = ("dfx_dx", "dfx_dz", "dfx_dt", "dfz_dx", "dfz_dz", "dfz_dt")  #: flow_gradient's order


def flow_gradient(x, z, t, H, alpha, k, omega, phi):
    """Partial derivatives of flow (1) at (x, z, t), in the order of ``GRADIENT`` [1/s, m/s^2].

    With theta = k x - omega t + phi, q = pi z/H, p = pi/H: dfx/dx = alpha p k cos q cos theta,
    dfx/dz = -alpha p^2 sin q sin theta, dfx/dt = -alpha p omega cos q cos theta, dfz/dx =
    alpha k^2 sin q sin theta, dfz/dz = -alpha k p cos q cos theta (= -dfx/dx: divergence free),
    dfz/dt = -alpha k omega sin q sin theta.
    """
    m = _ns(x, z, t)
    th = k * x - omega * t + phi
    p = math.pi / H
    q = p * z
    cq, sq, ct, st = m.cos(q), m.sin(q), m.cos(th), m.sin(th)
    return (alpha * p * k * cq * ct, -alpha * p * p * sq * st, -alpha * p * omega * cq * ct,
            alpha * k * k * sq * st, -alpha * k * p * cq * ct, -alpha * k * omega * sq * st)


def transformed_depth(z, H):
    """d = cos(pi z / H): 1 at the surface, 0 at mid-depth, -1 at the bottom."""
    return _ns(z).cos(math.pi * z / H)


def depth_from_d(d, H):
    """Inverse of transformed_depth on z in [-H, 0]: z = -(H/pi) arccos(d)."""
    return -H / math.pi * np.arccos(np.clip(d, -1.0, 1.0))


# --- drifter dynamics (2), (3) over one step, the water velocity held or extrapolated -----------

def drifter_step(model, x, z, v, fx, fz, u, dt, H, cd_over_m, rx=0.0, rz=0.0):
    """State (x, z, v) after dt, the water velocity extrapolated linearly, integrated exactly.

    Over the step the drifter sees fx + rx tau and fz + rz tau (rx, rz: the flow's rates of change
    along its path, ``path_rates``; 0 is the zero-order hold, first order in dt; with the rates the
    coupling is second order) and holds u.  Lagrangian (3): dx/dt = fx.  Drag (2):
    dv/dt = -cd_over_m (v - fx), dx/dt = v, so with q = v - fx + rx/c,
    v(dt) = fx + rx dt - rx/c + q e^(-c dt) and x gains fx dt + rx dt^2/2 - rx dt/c + q (1 - e^(-c dt))/c.
    Both: dz/dt = fz + u, and z is held in the water column [-H, 0].
    """
    m = _ns(x, z, v)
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


# --- rendezvous laws (9), (14) and the depth law (12) -------------------------------------------

def line_laplacian(own, left, right, has_left, has_right):
    """(L y)_i on the line graph: the sum over existing neighbours j of (y_i - y_j)."""
    return has_left * (own - left) + has_right * (own - right)


def agreement_signal(model, cd_over_m, x, v, a, xl, vl, al, xr, vr, ar, has_left, has_right):
    """(s, ds/dt): the quantity the virtual law drives to agreement, and its total derivative.

    Lagrangian (9): s = (L x)_i, ds/dt = (L v)_i.  Drag (14): s = (L (c x + v))_i,
    ds/dt = (L (c v + a))_i with c = cd_over_m.  Built from measured signals only.
    """
    if model == DRAG:
        c = cd_over_m
        s = line_laplacian(c * x + v, c * xl + vl, c * xr + vr, has_left, has_right)
        s_dot = line_laplacian(c * v + a, c * vl + al, c * vr + ar, has_left, has_right)
    else:
        s = line_laplacian(x, xl, xr, has_left, has_right)
        s_dot = line_laplacian(v, vl, vr, has_left, has_right)
    return s, s_dot


def virtual_law(A, s, s_dot, theta, theta_dot):
    """(w, dw/dt) of w = -A tanh(s) sin(theta), laws (9) and (14) alike.

    dw/dt = -A (sech^2(s) ds/dt sin(theta) + tanh(s) cos(theta) dtheta/dt), the exact total
    derivative given ds/dt and dtheta/dt = k v - omega (no finite differences).
    """
    m = _ns(s, theta)
    ts, st, ct = m.tanh(s), m.sin(theta), m.cos(theta)
    w = -A * ts * st
    w_dot = -A * ((1.0 - ts * ts) * s_dot * st + ts * ct * theta_dot)
    return w, w_dot


def depth_law(d, w, w_dot, C, M, H):
    """Depth-rate command (12) for our convention, saturated at M [m/s].

    With dd/dt = (pi/H) sqrt(1 - d^2) dz/dt (ERRATA 2), dz/dt = H (dw/dt - C sgn(d - w)) /
    (pi sqrt(1 - d^2)) gives de/dt = -C sgn(e) for e = d - w while unsaturated.
    """
    m = _ns(d, w)
    root = m.maximum(m.sqrt(m.maximum(1.0 - d * d, 0.0)), _TINY)
    return sat(H / (math.pi * root) * (w_dot - C * sgn(d - w)), M)


def controller_outputs(model, A, C, M, H, alpha, k, omega, phi, cd_over_m, t,
                       x, z, v, a, fz, xl, vl, al, xr, vr, ar, has_left, has_right):
    """(u, w, e): the full rendezvous controller of one drifter at time t.

    u = -fz + sat(...) cancels the wave's vertical velocity and adds the depth law (12) that makes
    d track the virtual law w ((9) or (14)); e = d - w is the tracking error.
    """
    s, s_dot = agreement_signal(model, cd_over_m, x, v, a, xl, vl, al, xr, vr, ar,
                                has_left, has_right)
    w, w_dot = virtual_law(A, s, s_dot, wave_phase(x, t, k, omega, phi), k * v - omega)
    d = transformed_depth(z, H)
    return -fz + depth_law(d, w, w_dot, C, M, H), w, d - w


# --- float-only fast paths, run inside the FMUs at every refresh and step -------------------------
# Each is its generic function above with the calls inlined and ``math`` bound once: the same
# operations in the same order on Python floats, so the results are bit-for-bit identical
# (tests/test_physics.py checks that on random and edge-case inputs).  The generic functions stay
# the definition; change both together.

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
    z_new = lo if z_new < lo else 0.0 if z_new > 0.0 else z_new  # _Scalar.clip(z, -H, 0)
    return x_new, z_new, v_new


def controller_outputs_scalar(model, A, C, M, H, alpha, k, omega, phi, cd_over_m, t,
                              x, z, v, a, fz, xl, vl, al, xr, vr, ar, has_left, has_right,
                              _sin=math.sin, _cos=math.cos, _tanh=math.tanh, _sqrt=math.sqrt,
                              _pi=math.pi):
    """controller_outputs() for floats (has_left/has_right as 0.0 / 1.0)."""
    if model == DRAG:  # agreement_signal, law (14)
        c = cd_over_m
        own, left, right = c * x + v, c * xl + vl, c * xr + vr
        s = has_left * (own - left) + has_right * (own - right)
        own, left, right = c * v + a, c * vl + al, c * vr + ar
        s_dot = has_left * (own - left) + has_right * (own - right)
    else:  # law (9)
        s = has_left * (x - xl) + has_right * (x - xr)
        s_dot = has_left * (v - vl) + has_right * (v - vr)
    theta = k * x - omega * t + phi  # wave_phase
    theta_dot = k * v - omega
    ts, st, ct = _tanh(s), _sin(theta), _cos(theta)  # virtual_law
    w = -A * ts * st
    w_dot = -A * ((1.0 - ts * ts) * s_dot * st + ts * ct * theta_dot)
    d = _cos(_pi * z / H)  # transformed_depth
    r = 1.0 - d * d  # depth_law: maximum(sqrt(maximum(1 - d^2, 0)), _TINY)
    root = _sqrt(0.0 if r < 0.0 else r)
    if root < _TINY:
        root = _TINY
    e = d - w
    sign = (e > 0) * 1.0 - (e < 0) * 1.0  # sgn
    raw = H / (_pi * root) * (w_dot - C * sign)
    lo = -M
    raw = lo if raw < lo else M if raw > M else raw  # sat
    return -fz + raw, w, d - w


# --- gain conditions of Theorems 5.4 and 6.4 ----------------------------------------------------

def derivative_bound(model, A, alpha, k, omega, H, cd_over_m=0.0):
    """h(A): the bound on |dw/dt| the theorems use.

    Theorem 5.4: (4 + k) (alpha pi/H) A^2 + omega A; Theorem 6.4: (alpha pi/H) A^2 (4 c + k) + omega A.
    """
    rate = 4.0 * cd_over_m + k if model == DRAG else 4.0 + k
    return rate * alpha * math.pi / H * A * A + omega * A


def required_M(model, A, epsilon, alpha, k, omega, H, cd_over_m=0.0):
    """Left side of the theorems' M condition: H h(A) (1+eps) / (pi (1 - (1+eps)^2 A^2)); inf if A >= 1/(1+eps)."""
    g = 1.0 - (1.0 + epsilon) ** 2 * A * A
    if g <= 0.0:
        return math.inf
    return H * derivative_bound(model, A, alpha, k, omega, H, cd_over_m) * (1.0 + epsilon) / (math.pi * g)


def gain_limits(model, M, epsilon, A, alpha, k, omega, H, cd_over_m=0.0):
    """(A_max, C_min): the largest A whose M condition holds, the smallest C for the given A."""
    lo, hi = 0.0, 1.0 / (1.0 + epsilon)
    for _ in range(200):  # required_M increases with A on [0, 1/(1+eps)): bisection
        mid = 0.5 * (lo + hi)
        if required_M(model, mid, epsilon, alpha, k, omega, H, cd_over_m) <= M:
            lo = mid
        else:
            hi = mid
    C_min = derivative_bound(model, A, alpha, k, omega, H, cd_over_m) * (1.0 + epsilon)
    return lo, C_min


# --- other blocks that meet the contract (not in the paper's analysis) ---------------------------

def flow_two_layer(x, z, t, H, a, z_u, k, omega, phi):
    """Water velocity (fx, fz) [m/s] of the linear two-layer interfacial wave behind (4).

    Upper layer (thickness z_u, -z_u < z <= 0) moves uniformly at (a omega/(z_u k)) sin(theta), the
    lower one (thickness H - z_u) at -(a omega/((H - z_u) k)) sin(theta), so the column carries no
    net flux; the interface sits at -z_u - a sin(theta).  fz is linear in depth in each layer, 0 at
    the surface and the bottom, a omega cos(theta) at the interface (continuity holds in each layer).
    """
    m = _ns(x, z, t)
    th = k * x - omega * t + phi
    s, c = m.sin(th), m.cos(th)
    z_l = H - z_u
    upper = z > -z_u
    fx_up, fz_up = a * omega / (z_u * k) * s, -z / z_u * a * omega * c
    fx_lo, fz_lo = -a * omega / (z_l * k) * s, (z + H) / z_l * a * omega * c
    if m is _Array:
        return np.where(upper, fx_up, fx_lo), np.where(upper, fz_up, fz_lo)
    return (fx_up, fz_up) if upper else (fx_lo, fz_lo)


def flow_gradient_two_layer(x, z, t, H, a, z_u, k, omega, phi):
    """flow_two_layer's partial derivatives, in the order of ``GRADIENT`` (each layer's own:
    fx jumps at the interface, which no linearisation bridges)."""
    m = _ns(x, z, t)
    th = k * x - omega * t + phi
    s, c = m.sin(th), m.cos(th)
    z_l = H - z_u
    upper = z > -z_u
    au, al = a * omega / z_u, a * omega / z_l
    up = (au * c, 0.0 * s, -au * omega / k * c, z / z_u * a * omega * k * s, -au * c,
          -z / z_u * a * omega * omega * s)
    lo = (-al * c, 0.0 * s, al * omega / k * c, -(z + H) / z_l * a * omega * k * s, al * c,
          (z + H) / z_l * a * omega * omega * s)
    if m is _Array:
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


def quadratic_drag_step(x, z, v, fx, fz, u, dt, H, cq_over_m):
    """State after dt of dv/dt = -c (v - fx)|v - fx| (quadratic drag), inputs held, exactly.

    With r = v - fx: r(t) = r0 / (1 + c |r0| t), and x gains fx t + sgn(r0) ln(1 + c |r0| t) / c.
    """
    m = _ns(x, z, v)
    r0 = v - fx
    grow = 1.0 + cq_over_m * abs(r0) * dt
    x_new = x + fx * dt + sgn(r0) * m.log(grow) / cq_over_m
    v_new = fx + r0 / grow
    return x_new, m.clip(z + (fz + u) * dt, -H, 0.0), v_new


def quadratic_drag_acceleration(v, fx, cq_over_m):
    """dv/dt = -c (v - fx)|v - fx| [m/s^2]."""
    return -cq_over_m * (v - fx) * abs(v - fx)
