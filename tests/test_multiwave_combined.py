"""Several waves with the rest of the mission: the controllers given the waves (estimate = false),
acoustic links and own sensing ([sensors]), each on a short two-wave mission (three drifters 4 m
apart, 150 s records) that estimates (where it does), meets and surfaces in co-simulation and in
the independent monolithic reference alike (docs/multiwave.md)."""
import math
import pathlib

import numpy as np
import pytest

from fmus.model import navigation, superposed, vehicle, wave_position
from fmus.model.broadcast import DONE, FAILED, SURFACE
from fmus.model.ocean import WaveSuperposition
from fmus.model.settings import APPENDED_PARAMETERS, Settings
from orchestrator import block_models, cosim, mission, monolithic, system
from orchestrator.driver import drive
from orchestrator.observers.recorder import Recorder

ROOT = pathlib.Path(__file__).resolve().parents[1]
TWO_WAVES = ROOT / "examples" / "two_waves.toml"
#: tests/test_fig2_mission.py: the co-simulation's coupling error against the sampled reference
#: over 300 s of Fig. 2 at h = 0.1 s is below 0.01 m; the flow here is alpha_sum / alpha = 1.6
#: times Fig. 2's, so twice that covers it
COUPLING = 0.02
LINKS = ["link.delay=2.0", "link.period=4.0", "link.loss=0.2", "link.seed=1",
         "link.range_sigma=0.1"]
#: fixes dense enough to estimate a 50 s wave (docs/sensing.md: 0.1 m every 1 s)
DENSE = ["sensors.position_sigma=0.1", "sensors.position_period=1.0", "sensors.depth_sigma=0.02",
         "sensors.fz_sigma=0.01", "sensors.seed=7"]
SPARSE = ["sensors.position_sigma=1.0", "sensors.position_period=10.0",
          "sensors.depth_sigma=0.2", "sensors.seed=7"]


def short(*overrides):
    """examples/two_waves.toml with three drifters 4 m apart, 150 s records (over two beat
    periods 2 pi/(omega_1 - omega_2) = 133 s), 20 s dwell, at most 900 s."""
    table = mission.read_table(TWO_WAVES)
    table["drifters"] = [{"x": 0.0, "z": -10.0}, {"x": 4.0, "z": -40.0}, {"x": 8.0, "z": -80.0}]
    for text in ("mission.record_time=150", "mission.dwell_time=20", "simulation.stop_time=900",
                 "simulation.record_interval=0.1", *overrides):
        key, value = mission.parse_override(text)
        mission.apply_override(table, key, value, what=text)
    return mission.from_table(table, name="short_two_waves", base=TWO_WAVES.parent)


def both(m, fmus):
    """(co-simulation, reference, the reference's DrifterLogic per drifter)."""
    run = cosim.simulate(m, fmus)
    stepper = monolithic.ReferenceStepper(m)
    ref = drive(m, stepper, Recorder(m, monolithic.source(m)), None)
    assert run.error is None and ref.error is None, (run.error, ref.error)
    return run, ref, stepper.logic


def truth(m):
    return superposed.ordered((w.alpha, w.k, w.omega, w.phi)
                              for w in block_models.mission_ocean(m).waves)


def x_gap_bound(m, run, ref, upto):
    """A bound on |x_cosim - x_ref| over records [0, upto), from the runs' own depths.

    Both integrate a Lagrangian drifter, dx/dt = fx(x, z, t), exactly up to the coupling error.
    With e = x_c - x_r: de/dt = fx(x_c, z_c) - fx(x_r, z_r), so |e|' <= l |e| + |dfx/dz| |z_c -
    z_r| with l the largest dfx/dx between the two points (the points are centimetres apart,
    the wavelengths 50 and 262 m: its values at the two ends) and |dfx/dz| likewise.  Integrated
    record by record (0.1 s in the short missions: the step), taking the larger |z_c - z_r| of each interval's ends,
    plus the coupling error."""
    ocean = block_models.mission_ocean(m)
    t = run.times[:upto]
    bound = np.zeros(run["x"].shape[1])
    worst = 0.0
    for n in range(upto - 1):
        dt = t[n + 1] - t[n]
        l = np.full(bound.size, -np.inf)
        lz = np.zeros_like(bound)
        for r in (run, ref):
            for j in range(bound.size):
                g = ocean.gradient(r["x"][n, j], r["z"][n, j], t[n])
                l[j], lz[j] = max(l[j], g[0]), max(lz[j], abs(g[1]))
        dz = np.maximum(np.abs(run["z"][n] - ref["z"][n]), np.abs(run["z"][n + 1] - ref["z"][n + 1]))
        bound = bound * np.exp(l * dt) + lz * dz * dt
        worst = max(worst, float(bound.max()))
    return worst + COUPLING


def before_rising(run, ref) -> int:
    """Records before the first drifter of either run leaves the rendezvous (the rise carries
    the drifters through the whole column: a surfacing a step apart is a threshold, docs/
    multiwave.md)."""
    n = min(len(run.times), len(ref.times))
    risen = np.nonzero((run["phase"][:n] >= 3).any(axis=1) | (ref["phase"][:n] >= 3).any(axis=1))[0]
    return int(risen[0]) if risen.size else n


def check_mission(m, run, ref, same_end=True):
    """Both runs surface every drifter within the tolerance, within a second of each other
    (``same_end``), and co-simulation and reference agree within the derived bound until the
    fleet rises."""
    n = min(len(run.times), len(ref.times))
    assert np.array_equal(run.times[:n], ref.times[:n])
    if same_end:
        assert abs(run.times[-1] - ref.times[-1]) <= 1.0
    for r in (run, ref):
        assert np.all(r["phase"][-1] == DONE), r["phase"][-1]
        assert np.ptp(r["x"][-1]) < m.simulation.tolerance
    upto = before_rising(run, ref)
    assert np.array_equal(run["phase"][:upto], ref["phase"][:upto])  # the same decisions
    gap = float(np.abs(run["x"][:upto] - ref["x"][:upto]).max())
    assert gap < x_gap_bound(m, run, ref, upto), gap
    return gap


def check_fleet_waves(logic):
    """Each drifter resolved both waves, and every drifter holds the same fleet waves: the slot
    by slot average of the own estimates (consensus.py), to rounding."""
    fleet = logic[0].waves
    assert len(fleet) == 2
    for lg in logic:  # the same average everywhere (the sums added in another order)
        assert len(lg.own_waves) == 2 and len(lg.waves) == 2
        np.testing.assert_allclose(np.array(lg.waves), np.array(fleet), rtol=1e-12, atol=1e-15)
    for j, wave in enumerate(fleet):
        own = np.array([lg.own_waves[j] for lg in logic])
        np.testing.assert_allclose(wave[:3], own[:, :3].mean(axis=0), rtol=1e-12)
        phi = math.atan2(np.sin(own[:, 3]).sum(), np.cos(own[:, 3]).sum())
        assert abs(math.remainder(wave[3] - phi, 2 * math.pi)) < 1e-12
    return fleet


# -- the controllers given the waves ---------------------------------------------------------

def test_given_waves_travel_as_appended_parameters_and_round_trip():
    """estimate = false: each controller's Settings carry the superposition's waves (the first
    in alpha..phi, the others in alpha2..phi4), and the FMU encoding gives them back."""
    m = mission.load(TWO_WAVES, ["mission.estimate=false"])
    s = system.controller_settings(m, 0, 0)
    waves = truth(m)
    assert (s.wave, *s.more_waves) == waves
    assert Settings.from_parameters(s.to_parameters()) == s
    # one wave: nothing extra, the appended parameters 0
    fig2 = system.controller_settings(mission.load(ROOT / "examples" / "fig2.toml"), 0, 0)
    assert fig2.more_waves == () and all(fig2.to_parameters()[p.name] == 0.0
                                         for p in APPENDED_PARAMETERS)


def test_the_appended_parameters_come_after_every_other_controller_variable(fmus):
    """The value references of the variables a controller FMU had keep their numbers: the given
    waves' parameters are declared after them, and the navigated x, v, a
    (signals.NAVIGATED_STATE, added later still) after those, in that order."""
    from fmpy import read_model_description

    from fmus.model import signals

    md = read_model_description(str(fmus["controller"]))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    said = signals.names(signals.NAVIGATED_STATE)
    later = {p.name for p in APPENDED_PARAMETERS} | set(said)
    appended = [refs[p.name] for p in APPENDED_PARAMETERS]
    others = [vr for name, vr in refs.items() if name not in later]
    assert min(appended) > max(others)
    assert said[0] == signals.NAVIGATED.name and refs[said[0]] > max(appended)
    assert refs[said[0]] < refs[said[1]] < refs[said[2]]


def test_given_waves_need_a_superposition_ocean_with_that_many_waves():
    with pytest.raises(mission.MissionError, match="wave_superposition"):
        mission.load(ROOT / "examples" / "fig2.toml", ["mission.waves=2", "mission.estimate=false"])
    with pytest.raises(mission.MissionError, match="has 2"):
        mission.load(TWO_WAVES, ["mission.waves=3", "mission.estimate=false"])
    mission.load(TWO_WAVES, ["mission.waves=0", "mission.estimate=false"])  # all it has


def test_controllers_given_two_waves_meet_and_surface(fmus):
    m = short("mission.estimate=false", "simulation.tolerance=0.05")
    run, ref, logic = both(m, fmus)
    for lg in logic:  # the law on both waves, from t = 0
        assert lg.waves == truth(m) and lg.nw == superposed.normalised(truth(m))
    check_mission(m, run, ref)


# -- links ------------------------------------------------------------------------------------

def test_two_waves_over_delayed_lossy_links_estimate_agree_meet_and_surface(fmus):
    """The K-wave sums travel slot by slot through the link blocks: every drifter ends with the
    exact average of the fleet's estimates (noise free: the truth to 1e-6), then the meeting and
    dwell protocol over the links as for one wave.  Tolerance 0.2 m: over links the gaps hover
    at 1-4 cm after the meeting (the law on positions seconds old), where 0.05 m / (N - 1)
    would make the meeting a coin toss (docs/multiwave.md)."""
    m = short(*LINKS, "simulation.tolerance=0.2")
    run, ref, logic = both(m, fmus)
    fleet = check_fleet_waves(logic)
    np.testing.assert_allclose(np.array(fleet), np.array(truth(m)), rtol=1e-6, atol=1e-9)
    check_mission(m, run, ref)
    # consensus waited for the links: it took longer than one step per hop
    direct = short("simulation.tolerance=0.2", "simulation.stop_time=400")
    t_linked = ref.times[np.argmax(ref["phase"][:, 0] >= 2)]
    ref_direct = monolithic.simulate(direct)
    assert t_linked > ref_direct.times[np.argmax(ref_direct["phase"][:, 0] >= 2)] + 2.0


# -- own sensing --------------------------------------------------------------------------------

def _drift(H, waves, x0, z, T, h):
    """A depth-holding Lagrangian drifter's path in the superposed waves (RK4 at h)."""
    water = WaveSuperposition(H, waves)
    xs, x = [x0], x0
    for n in range(int(round(T / h))):
        t = n * h
        f = lambda x_, t_: water.flow(x_, z, t_)[0]  # noqa: E731
        k1 = f(x, t)
        k2 = f(x + 0.5 * h * k1, t + 0.5 * h)
        k3 = f(x + 0.5 * h * k2, t + 0.5 * h)
        k4 = f(x + h * k3, t + h)
        x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs.append(x)
    return np.array(xs)


def test_the_filters_flow_model_is_the_superposition():
    """Its (fx, dfx/dx, dfx/dz, dfx/dt) of several waves are the superposition's, term by term;
    one wave is the mode-1 wave's as before."""
    m = mission.load(TWO_WAVES)
    waves, H = truth(m), m.wave.H
    water = WaveSuperposition(H, waves)
    for x, z, t in ((3.0, -20.0, 0.0), (-41.0, -77.0, 812.5), (250.0, -50.0, 33.3)):
        g = water.gradient(x, z, t)
        want = (water.flow(x, z, t)[0], g[0], g[1], g[2])
        np.testing.assert_allclose(navigation.flow_x(x, z, t, H, waves), want, rtol=1e-12,
                                   atol=1e-15)
        one = WaveSuperposition(H, waves[:1])
        g1 = one.gradient(x, z, t)
        np.testing.assert_allclose(navigation.flow_x(x, z, t, H, waves[0]),
                                   (one.flow(x, z, t)[0], g1[0], g1[1], g1[2]), rtol=1e-12,
                                   atol=1e-15)


def test_the_filter_predicts_with_every_wave_it_knows():
    """The navigation filter on the two waves tracks a drifter in them within its covariance;
    given only the stronger wave it misses the other's flow (the error is several times
    larger)."""
    m = mission.load(TWO_WAVES)
    waves = truth(m)
    H, z, h, T = m.wave.H, -20.0, 0.1, 900.0
    path = _drift(H, waves, 3.0, z, T, h)
    errors = {}
    for model in (waves, max(waves, key=lambda w: w[0])):
        nav = navigation.Navigation(vehicle.Lagrangian(), H, 1.0, 10.0, 0.0, 7, 1e-3, 1e-7,
                                    v_sigma=0.3, wave=model, x_start=path[0])
        err, sig = [], []
        for n in range(path.size - 1):
            t = n * h
            x_hat = nav.sensed(t, path[n], z, 0.0, 0.0)[0]
            err.append(x_hat - path[n])
            sig.append(math.sqrt(nav.filter.P[0, 0]))
            nav.advance(t, h, path[n], z, model)
        err, sig = np.array(err[100:]), np.array(sig[100:])
        errors[len(model) if isinstance(model[0], tuple) else 1] = float(np.sqrt(np.mean(err ** 2)))
        if isinstance(model[0], tuple):
            assert np.sqrt(np.mean(err ** 2)) < 1.5 * np.sqrt(np.mean(sig ** 2))
    assert errors[1] > 3 * errors[2], errors


def test_two_waves_with_measured_positions_and_depth_estimate_meet_and_surface(fmus):
    """Fixes of 0.1 m every second: each drifter estimates both waves from its filtered
    position and velocity and its measured depth (docs/multiwave.md has the errors), the fleet
    agrees and meets within 1 m (the filter's errors, docs/sensing.md)."""
    m = short(*DENSE, "simulation.tolerance=1.0")
    run, ref, logic = both(m, fmus)
    fleet = np.array(check_fleet_waves(logic))
    true = np.array(truth(m))
    assert np.all(np.abs(fleet[:, 0] / true[:, 0] - 1) < 0.05)  # alpha
    assert np.all(np.abs(fleet[:, 1] / true[:, 1] - 1) < 0.05)  # k
    assert np.all(np.abs(fleet[:, 2] / true[:, 2] - 1) < 0.005)  # omega
    assert np.all(np.abs(np.remainder(fleet[:, 3] - true[:, 3] + np.pi, 2 * np.pi) - np.pi) < 0.3)
    for lg in logic:  # the filter ended on the fleet's two waves
        assert lg.nav.filter.wave == navigation.model_of(lg.waves)
    check_mission(m, run, ref)


def test_sparse_fixes_fail_the_estimation_in_one_line():
    """1 m every 10 s (five fixes per 50 s period): the records cannot separate the waves; the
    estimator says so rather than fitting two cancelling waves."""
    m = short(*SPARSE, "simulation.tolerance=5.0", "simulation.stop_time=400")
    stepper = monolithic.ReferenceStepper(m)
    drive(m, stepper, Recorder(m, monolithic.source(m)), None)
    assert all(lg.phase == FAILED for lg in stepper.logic)
    assert all(lg.failure and "\n" not in lg.failure for lg in stepper.logic)


def test_given_two_waves_with_sparse_fixes_meet_and_surface(fmus):
    """The waves given, fixes of 1 m every 10 s (examples/fig2_sensing.toml's), tolerance 5 m."""
    m = short("mission.estimate=false", *SPARSE, "simulation.tolerance=5.0")
    run, ref, logic = both(m, fmus)
    for lg in logic:
        assert lg.nav.filter.wave == navigation.model_of(truth(m))
    check_mission(m, run, ref)


def test_two_waves_with_links_and_sensors_estimate_meet_and_surface(fmus):
    m = short(*LINKS, *DENSE, "simulation.tolerance=1.0")
    run, ref, logic = both(m, fmus)
    check_fleet_waves(logic)
    check_mission(m, run, ref)


# -- the relative laws ------------------------------------------------------------------------

def test_the_position_in_the_waves_is_read_from_fz():
    """wave_position.WavePosition on a drifter holding z = -30 m in the two waves: started 2 m
    off, the measured fz pulls it onto the drifter's x (the phases theta_i = k_i x - omega_i t +
    phi_i all follow from it), and keeps it there with 1 % noise on fz; the prediction alone,
    fz unread, stays 2 m off or worse."""
    m = mission.load(TWO_WAVES)
    waves = truth(m)
    H, z, h, T = m.wave.H, -30.0, 0.1, 600.0
    path = _drift(H, waves, 3.0, z, T, h)
    water = WaveSuperposition(H, waves)
    rng = np.random.default_rng(5)
    sigma = 0.01 * sum(w[0] * w[1] for w in waves)
    for fz_noise, reads, tol in ((0.0, True, 1e-3), (sigma, True, 0.1), (0.0, False, None)):
        wp = wave_position.WavePosition(vehicle.Lagrangian(), H, waves, 0.0, path[0] + 2.0,
                                        fz_sigma=sigma)
        wp.filter.P[0, 0] = 4.0  # it knows it may be 2 m off
        err = []
        for n in range(path.size - 1):
            t = n * h
            err.append(wp.state(t, z)[0] - path[n])
            fz = water.flow(path[n], z, t)[1] + fz_noise * rng.standard_normal()
            if reads:
                wp.advance(t, h, z, fz)
            else:
                wp.filter.predict(t, h, z)
                wp._before, wp._now = wp._now, (t + h, wp.filter.s.copy())
        late = np.abs(np.array(err[-1000:]))
        if tol is None:
            assert late.min() > 1.0
        else:
            assert late.max() < tol, late.max()


@pytest.mark.parametrize("law", ["relative", "switching"])
def test_the_relative_laws_on_two_waves_estimate_meet_and_surface(fmus, law):
    """The relative law reads ranges and the position in the waves from fz (docs/relative_law.md,
    "Several waves"), the switching law ranges only: both on the estimated two waves."""
    # the switching law's gaps swing by centimetres near the meeting: 0.05 m makes its meeting
    # time a coin toss between the two integrators (61 s apart), 0.2 m does not
    tolerance = 0.05 if law == "relative" else 0.2
    m = short(f'controller.law="{law}"', f"simulation.tolerance={tolerance}")
    run, ref, logic = both(m, fmus)
    fleet = check_fleet_waves(logic)
    np.testing.assert_allclose(np.array(fleet), np.array(truth(m)), rtol=1e-6, atol=1e-9)
    if law == "relative":
        # it has read x from fz to centimetres where the law uses it, up to the rise (the ascent
        # at M through the column is no longer that reading's business): the same reference
        # stopped on the last record before any drifter leaves the rendezvous
        rise = int(np.argmax(np.any(ref["phase"] >= SURFACE, axis=1)))
        assert rise > 0
        until = short(f'controller.law="{law}"', f"simulation.tolerance={tolerance}",
                      f"simulation.stop_time={float(ref.times[rise - 1])!r}")
        stepper = monolithic.ReferenceStepper(until)
        before = drive(until, stepper, Recorder(until, monolithic.source(until)), None)
        for lg, i in zip(stepper.logic, until.order):
            xi, _ = lg.wave_position.state(before.times[-1], before["z"][-1, i])
            assert abs(xi - before["x"][-1, i]) < 0.01
    check_mission(m, run, ref)


def test_the_relative_law_given_several_waves_is_refused():
    with pytest.raises(mission.MissionError, match="estimate them"):
        mission.load(TWO_WAVES, ['controller.law="relative"', "mission.estimate=false"])


# -- the whole example --------------------------------------------------------------------------

@pytest.mark.slow
def test_the_links_and_sensing_example_estimates_meets_and_surfaces(fmus):
    """examples/two_waves_links_sensing.toml as it is (four drifters, 600 s records, ~2500 s)."""
    m = mission.load(ROOT / "examples" / "two_waves_links_sensing.toml")
    run, ref, logic = both(m, fmus)
    fleet = np.array(check_fleet_waves(logic))
    true = np.array(truth(m))
    assert np.all(np.abs(fleet[:, :3] / true[:, :3] - 1) < [0.05, 0.05, 0.005])
    # the whole mission over links: the readiness dwell's end is a sensitivity of each run
    # (docs/agreement.md: fig2_links rises 1410 s and 1582 s); here the rise falls 16 s apart
    # (2454 s and 2438 s) with every decision before it the same: held until the rise, not after
    check_mission(m, run, ref, same_end=False)
