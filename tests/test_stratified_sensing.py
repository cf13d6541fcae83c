"""[sensors] in a stratified column ([stratification], docs/sensing.md, docs/stratification.md):
the navigation filter predicts with mode 1 of the profile (navigation.ModeFlow), and a mission with
measured fixes, depth and fz meets and surfaces in the co-simulation and the reference alike."""
from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest

from fmus.model import modes, navigation, stratification, vehicle
from fmus.model.ocean import StratifiedWave
from orchestrator import cosim, mission, monolithic

ROOT = pathlib.Path(__file__).resolve().parents[1]
PYCNOCLINE = ROOT / "examples" / "pycnocline.toml"
#: 1 m fixes every 10 s, 0.1 m depth noise with a 5 cm offset, fz measured with 2 mm/s noise and a
#: 0.5 mm/s bias, the pressure sensor's surfacing test within 0.3 m; met within 2 m (the filter's
#: ~0.5 m errors, docs/sensing.md)
AT_SEA = ["sensors.position_sigma=1.0", "sensors.position_period=10.0",
          "sensors.depth_sigma=0.1", "sensors.depth_bias=0.05", "sensors.fz_sigma=0.002",
          "sensors.fz_bias=0.0005", "sensors.surface_depth=0.3", "sensors.seed=3",
          "simulation.tolerance=2.0"]
#: what tests/test_reference_oceans.py holds between the two runs of pycnocline.toml (x, m)
COUPLING_BOUND = 0.1


def _pycnocline_wave(k=2 * math.pi / 400):
    m = mission.load(PYCNOCLINE)
    profile = m.stratification.profile(m.wave.H)
    return StratifiedWave(m.wave.H, m.wave.alpha, k, 0.0, 0.0, profile=profile), profile


def _track(ocean, flow, z=-12.0, sigma=1.0, period=10.0, depth_sigma=0.1, h=1.0,
           t_end=6000.0, seed=4):
    """A depth-keeping Lagrangian drifter in ``ocean`` (RK4 truth) navigated by fixes with the
    wave known, its filter predicting with ``flow``.  (x errors, filter sigmas) after 1000 s."""
    wave = (ocean.alpha, ocean.k, ocean.omega, ocean.phi)
    U = ocean.alpha * float(np.max(np.abs(ocean.mode.dW)))
    q_free = ocean.omega * U * U
    nav = navigation.Navigation(vehicle.Lagrangian(), ocean.H, sigma, period, depth_sigma, seed,
                                q_free, 1e-4 * q_free, U, wave=wave, flow=flow)
    fx = lambda x, t: ocean.flow(x, z, t)[0]  # noqa: E731
    x, errs, sds = 3.0, [], []
    for n in range(int(round(t_end / h))):
        t = n * h
        xe = nav.sensed(t, x, z, fx(x, t), 0.0)[0]
        if t > 1000.0:
            errs.append(xe - x)
            sds.append(math.sqrt(nav.filter.P[0, 0]))
        nav.advance(t, h, x, z, wave)
        k1 = fx(x, t); k2 = fx(x + h / 2 * k1, t + h / 2)  # noqa: E702
        k3 = fx(x + h / 2 * k2, t + h / 2); k4 = fx(x + h * k3, t + h)  # noqa: E702
        x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(errs), np.array(sds)


def test_for_uniform_N_the_mode_flow_is_the_wave_1():
    """On a uniform profile the mode's W' is (pi/H) cos(pi z/H) to the solver's accuracy
    (docs/stratification.md: W' to 3.1e-8 of pi/H, W'' to 2.1e-5 of (pi/H)^2 at n = 200), so the
    filter's mode model is the wave (1)'s: fx and its x and t rates agree to 1e-6 of their
    scales, its z rate (from W'') to 1e-4."""
    H, N, k = 100.0, 0.02, 2 * math.pi / 300
    profile = stratification.Profile([-H, 0.0], [N * N, N * N], H)
    mode = modes.Mode(profile, k)
    wave = (3.0, k, mode.omega, 0.4)
    flow = navigation.ModeFlow(lambda kk: modes.Mode(profile, kk))
    U = wave[0] * math.pi / H
    scales = (U, U * k, U * math.pi / H, U * mode.omega)
    for x, z, t in ((0.0, -10.0, 0.0), (37.0, -50.3, 123.0), (-80.0, -93.0, 4000.0)):
        got = flow(x, z, t, H, wave)
        want = navigation.flow_x(x, z, t, H, wave)
        for g, w, s, tol in zip(got, want, scales, (1e-6, 1e-6, 1e-4, 1e-6)):
            assert abs(g - w) < tol * s


def test_the_mode_filter_tracks_a_drifter_in_the_pycnocline_within_its_covariance():
    """In the pycnocline's mode (examples/pycnocline.toml) a drifter held at -12 m, above the
    flow's zero: the filter on the mode keeps its errors within the covariance it reports and below
    one fix's error; the same filter on the wave (1) of the same (alpha, k, omega) predicts the
    wrong flow (cos(pi z/H) for W') and its errors leave that covariance."""
    ocean, profile = _pycnocline_wave()
    mode_flow = navigation.ModeFlow(lambda k: modes.Mode(profile, k))
    err, sd = _track(ocean, mode_flow)
    rms = float(np.sqrt(np.mean(err ** 2)))
    assert rms <= 1.25 * float(np.sqrt(np.mean(sd ** 2)))
    assert rms < 0.6
    wrong, wrong_sd = _track(ocean, navigation.flow_x)
    wrong_rms = float(np.sqrt(np.mean(wrong ** 2)))
    assert wrong_rms > 2.0 * float(np.sqrt(np.mean(wrong_sd ** 2)))
    assert wrong_rms > 2.0 * rms


def test_a_stratified_mission_takes_sensors_and_gives_them_the_mode():
    from fmus.model import autonomy
    from orchestrator import system

    m = mission.load(PYCNOCLINE, AT_SEA)
    logic = autonomy.DrifterLogic(system.controller_settings(m, 0, 0))
    assert isinstance(logic.nav.filter._flow_x, navigation.ModeFlow)
    plain = mission.load(ROOT / "examples" / "fig2_sensing.toml")
    logic = autonomy.DrifterLogic(system.controller_settings(plain, 0, 0))
    assert logic.nav.filter._flow_x is navigation.flow_x  # uniform N: the wave (1), unchanged


def test_a_stratified_mission_with_sensors_meets_and_surfaces_in_both_runs(fmus):
    """pycnocline.toml with AT_SEA, co-simulation and reference: both estimate, meet and surface
    together.  The two runs draw the same fixes, depths and fz errors, and the filter is linear in
    the fixes, so its estimates differ by the filtered difference of the true positions: the
    coupling error.  So x stays within the bound the two runs keep without sensors
    (COUPLING_BOUND, test_reference_oceans) through the estimation and the start of the
    rendezvous (3000 s); after that the sliding-mode relay's switches fall a step apart and the
    fleets part by the law's drift over the difference of their meeting times.  Measured: x
    within 0.0093 m to 3000 s (0.18 m to the end), surfaced at 4380 s in both, spreads 0.73 m
    (co-simulation) and 0.75 m (reference)."""
    m = mission.load(PYCNOCLINE, [*AT_SEA, "simulation.stop_time=6000"])
    run, ref = cosim.simulate(m, fmus), monolithic.simulate(m)
    assert run.error is None and ref.error is None
    early = np.asarray(ref.times) <= 3000.0
    assert np.array_equal(run.times, ref.times)
    gap = float(np.abs(np.asarray(run["x"])[early] - np.asarray(ref["x"])[early]).max())
    assert gap < COUPLING_BOUND, gap
    for r in (run, ref):
        assert np.all(r.final["phase"] == 4)  # done: surfaced
        surfaced = r.track.surfaced
        assert surfaced["spread_m"] < m.simulation.tolerance
    # the two surfacing times: within the dwell time plus the N + 1 steps of the protocol
    n = len(m.drifters)
    slack = m.plan.dwell_time + (n + 1) * m.simulation.step + 60.0
    assert abs(run.track.surfaced["t"] - ref.track.surfaced["t"]) <= slack
    # another seed's noise moves the estimate by far more than the coupling does: the two runs
    # drew the same errors (measured: k differs by 4.5e-5 relative between the runs, by 2 % with
    # seed 4)
    other = monolithic.simulate(mission.load(PYCNOCLINE, [*AT_SEA, "sensors.seed=4",
                                                          "simulation.stop_time=3000"]))
    k_run, k_ref, k_other = (float(r.final["k_hat"][0]) for r in (run, ref, other))
    assert abs(k_run - k_ref) < 0.1 * abs(k_other - k_ref)


# --- the sea mission with measured fz and depth (docs/sea.md) -------------------------------------

SEA = ROOT / "examples" / "sea" / "shelf_thermocline_sensing.toml"


def test_the_sea_sensing_mission_names_a_source_for_each_sensor_number():
    """Each [sensors] number of the file appears in its header with what it comes from."""
    text = SEA.read_text()
    head = "\n".join(line for line in text.splitlines() if line.startswith("#"))
    m = mission.load(SEA)
    sn = m.sensors
    assert m.stratification is not None and m.site is not None and not m.plan.estimate
    for value, source in ((sn.depth_bias, "0.1 %"), (sn.depth_sigma, "0.01 %"),
                          (sn.fz_sigma, "regression"), (sn.fz_bias, "1 %"),
                          (sn.position_sigma, "Rossby"), (sn.surface_depth, "surfacing")):
        assert f"{value:g}" in head and source in head, (value, source)
    assert "Rockland" in head and "Where this leaves the real ocean" in head
    # the noise the header derives: a 10 s regression of 1 Hz samples of 0.01 m noise
    t = np.arange(10.0)
    assert sn.fz_sigma == pytest.approx(sn.depth_sigma / math.sqrt(((t - t.mean()) ** 2).sum()),
                                        rel=0.01)


def test_the_sea_sensing_mission_meets_and_surfaces_in_the_reference():
    """Seed 0 of docs/sea.md's table (reference, ~3 s): met at 1150 s, surfaced within the 2 m
    tolerance (1.70 m) with the pressure sensor's surfacing test (every drifter within
    surface_depth less the offset of the surface)."""
    s = monolithic.simulate(mission.load(SEA)).summary()
    assert s["error"] is None and s["surfaced"]
    assert s["surface_spread_m"] < 2.0
    assert s["meeting_point"]["t"] < 2000.0
    m = mission.load(SEA)
    z = np.asarray([d["z"] for d in s["drifters"]])
    assert np.all(z >= -m.sensors.surface_depth - m.sensors.depth_bias - 3 * m.sensors.depth_sigma)
