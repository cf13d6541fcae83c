"""The go/no-go lines of moving water (fmus/model/current_limits.py, docs/currents.md), checked by
short simulations on both sides of each line: what `drifters gains` says is what happens."""
import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from fmus.model import current_limits, currents
from orchestrator import cosim, mission, monolithic

ROOT = pathlib.Path(__file__).resolve().parents[1]
FIG2 = ROOT / "examples" / "fig2.toml"


def verdict(m):
    w, c = m.wave, m.controller
    cur = currents.Current.from_parameters(w.H, m.current.along_x())
    return current_limits.verdict(cur, w.alpha, w.k, w.omega, c.A, m.plan.estimate,
                                  m.plan.z1, m.plan.z2, m.plan.current_aware)


def converged(run) -> bool:
    return run.error is None and all(e is not None for e in run.summary()["estimates"])


@pytest.mark.parametrize("current, noise", [("speed=0.04", 0.0), ("speed=0.06", 0.0),
                                            ("speed=0.04", 0.01), ("speed=0.06", 0.01),
                                            ("shear=2e-3", 0.0), ("shear=4e-3", 0.0)])
def test_the_estimation_line_is_the_doppler_shift_against_the_period_check(current, noise):
    """Fig. 2, c = 1 m/s, the still-water estimator (mission.current_aware = false): the line is
    |U| = 0.05 c at the estimation depths (a steady current, or a shear S (H/6) at z1 = -H/3);
    the estimate converges on the go side (the wave a fixed point sees, within the noise), the
    estimator refuses it on the other (tests/test_estimation_current.py: the current-aware one)."""
    m = mission.load(FIG2, ["simulation.stop_time=300", f"current.{current}",
                            f"mission.noise={noise}", "mission.current_aware=false"])
    v = verdict(m)
    run = monolithic.simulate(m)
    assert converged(run) == v["estimation"]["go"], (current, run.error)
    if v["estimation"]["go"]:
        for e in run.summary()["estimates"]:
            assert abs(e["k_rel_error"]) < 0.01 + noise and abs(e["omega_rel_error"]) < 0.01
    else:
        assert "estimation failed" in run.error and "measured" in run.error


def test_the_estimation_line_holds_in_the_cosimulation_too(fmus):
    sides = []
    for speed in (0.04, 0.06):
        m = mission.load(FIG2, ["simulation.stop_time=250", f"current.speed={speed}",
                                "mission.current_aware=false"])
        sides.append((verdict(m)["estimation"]["go"], converged(cosim.simulate(m, fmus))))
    assert sides == [(True, True), (False, False)]


def met(run) -> bool:
    return run.summary()["t_rendezvous_s"] is not None


@pytest.mark.parametrize("current, go", [("speed=0.5", True), ("speed=1.0", False),
                                         ("shear=1e-2", True), ("shear=3e-2", False)])
def test_the_laws_lines_surfing_and_shear(current, go):
    """The wave given (the law alone): a fleet carried at the wave's phase speed c = 1 m/s sees
    a phase that stands still and never meets; at 0.5 c it meets.  A shear of 1e-2 1/s
    (R sqrt(k alpha pi A/(H omega)) = 0.31) is met through, 3e-2 (0.94) is not."""
    m = mission.load(FIG2, ["mission.estimate=false", "mission.surface=false",
                            f"current.{current}"])
    v = verdict(m)
    assert v["go"] == go
    assert met(monolithic.simulate(m)) == go


def test_gains_prints_the_verdict_and_its_json(tmp_path):
    cmd = [sys.executable, "-m", "orchestrator.cli", "gains", str(FIG2), "--set",
           "current.speed=0.06", "--set", "mission.current_aware=false"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert "current: NO-GO" in out.stdout and "estimation:" in out.stdout
    js = subprocess.run(cmd + ["--json"], capture_output=True, text=True, timeout=120, cwd=ROOT)
    data = json.loads(js.stdout)
    assert data["current"]["estimation"]["go"] is False
    assert np.isclose(data["current"]["estimation"]["max_speed_allowed_m_s"], 0.05)
    plain = subprocess.run(cmd[:5], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert "current:" not in plain.stdout  # no [current]: no verdict


def test_in_a_stratified_column_the_lines_read_the_modes_flow_not_the_cosine():
    """shelf_thermocline (a thermocline, a tide and a shear): the estimation band k a(z_i)/omega
    uses a(z_i), the largest |fx| the stratified ocean itself gives at each held depth over a
    wave period (sampled from the ocean model, not from the structure the verdict reads), and
    the law's centre is where that ocean's fx vanishes.  The cosine's figures differ there by
    far more than the sampling's error (a few 1e-4): a verdict that kept the cosine fails."""
    from fmus.model import modes, ocean

    m = mission.load(ROOT / "examples" / "sea" / "shelf_thermocline.toml")
    w, c = m.wave, m.controller
    mode = modes.Mode(m.stratification.profile(w.H), w.k, m.coriolis_f)
    structure = modes.Structure(mode)
    cur = currents.Current.from_parameters(w.H, m.current.along_x())
    args = (cur, w.alpha, w.k, w.omega, c.A, m.plan.estimate, m.plan.z1, m.plan.z2,
            m.plan.current_aware)
    v, cosine = current_limits.verdict(*args, structure=structure), current_limits.verdict(*args)
    sea = ocean.StratifiedWave.of_mode(mode, w.alpha, w.k, w.omega, w.phi)
    ts = np.linspace(0.0, 2 * np.pi / w.omega, 2001)

    def largest_fx(z):
        return max(abs(sea.flow_and_gradient(0.0, z, t)[0]) for t in ts)

    band = max(w.k * largest_fx(z) / w.omega for z in v["estimation"]["depths_m"])
    assert v["estimation"]["band"] == pytest.approx(band, rel=1e-3)
    assert largest_fx(v["surfing"]["centre_z_m"]) < 1e-3 * max(largest_fx(z) for z in
                                                               (-1.0, -w.H + 1.0))
    assert abs(cosine["estimation"]["band"] - band) > 3e-3 * band  # the test can tell them
    assert abs(cosine["surfing"]["centre_z_m"] - v["surfing"]["centre_z_m"]) > 1.0
    assert v["structure"] == "mode" and cosine["structure"] == "cosine"


def test_a_uniform_column_as_a_mode_gives_the_cosines_lines():
    """The mode of uniform N is the cosine: the two paths of the verdict agree to the mode
    solver's accuracy (its grid: ~1e-4 relative)."""
    from fmus.model import modes, stratification

    m = mission.load(FIG2, ["current.speed=0.2", "current.shear=2e-3"])
    w, c = m.wave, m.controller
    N = w.omega * np.sqrt(1.0 + (w.H * w.k / np.pi) ** 2)  # the uniform N whose mode 1 is omega
    profile = stratification.Profile(np.array([-w.H, 0.0]), np.array([N * N, N * N]), w.H)
    structure = modes.Structure(modes.Mode(profile, w.k))
    cur = currents.Current.from_parameters(w.H, m.current.along_x())
    args = (cur, w.alpha, w.k, w.omega, c.A, True, None, None, True)
    v, cosine = current_limits.verdict(*args, structure=structure), current_limits.verdict(*args)
    assert v["surfing"]["centre_z_m"] == pytest.approx(-w.H / 2, abs=1e-3 * w.H)
    for line, key in (("estimation", "band"), ("surfing", "band"), ("shear", "R")):
        assert v[line][key] == pytest.approx(cosine[line][key], rel=1e-3), (line, key)
