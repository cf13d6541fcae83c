"""The float paths the FMUs run are bit-for-bit the array paths; the coupling's order."""
import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from fmus.model import numerics, vehicle
from fmus.model.ocean import Mode1Wave

H, ALPHA, K, OMEGA = 100.0, 10.0, 2 * math.pi / 50, 2 * math.pi / 50


def same(a, b):
    """Equal as IEEE doubles, bit for bit (so -0.0 != 0.0 and nan == nan)."""
    return np.array(a, dtype=float).tobytes() == np.array(b, dtype=float).tobytes()


def test_math_for_picks_numpy_only_for_arrays():
    assert numerics.math_for(1.0, -2.0, 3.0) is numerics.ScalarMath
    assert numerics.math_for(np.float64(1.0), 2, 3.0) is numerics.ScalarMath
    for arrays in ((np.zeros(3), 1.0), (1.0, 2.0, np.array(0.5)), (np.float64(1.0), np.ones(2))):
        assert numerics.math_for(*arrays) is numerics.ArrayMath


@given(x=st.floats(), lo=st.floats(-1e6, 0.0), width=st.floats(0.0, 1e6))
def test_clip_gives_floats_what_the_namespaces_give(x, lo, width):
    """numerics.clip's float path is ScalarMath.clip bit for bit (a float out), its other
    inputs take math_for's namespace: the same values as np.clip."""
    hi = lo + width
    got = numerics.clip(x, lo, hi)
    assert type(got) is float and same(got, numerics.ScalarMath.clip(x, lo, hi))
    assert np.array_equal(got, np.clip(x, lo, hi), equal_nan=True)
    assert same(numerics.clip(np.float64(x), lo, hi), got)
    array = np.array([x, lo - 1.0, hi + 1.0, 0.5 * (lo + hi)])
    assert same(numerics.clip(array, lo, hi), np.clip(array, lo, hi))


VEHICLES = {"lagrangian": vehicle.Lagrangian(), "drag": vehicle.LinearDrag(4.0),
            "quadratic": vehicle.QuadraticDrag(40.0)}


@pytest.mark.parametrize("name", VEHICLES)
def test_a_vehicle_steps_floats_as_it_steps_arrays(name):
    """The FMUs step floats (math), the tests arrays (numpy): one code, equal but for the last
    ulps of exp/log (numpy's SIMD may round them differently: a few ulp, never more)."""
    veh = VEHICLES[name]
    rng = np.random.default_rng(11)
    cases = [(float(rng.uniform(-100, 100)), float(rng.uniform(-H, 0)), float(rng.normal(0, .3)),
              float(rng.normal(0, .3)), float(rng.normal(0, .3)), float(rng.normal(0, 20)),
              float(rng.uniform(0.01, 2)), float(rng.normal(0, .01)), float(rng.normal(0, .01)))
             for _ in range(500)]
    cases += [(0.0, 0.0, 0.0, 0.0, 0.0, 50.0, 1.0, 0.0, 0.0), (0.0, -H, 0.0, 0.0, 0.0, -50.0, 1.0, 0.0, 0.0),
              (0.0, -0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0), (0.0, -1.0, 0.0, 0.0, 0.0, 0.5, 1.0, 0.0, 3.0)]
    cols = [np.array(c) for c in zip(*cases)]
    x, z, v, fx, fz, u, dt, rx, rz = cols
    arrays = veh.step(x, z, v, fx, fz, u, dt, H, rx, rz)
    for i, (x, z, v, fx, fz, u, dt, rx, rz) in enumerate(cases):
        got = veh.step(x, z, v, fx, fz, u, dt, H, rx, rz)
        assert all(type(q) is float for q in got)
        # x, v are sums of terms of size ~|x| + |fx dt|, one of them through exp/log
        scale = 1e-15 * (abs(x) + abs(v) + abs(fx) + abs(rx) + 1.0) * (1.0 + dt * dt)
        assert np.allclose(got, [q[i] for q in arrays], rtol=0.0, atol=8 * scale)
        assert got[1] == arrays[1][i]  # z: no transcendental, the same arithmetic
        assert same(veh.acceleration(v, fx), veh.acceleration(np.array([v]), np.array([fx])))


#: dv/dt of each model given the water's fx (written here, not taken from the code)
DV_DT = {"lagrangian": None, "drag": lambda v, fx: -4.0 * (v - fx)}


def _true_step(name, params, x, z, v, t, u, dt, n=2000):
    """The drifter in the flow along its path (u held), by fine RK4: what the step approximates."""
    def rhs(tt, s):
        fx, fz = Mode1Wave(H, *params).flow(s[0], s[1], tt)
        if DV_DT[name] is None:  # (3): dx/dt = fx
            return np.array([fx, fz + u, 0.0])
        return np.array([s[2], fz + u, DV_DT[name](s[2], fx)])
    s, h = np.array([x, z, v]), dt / n
    for i in range(n):
        tt = t + i * h
        k1 = rhs(tt, s)
        k2 = rhs(tt + h / 2, s + h / 2 * k1)
        k3 = rhs(tt + h / 2, s + h / 2 * k2)
        k4 = rhs(tt + h, s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s[:2]


@pytest.mark.parametrize("name", DV_DT)
def test_the_flow_rates_make_the_step_second_order(name):
    """Local error O(dt^2) with the flow held, O(dt^3) with it extrapolated along the path."""
    veh = VEHICLES[name]
    params = (ALPHA, K, OMEGA, 0.7)
    x, z, v, t, u = 12.0, -30.0, 0.05, 40.0, 0.3
    errors = {False: [], True: []}
    for dt in (0.8, 0.4):
        exact = _true_step(name, params, x, z, v, t, u, dt)
        fx, fz = Mode1Wave(H, *params).flow(x, z, t)
        vx = fx if DV_DT[name] is None else v
        rates = vehicle.path_rates(Mode1Wave(H, *params).gradient(x, z, t), vx, fz + u)
        for extrapolated in (False, True):
            rx, rz = rates if extrapolated else (0.0, 0.0)
            got = veh.step(x, z, v, fx, fz, u, dt, H, rx, rz)
            errors[extrapolated].append(np.hypot(*(np.array(got[:2]) - exact)))
    held, extrapolated = (e[0] / e[1] for e in (errors[False], errors[True]))
    assert 3.0 < held < 5.0  # halving dt quarters the error: second-order local, first-order global
    assert extrapolated > 6.5  # an eighth: third-order local, second-order global
    assert errors[True][0] < errors[False][0] / 10
