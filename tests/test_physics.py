"""The float-only fast paths the FMUs run are bit-for-bit the generic physics functions."""
import itertools
import math

import numpy as np
import pytest

from orchestrator import physics

H, ALPHA, K, OMEGA = 100.0, 10.0, 2 * math.pi / 50, 2 * math.pi / 50


def same(a, b):
    """Equal as IEEE doubles, bit for bit (so -0.0 != 0.0 and nan == nan)."""
    return np.array(a, dtype=float).tobytes() == np.array(b, dtype=float).tobytes()


def test_flow_scalar_is_flow():
    rng = np.random.default_rng(10)
    for _ in range(2000):
        x, z, t, phi = (float(rng.uniform(-200, 200)), float(rng.uniform(-H, 0)),
                        float(rng.uniform(0, 2000)), float(rng.uniform(-4, 4)))
        args = (x, z, t, H, ALPHA, K, OMEGA, phi)
        assert same(physics.flow_scalar(*args), physics.flow(*args))
    for z in (0.0, -0.0, -H, -H / 2):
        assert same(physics.flow_scalar(1.0, z, 0.0, H, ALPHA, K, OMEGA, 0.0),
                    physics.flow(1.0, z, 0.0, H, ALPHA, K, OMEGA, 0.0))


@pytest.mark.parametrize("model, c", [(physics.LAGRANGIAN, 0.0), (physics.DRAG, 4.0)])
def test_drifter_step_scalar_is_drifter_step(model, c):
    rng = np.random.default_rng(11)
    cases = [(float(rng.uniform(-100, 100)), float(rng.uniform(-H, 0)), float(rng.normal(0, .3)),
              float(rng.normal(0, .3)), float(rng.normal(0, .3)), float(rng.normal(0, 20)),
              float(rng.uniform(0.01, 2))) for _ in range(2000)]
    cases += [(0.0, 0.0, 0.0, 0.0, 0.0, 50.0, 1.0), (0.0, -H, 0.0, 0.0, 0.0, -50.0, 1.0),
              (0.0, -0.0, 0.0, 0.0, 0.0, 0.0, 1.0)]
    for x, z, v, fx, fz, u, dt in cases:
        args = (model, x, z, v, fx, fz, u, dt, H, c)
        assert same(physics.drifter_step_scalar(*args), physics.drifter_step(*args))


@pytest.mark.parametrize("model, c", [(physics.LAGRANGIAN, 0.0), (physics.DRAG, 4.0)])
def test_controller_outputs_scalar_is_controller_outputs(model, c):
    rng = np.random.default_rng(12)
    A, C, M, phi = 0.3, 0.2, 10.0, 0.4
    for has_left, has_right in itertools.product((0.0, 1.0), repeat=2):
        cases = [tuple(float(v) for v in (rng.uniform(0, 2000), rng.uniform(0, 80),
                                          rng.uniform(-H, 0), rng.normal(0, .2), rng.normal(0, .1),
                                          rng.normal(0, .5), rng.uniform(0, 80), rng.normal(0, .2),
                                          rng.normal(0, .1), rng.uniform(0, 80), rng.normal(0, .2),
                                          rng.normal(0, .1)))
                 for _ in range(500)]
        # edges: surface, bottom, mid-depth, agreement (s = 0), a huge s, e = 0
        for z in (0.0, -0.0, -H, -H / 2, -1e-9, -H + 1e-9):
            cases.append((3.0, 10.0, z, 0.1, 0.0, 0.2, 10.0, 0.1, 0.0, 10.0, 0.1, 0.0))
        cases.append((3.0, 10.0, -30.0, 0.1, 0.0, 0.2, -1e6, 0.0, 0.0, 1e6, 0.0, 0.0))
        cases.append((0.0, 10.0, -H / 2, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 10.0, 0.0, 0.0))
        for t, x, z, v, a, fz, xl, vl, al, xr, vr, ar in cases:
            args = (model, A, C, M, H, ALPHA, K, OMEGA, phi, c, t, x, z, v, a, fz,
                    xl, vl, al, xr, vr, ar, has_left, has_right)
            assert same(physics.controller_outputs_scalar(*args),
                        physics.controller_outputs(*args)), args
