"""The vehicle models and the rendezvous law against formulas written here.

Each vehicle's exact step is checked against a fine RK4 integration of its own ODE (written in
this file), the engine against its first-order response, and each variant of the one Law
(paper, relative, switching) against the law's definition evaluated independently: dw/dt by a
complex-step derivative of w along the drifters' motion, the depth law (12) written out.
"""
from __future__ import annotations

import cmath
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fmus.model import control, mode_law, stratification, vehicle

H = 100.0
C_LIN, C_QUAD = 4.0, 40.0
#: dv/dt of each model given the water's fx (None: the first-order model dx/dt = fx)
DV_DT = {"lagrangian": None, "drag": lambda v, fx: -C_LIN * (v - fx),
         "quadratic": lambda v, fx: -C_QUAD * (v - fx) * abs(v - fx)}
VEHICLES = {"lagrangian": vehicle.Lagrangian(), "drag": vehicle.LinearDrag(C_LIN),
            "quadratic": vehicle.QuadraticDrag(C_QUAD)}


def rk4(name, x, z, v, fx, fz, rx, rz, u, dt, n=4000):
    """(x, z, v) after dt in the water fx + rx s, fz + rz s (s from 0), by RK4 with n steps."""
    def rhs(s, q):
        wx, wz = fx + rx * s, fz + rz * s
        if DV_DT[name] is None:
            return np.array([wx, wz + u, rx])  # the speed is the water's
        return np.array([q[2], wz + u, DV_DT[name](q[2], wx)])
    q, h = np.array([x, z, v if DV_DT[name] is not None else fx], float), dt / n
    for i in range(n):
        s = i * h
        k1 = rhs(s, q)
        k2 = rhs(s + h / 2, q + h / 2 * k1)
        k3 = rhs(s + h / 2, q + h / 2 * k2)
        k4 = rhs(s + h, q + h * k3)
        q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return q


CASES = [  # x, z, v, fx, fz, rx, rz, u, dt: inside the column over the step
    (3.0, -40.0, 0.2, -0.1, 0.05, 0.01, -0.002, 0.3, 0.7),
    (-50.0, -70.0, -0.3, 0.25, -0.1, -0.004, 0.003, -0.2, 2.0),
    (10.0, -20.0, 0.0, 0.3, 0.0, 0.0, 0.0, 1.0, 0.1),
]


@pytest.mark.parametrize("name", VEHICLES)
@pytest.mark.parametrize("case", CASES)
def test_each_vehicle_steps_its_ode_exactly(name, case):
    x, z, v, fx, fz, rx, rz, u, dt = case
    if name == "quadratic":  # its closed form holds the water (the block reads no gradient)
        rx = rz = 0.0
    got = VEHICLES[name].step(x, z, v, fx, fz, u, dt, H, rx, rz)
    want = rk4(name, x, z, v, fx, fz, rx, rz, u, dt)
    assert np.allclose(got, want, rtol=0.0, atol=1e-10), (got, want)


@pytest.mark.parametrize("name", VEHICLES)
def test_each_vehicle_holds_the_depth_in_the_water_column(name):
    veh = VEHICLES[name]
    assert veh.step(0.0, -1.0, 0.0, 0.1, 0.2, 5.0, 1.0, H)[1] == 0.0
    assert veh.step(0.0, -99.0, 0.0, 0.1, -0.2, -5.0, 1.0, H)[1] == -H


@pytest.mark.parametrize("name", VEHICLES)
def test_the_estimator_recovers_the_water_from_speed_and_acceleration(name):
    veh = VEHICLES[name]
    for v_state, fx in ((0.2, -0.1), (-0.3, 0.25), (0.1, 0.1)):
        v = veh.velocity(v_state, fx)
        assert v == (fx if DV_DT[name] is None else v_state)
        a = veh.acceleration(v_state, fx)
        if DV_DT[name] is not None:
            assert a == pytest.approx(DV_DT[name](v_state, fx), rel=1e-15, abs=0.0)
        assert veh.water_velocity(v, a) == pytest.approx(fx, rel=1e-14, abs=1e-16)


@pytest.mark.parametrize("u_max, tau", [(0.3, 0.0), (0.3, 5.0), (vehicle.NO_LIMIT, 2.0)])
def test_the_engine_is_its_first_order_response_and_never_beyond_its_limit(u_max, tau):
    engine = vehicle.Engine(u_max, tau)
    rng = np.random.default_rng(5)
    for _ in range(50):
        u0 = float(rng.uniform(-0.3, 0.3))
        u, dt = float(rng.normal(0, 2)), float(rng.uniform(0.05, 3.0))
        end, mean = engine.step(u0, u, dt)
        uc = u if u_max <= 0 else min(max(u, -u_max), u_max)
        if tau <= 0:
            assert end == mean == uc
            continue
        n = 2000  # the response and its mean by RK4 of du/ds = (uc - u)/tau, integral alongside
        q, h = np.array([u0, 0.0]), dt / n
        f = lambda q: np.array([(uc - q[0]) / tau, q[0]])  # noqa: E731
        for _ in range(n):
            k1 = f(q)
            k2 = f(q + h / 2 * k1)
            k3 = f(q + h / 2 * k2)
            k4 = f(q + h * k3)
            q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        assert end == pytest.approx(q[0], abs=1e-12) and mean == pytest.approx(q[1] / dt, abs=1e-12)
        if u_max > 0:
            assert abs(end) <= u_max and abs(mean) <= u_max


def test_the_registry_decodes_each_model_once():
    assert isinstance(vehicle.from_code(vehicle.LAGRANGIAN), vehicle.Lagrangian)
    drag = vehicle.by_name("drag", 2.5)
    assert isinstance(drag, vehicle.LinearDrag) and drag.c == 2.5
    quad = vehicle.from_block("quadratic_drifter", {"cq_over_m": 7.0})
    assert isinstance(quad, vehicle.QuadraticDrag) and quad.cq == 7.0
    assert vehicle.from_block("drifter", {"model": vehicle.DRAG, "cd_over_m": 3.0}).c == 3.0
    with pytest.raises(ValueError):
        vehicle.from_code(7)
    with pytest.raises(ValueError, match="cd_over_m > 0"):
        vehicle.LinearDrag(0.0).validate()


# --- the law --------------------------------------------------------------------------------

A, C, M = 0.3, 0.2, 10.0
finite = st.floats(-2.0, 2.0, allow_nan=False)


def agreement_y(name, c, x, v):
    """y of laws (9) / (14) as a function of the state: x, or c x + v."""
    return x if name == "lagrangian" else c * x + v


def depth_law(z, fz, w, w_dot):
    """u of (12) after cancelling fz, written out: sat(H (dw/dt - C sgn(d - w)) /
    (pi max(sqrt(1 - d^2), 1e-12)), M) - fz."""
    d = math.cos(math.pi * z / H)
    root = max(math.sqrt(max(1.0 - d * d, 0.0)), 1e-12)
    raw = H * (w_dot - C * float(np.sign(d - w))) / (math.pi * root)
    return -fz + min(max(raw, -M), M), d - w


def complex_step(f, h=1e-30):
    """(f(0), df/dtau(0)) of a real-analytic f by the complex step (exact to rounding)."""
    val = f(1j * h)
    return f(0.0).real, val.imag / h


@settings(max_examples=150, deadline=None)
@given(name=st.sampled_from(["lagrangian", "drag"]), t=st.floats(0, 2000),
       x=st.floats(-100, 100), z=st.floats(-99.9, -0.1), v=finite, a=finite, fz=finite,
       xl=st.floats(-100, 100), vl=finite, al=finite, xr=st.floats(-100, 100), vr=finite,
       ar=finite, hl=st.sampled_from([0.0, 1.0]), hr=st.sampled_from([0.0, 1.0]))
def test_the_paper_law_is_laws_9_14_and_12(name, t, x, z, v, a, fz, xl, vl, al, xr, vr, ar,
                                           hl, hr):
    c, (alpha, k, omega, phi) = C_LIN, (10.0, 0.12, 0.12, 0.4)
    law = control.Law(vehicle.by_name(name, c), A, C, M, H)
    u, w, e = law.paper(t, (alpha, k, omega, phi), x, z, v, a, fz, xl, vl, al, xr, vr, ar, hl, hr)

    def w_of(tau):  # every drifter moving on (x + v tau + a tau^2/2, v + a tau)
        y = [agreement_y(name, c, p + q * tau + r * tau * tau / 2, q + r * tau)
             for p, q, r in ((x, v, a), (xl, vl, al), (xr, vr, ar))]
        s = hl * (y[0] - y[1]) + hr * (y[0] - y[2])
        return -A * cmath.tanh(s) * cmath.sin(k * (x + v * tau) - omega * (t + tau) + phi)

    w_want, w_dot = complex_step(w_of)
    assert w == pytest.approx(w_want, rel=1e-12, abs=1e-15)
    d = math.cos(math.pi * z / H)
    assume(abs(d - w) > 1e-9)  # sgn(e) is discontinuous at e = 0
    u_want, e_want = depth_law(z, fz, w_want, w_dot)
    assert e == pytest.approx(e_want, rel=1e-12, abs=1e-14)
    assert u == pytest.approx(u_want, rel=1e-9, abs=1e-9)


class _CalledAgreement(vehicle.Lagrangian):
    """The first-order model with its agreement called like any other vehicle's (y = x): the
    Law's general path, which ``Law.disagreement`` skips for the Lagrangian model."""

    def agreement(self, x, v, a):
        return super().agreement(x, v, a)


def _law(kind, veh):
    if kind == "paper":
        return control.Law(veh, A, C, M, H)
    profile = stratification.Profile([-H, -40.0, 0.0], [1e-5, 4e-4, 1e-5], H)  # a pycnocline
    law = mode_law.ModeLaw(veh, A, C, M, H, profile)
    law.adopt((10.0, 0.05, 0.0, 0.0))
    return law


@pytest.mark.parametrize("kind", ["paper", "mode"])
@pytest.mark.parametrize("name", ["lagrangian", "drag"])
@pytest.mark.parametrize("scalar", [float, np.float64])
def test_the_paper_law_is_its_parts_to_the_last_bit(kind, name, scalar):
    """``paper`` writes ``virtual`` out, and ``disagreement`` reads law (9)'s positions without
    calling the vehicle: the same numbers as the law composed of its parts (``depth`` then
    ``track``, the law's own: a mode's law has others), with the vehicle's agreement called,
    bit for bit, on 2000 random states (also on numpy scalars, as the monolithic reference
    passes them)."""
    law = _law(kind, vehicle.by_name(name, C_LIN))
    called = _law(kind, _CalledAgreement() if name == "lagrangian" else
                  vehicle.by_name(name, C_LIN))
    assert law._positions == (name == "lagrangian") and not called._positions
    rng = np.random.default_rng(5)
    for _ in range(2000):
        wave = (10.0, *rng.uniform(0.01, 0.3, 2), rng.uniform(-3.0, 3.0))
        t, z = rng.uniform(0.0, 2000.0), rng.uniform(-99.9, -0.1)
        x, xl, xr = (scalar(q) for q in rng.uniform(-100.0, 100.0, 3))
        v, a, fz, vl, al, vr, ar = (scalar(q) for q in rng.normal(0.0, 0.5, 7))
        hl, hr = (float(q) for q in rng.integers(0, 2, 2))
        got = law.paper(t, wave, x, z, v, a, fz, xl, vl, al, xr, vr, ar, hl, hr)
        s, s_dot = called.disagreement(x, v, a, xl, vl, al, xr, vr, ar, hl, hr)
        assert (s, s_dot) == law.disagreement(x, v, a, xl, vl, al, xr, vr, ar, hl, hr)
        _, k, omega, phi = wave
        theta = k * x - omega * t + phi
        w, w_dot = called.virtual(s, s_dot, math.sin(theta), math.cos(theta), k * v - omega)
        want = called.track(called.depth(z), fz, w, w_dot)
        # both sides in this process call the same functions (the law's depth and track, math's
        # sin, cos, tanh) and the same IEEE +, -, *, / in the same order: equal bits on any CPU
        assert [float(q).hex() for q in got] == [float(q).hex() for q in want]


@settings(max_examples=150, deadline=None)
@given(name=st.sampled_from(["lagrangian", "drag"]), z=st.floats(-99.9, -0.1), fz=finite,
       theta=st.floats(-4, 4), R=st.floats(-50, 50), R_dot=finite, R_ddot=finite)
def test_the_relative_law_is_the_paper_law_on_ranges_and_the_read_phase(name, z, fz, theta, R,
                                                                         R_dot, R_ddot):
    c, (alpha, k, omega) = C_LIN, (10.0, 0.12, 0.12)
    law = control.Law(vehicle.by_name(name, c), A, C, M, H)
    st_, ct = math.sin(theta), math.cos(theta)
    u, w, e = law.relative((alpha, k, omega), z, fz, st_, ct, R, R_dot, R_ddot)
    d = math.cos(math.pi * z / H)
    theta_dot = k * alpha * math.pi / H * d * st_ - omega  # dtheta/dt = k v - omega, v = U d sin

    def w_of(tau):  # (L x)_i = -R: s = -(y of the ranges)
        Rt, Rt_dot = R + R_dot * tau + R_ddot * tau * tau / 2, R_dot + R_ddot * tau
        s = -agreement_y(name, c, Rt, Rt_dot)
        return -A * cmath.tanh(s) * cmath.sin(theta + theta_dot * tau)

    w_want, w_dot = complex_step(w_of)
    assert w == pytest.approx(w_want, rel=1e-12, abs=1e-15)
    assume(abs(d - w) > 1e-9)
    u_want, e_want = depth_law(z, fz, w_want, w_dot)
    assert e == pytest.approx(e_want, rel=1e-12, abs=1e-14)
    assert u == pytest.approx(u_want, rel=1e-9, abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(name=st.sampled_from(["lagrangian", "drag"]), layer=st.sampled_from([-1.0, 1.0]),
       z=st.floats(-99.9, -0.1), fz=finite, R=st.floats(-50, 50), R_dot=finite)
def test_the_switching_law_tracks_its_layer(name, layer, z, fz, R, R_dot):
    law = control.Law(vehicle.by_name(name, C_LIN), A, C, M, H)
    u, w, e = law.switching(layer, z, fz, R, R_dot)
    s = -agreement_y(name, C_LIN, R, R_dot)
    assert w == pytest.approx(layer * A * abs(math.tanh(s)), rel=1e-14, abs=0.0)
    d = math.cos(math.pi * z / H)
    assume(abs(d - w) > 1e-9)
    u_want, e_want = depth_law(z, fz, w, 0.0)
    assert (u, e) == pytest.approx((u_want, e_want), rel=1e-12, abs=1e-12)
