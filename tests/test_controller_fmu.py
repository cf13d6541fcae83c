"""The controller FMU alone, through fmpy, against laws (9) and (12) in our depth convention."""
import math

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from fmu_harness import Harness

H, ALPHA, K, OMEGA, PHI = 100.0, 10.0, 2 * math.pi / 50, 2 * math.pi / 50, 0.4
GAINS = dict(A=0.3, C=0.2, M=10.0)
PARAMS = dict(model=0, H=H, alpha=ALPHA, k=K, omega=OMEGA, phi=PHI, estimate=False, surface=False,
              **GAINS)  # the rendezvous phase with the wave given


def law(t, x, z, v, fz, xl, vl, xr, vr, has_left=True, has_right=True):
    """(9) and (12) written out for z in [-H, 0]: dd/dt = +(pi/H) sqrt(1-d^2) dz/dt."""
    A, C, M = GAINS["A"], GAINS["C"], GAINS["M"]
    s = has_left * (x - xl) + has_right * (x - xr)
    s_dot = has_left * (v - vl) + has_right * (v - vr)
    th = K * x - OMEGA * t + PHI
    w = -A * math.tanh(s) * math.sin(th)
    w_dot = -A * ((1 - math.tanh(s) ** 2) * s_dot * math.sin(th)
                  + math.tanh(s) * math.cos(th) * (K * v - OMEGA))
    d = math.cos(math.pi * z / H)
    e = d - w
    raw = H / (math.pi * math.sqrt(1 - d * d)) * (w_dot - C * np.sign(e))
    return -fz + min(max(raw, -M), M), w, e


def test_validates(fmus):
    assert validate_fmu(str(fmus["controller"])) == []


def test_matches_laws_9_and_12_at_random_states(fmus):
    rng = np.random.default_rng(3)
    with Harness(fmus["controller"], **PARAMS, has_left=True, has_right=True) as h:
        for _ in range(200):
            h.step(float(rng.uniform(0.1, 5)))
            sig = dict(x=rng.uniform(0, 80), z=rng.uniform(-99, -1), v=rng.normal(0, 0.2),
                       fz=rng.normal(0, 0.5), x_left=rng.uniform(0, 80), v_left=rng.normal(0, 0.2),
                       x_right=rng.uniform(0, 80), v_right=rng.normal(0, 0.2))
            h.set(**sig)
            expected = law(h.t, sig["x"], sig["z"], sig["v"], sig["fz"], sig["x_left"],
                           sig["v_left"], sig["x_right"], sig["v_right"])
            assert h.get("u", "w", "e") == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_tracking_error_decays_at_rate_C_when_unsaturated(fmus):
    """Move the drifter and its neighbours as commanded for a short time: de/dt = -C sgn(e)."""
    dt = 1e-5
    with Harness(fmus["controller"], **PARAMS) as h:
        h.step(3.0)
        s = dict(x=30.0, z=-47.0, v=0.05, fz=0.02, x_left=28.0, v_left=0.01, x_right=31.5,
                 v_right=-0.03)
        h.set(**s)
        u, _, e0 = h.get("u", "w", "e")
        assert abs(u + s["fz"]) < GAINS["M"]  # unsaturated
        h.step(dt)
        h.set(x=s["x"] + s["v"] * dt, z=s["z"] + (s["fz"] + u) * dt,
              x_left=s["x_left"] + s["v_left"] * dt, x_right=s["x_right"] + s["v_right"] * dt)
        e1 = h.get("e")
        assert (e1 - e0) / dt == pytest.approx(-GAINS["C"] * np.sign(e0), rel=1e-3)


def test_saturates_at_M_and_points_back_into_the_column(fmus):
    with Harness(fmus["controller"], **PARAMS) as h:
        h.set(x=10.0, z=-0.001, v=0.0, fz=0.3, x_left=10.0, x_right=10.0)  # at the surface, e > 0
        assert h.get("u") == pytest.approx(-0.3 - GAINS["M"])
        h.set(z=-99.999, fz=-0.2)  # at the bottom, e < 0
        assert h.get("u") == pytest.approx(0.2 + GAINS["M"])


@pytest.mark.parametrize("has_left, has_right", [(False, True), (True, False)])
def test_line_ends_ignore_the_missing_neighbour(fmus, has_left, has_right):
    with Harness(fmus["controller"], **PARAMS, has_left=has_left, has_right=has_right) as h:
        h.step(2.0)
        base = dict(x=20.0, z=-45.0, v=0.1, fz=0.01, x_left=15.0, v_left=0.0, x_right=26.0,
                    v_right=0.2)
        h.set(**base)
        out = h.get("u", "w", "e")
        assert out == pytest.approx(law(h.t, base["x"], base["z"], base["v"], base["fz"],
                                        base["x_left"], base["v_left"], base["x_right"],
                                        base["v_right"], has_left, has_right), rel=1e-12)
        missing = "left" if not has_left else "right"
        h.set(**{f"x_{missing}": 1e3, f"v_{missing}": 5.0})
        assert h.get("u", "w", "e") == pytest.approx(out, rel=1e-15)
