"""Where a controller's neighbours' positions come from ([sensors] neighbours, docs/sensing.md
"Neighbours"): their true x ("exact") or what each sends, its navigated x ("navigated").  With
fixes biased alike (an array's sound-speed error) the navigated neighbours cancel the common bias;
the co-simulation and the reference hear them at the same instant."""
from __future__ import annotations

import pathlib
import re

import numpy as np
import pytest

from fmus.model import autonomy, navigation, signals
from orchestrator import cosim, mission as mission_mod, monolithic, system
import cli_process
from fmu_harness import Harness

ROOT = pathlib.Path(__file__).resolve().parents[1]
FIG2S = ROOT / "examples" / "fig2_sensing.toml"  # Fig. 2's drifters with fixes and a filter
#: an array on one side of the fleet, its sound speed 5 % off: every fix is ~5 % of the ~3 km
#: to the pingers long (~150 m), the drifters' biases differ by ~5 % of their 80 m spread
BIASED = ["navigation.beacons=[[-3000.0, -99.0], [-2000.0, -99.0]]",
          "navigation.sound_speed_error=0.05", "sensors.position_period=1.0",
          "sensors.position_sigma=0.1", "simulation.step=0.5", "simulation.record_interval=0.5"]
LINKED = ["link.delay=0.5", "link.period=1.0", "link.loss=0.2", "link.seed=1"]
DRAG = ['drifter.model="drag"', "drifter.cd_over_m=4.0"]  # Fig. 3's vehicle: law (14)


def _mission(neighbours, *extra):
    return mission_mod.load(FIG2S, [*BIASED, f'sensors.neighbours="{neighbours}"', *extra])


# --- the mission key ------------------------------------------------------------------------

@pytest.mark.parametrize("overrides, message", [
    (['sensors.neighbours="filtered"'], "sensors.neighbours: expected one of ['exact', "
                                         "'navigated'], got 'filtered'"),
    (['sensors.neighbours="navigated"', "sensors.position_period=0"],
     "sensors.position_period: 0"),  # (its own range check comes first)
])
def test_a_bad_neighbours_value_is_one_line(overrides, message):
    with pytest.raises(mission_mod.MissionError, match=re.escape(message)):
        mission_mod.load(FIG2S, overrides)


def test_navigated_neighbours_need_a_navigation_filter():
    base = ROOT / "examples" / "fig2_rendezvous.toml"  # no [sensors]
    with pytest.raises(mission_mod.MissionError,
                       match=r'sensors\.neighbours: "navigated" needs the navigation filter'):
        mission_mod.load(base, ['sensors.neighbours="navigated"'])
    # a [sensors] table with a noisy depth only: no filter either
    with pytest.raises(mission_mod.MissionError, match="needs the navigation filter"):
        mission_mod.load(base, ['sensors.neighbours="navigated"', "sensors.depth_sigma=0.1"])
    assert mission_mod.load(base, ['sensors.neighbours="exact"']) == mission_mod.load(base)


def test_navigated_neighbours_are_refused_for_a_law_that_reads_ranges():
    with pytest.raises(mission_mod.MissionError,
                       match=re.escape('"navigated" gives positions; controller.law '
                                       "'relative' reads ranges")):
        _mission("navigated", 'controller.law="relative"')


def test_a_bad_neighbours_value_on_the_command_line_is_one_line_and_exit_2():
    res = cli_process.drifters("reference", FIG2S, "--set", 'sensors.neighbours="both"')
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "sensors.neighbours" in res.stderr


# --- the wiring -----------------------------------------------------------------------------

def _sources(sys_, dst_instance, var):
    return {c.src for c in sys_.connections if c.dst == (dst_instance, var)}


@pytest.mark.parametrize("extra", [(), LINKED], ids=["direct", "link"])
def test_navigated_neighbours_are_wired_from_the_neighbours_controller(extra):
    exact, nav = (system.build(_mission(n, *extra)) for n in ("exact", "navigated"))
    m = _mission("navigated", *extra)
    i, j = m.order[1], m.order[0]  # drifter i's left neighbour is j
    _, vehicle_j, ctrl_j = system.names(j)
    receiver = system.link_name(i, "left") if extra else system.names(i)[2]
    var = "x" if extra else signals.neighbour_input("x", "left")
    assert _sources(exact, receiver, var) == {(vehicle_j, "x")}
    assert _sources(nav, receiver, var) == {(ctrl_j, signals.NAVIGATED.name)}
    # v and a too: from their controller's filter (v_nav, a_nav), exact: from the vehicle
    for q, said in (("v", "v_nav"), ("a", "a_nav")):
        q_var = q if extra else signals.neighbour_input(q, "left")
        assert _sources(exact, receiver, q_var) == {(vehicle_j, q)}
        assert _sources(nav, receiver, q_var) == {(ctrl_j, said)}
    # nothing a controller hears of a neighbour comes from that neighbour's vehicle any more
    assert not any(c.src[0] == vehicle_j for c in nav.connections if c.dst[0] == receiver)
    if extra:  # the range's receiver is the true own x
        assert _sources(nav, receiver, signals.RECEIVER.name) == {(system.names(i)[1], "x")}
    # read with the broadcast after the controllers' step, and once after initialisation
    said = signals.names(signals.NAVIGATED_STATE)
    assert said == ("x_nav", "v_nav", "a_nav")
    for phases in (nav.schedule[-1:], nav.prologue[-1:]):
        assert any(inst == ctrl_j and set(said) <= set(vs)
                   for p in phases for inst, vs in p.calls)
    assert not any(set(said) & set(vs) for p in exact.schedule for _, vs in p.calls)


# --- the FMU variable -----------------------------------------------------------------------

def _filter_motion(logic, t, z_measured):
    """(v, a) the filter's state gives at t, written out here from its state vector: drag
    s = (x, v, b), dv/dt = -c (v - f - b); Lagrangian s = (x, b), v = f + b; f the wave's fx at
    the estimate and the measured depth."""
    f = logic.nav.filter
    fx = navigation.flow_x(f.s[0], z_measured, t, f.H, f.wave)[0]
    if f.second_order:
        return f.s[1], -f.c * (f.s[1] - fx - f.s[2])
    return fx + f.s[1], 0.0


@pytest.mark.parametrize("vehicle", [(), DRAG], ids=["lagrangian", "drag"])
def test_the_controller_fmu_says_how_its_filter_moves_it(fmus, vehicle):
    """v_nav, a_nav after initialisation and after each step: the filter's velocity and its rate
    for the next communication point, the flow taken at the depth measured at the step (at
    deployment: the start height's), the DrifterLogic's given the same inputs."""
    m = _mission("navigated", *vehicle)
    settings = system.controller_settings(m, 0, m.order[0])
    logic = autonomy.DrifterLogic(settings)
    z = -10.0
    inputs = dict(x=1.5, z=z, v=0.2, a=0.01, fz=0.05, x_right=16.0, v_right=0.1)
    with Harness(fmus["controller"], **settings.to_parameters()) as h:
        zm0 = settings.z_start + logic.nav.depth(0.0, 0.0)  # (depth(t, 0): the error at t)
        want = _filter_motion(logic, 0.0, zm0)
        assert (logic.navigated_v, logic.navigated_a) == pytest.approx(want, rel=1e-12, abs=1e-15)
        assert (h.get("v_nav"), h.get("a_nav")) == pytest.approx(want, rel=1e-12, abs=1e-15)
        seen = []
        for n in range(6):
            t = n * 0.5
            h.set(**inputs)
            h.get("u")
            h.step(0.5)
            zm = logic.nav.depth(t, z)
            logic.advance(t, 0.5, inputs["x"], z, inputs["v"], inputs["a"], inputs["fz"], 0.0,
                          inputs["x_right"], autonomy.Broadcast(), autonomy.Broadcast())
            want = _filter_motion(logic, t + 0.5, zm)
            assert (logic.navigated_v, logic.navigated_a) == pytest.approx(want, rel=1e-12,
                                                                           abs=1e-12)
            got = (h.get("v_nav"), h.get("a_nav"))
            assert got == pytest.approx(want, rel=1e-9, abs=1e-12)
            seen.append(got[0])
            inputs["x"] += 0.1
        assert np.ptp(seen) > 1e-3  # the estimate moves with the fixes (not a held start value)
        if not vehicle:
            assert h.get("a_nav") == 0.0  # the Lagrangian filter carries no acceleration


def test_the_controller_fmu_says_where_its_filter_puts_it(fmus):
    """x_nav after initialisation is the filter's first fix (the deployment's), after each step
    its x for the next communication point: the DrifterLogic's, given the same inputs."""
    m = _mission("navigated")
    settings = system.controller_settings(m, 0, m.order[0])
    logic = autonomy.DrifterLogic(settings)
    inputs = dict(x=1.5, z=-10.0, v=0.2, a=0.0, fz=0.05, x_right=16.0)
    with Harness(fmus["controller"], **settings.to_parameters()) as h:
        assert h.get("x_nav") == pytest.approx(logic.navigated_x, rel=1e-12)
        for n in range(4):
            t = n * 0.5
            h.set(**inputs)
            h.get("u")
            h.step(0.5)
            logic.advance(t, 0.5, inputs["x"], inputs["z"], inputs["v"], inputs["a"],
                          inputs["fz"], 0.0, inputs["x_right"], autonomy.Broadcast(),
                          autonomy.Broadcast())
            assert h.get("x_nav") == pytest.approx(logic.navigated_x, rel=1e-12, abs=1e-9)
            inputs["x"] += 0.1
        assert abs(h.get("x_nav") - inputs["x"]) > 50.0  # the array's biased fixes, not the truth


# --- the common bias cancels ----------------------------------------------------------------

def _heard(neighbours):
    """Per (t, line position): (own true x, own navigated x, the right neighbour's x as heard)
    at every command the reference's controllers compute over a short mission."""
    m = _mission(neighbours, "simulation.stop_time=20")
    heard = {}
    stepper = monolithic.ReferenceStepper(m)
    for pos, logic in enumerate(stepper.logic):
        def spy(t, x, z, v, a, fz, xl, vl, al, xr, *rest, _logic=logic, _pos=pos, **kw):
            heard[(t, _pos)] = (x, _logic.nav.sensed(t, x, z, v, a)[0], xr)
            return type(_logic).command(_logic, t, x, z, v, a, fz, xl, vl, al, xr, *rest, **kw)
        logic.command = spy
    from orchestrator.driver import drive
    from orchestrator.observers.recorder import Recorder
    r = drive(m, stepper, Recorder(m, monolithic.source(m)), None)
    assert r.error is None
    return heard, len(m.drifters)


def test_navigated_neighbours_cancel_a_common_bias_exact_ones_do_not():
    """Every fix carries nearly the same ~150 m bias.  Navigated, a drifter hears its neighbour
    at the neighbour's own navigated x of that instant, so its gap is the difference of the two
    navigated positions: wrong by the difference of the biases only.  Exact, it hears the true x,
    so its gap is wrong by its own bias whole."""
    for neighbours in ("navigated", "exact"):
        heard, n = _heard(neighbours)
        times = sorted({t for t, _ in heard})
        assert len(times) > 30
        for t in times:
            for pos in range(n - 1):
                x_i, nav_i, heard_r = heard[(t, pos)]
                x_j, nav_j, _ = heard[(t, pos + 1)]
                bias_i, bias_j = nav_i - x_i, nav_j - x_j
                if t >= 2.0:  # from the array's first fixes on (the first is the deployment's)
                    assert abs(bias_i) > 50.0 and abs(bias_i - bias_j) < 0.2 * abs(bias_i)
                gap_error = (nav_i - heard_r) - (x_i - x_j)  # perceived gap less the true one
                if neighbours == "navigated":
                    assert heard_r == nav_j  # what the neighbour navigates, at the same instant
                    assert gap_error == pytest.approx(bias_i - bias_j, abs=1e-9)
                else:
                    assert heard_r == x_j
                    assert gap_error == pytest.approx(bias_i, abs=1e-9)


# --- co-simulation against the reference ----------------------------------------------------

@pytest.mark.parametrize("extra", [(), LINKED], ids=["direct", "link"])
def test_cosimulation_and_reference_hear_the_navigated_neighbours_alike(fmus, extra):
    """The neighbours' navigated x is their controller's output after its step at t_n, heard at
    t_n + h, in both.  Bound: a tenth of M h (5 m, one command's worth of depth over a step):
    hearing the neighbours one step late moves z by 12 m within these 12 s (measured by a
    reference patched so), the coupling error is 0.05 m.  The option matters: exact and navigated
    neighbours part the depths by tens of metres."""
    m = _mission("navigated", "simulation.stop_time=12", *extra)
    run, ref = cosim.simulate(m, fmus), monolithic.simulate(m)
    other = monolithic.simulate(_mission("exact", "simulation.stop_time=12", *extra))
    assert run.error is None and ref.error is None and other.error is None
    bound = 0.1 * m.controller.M * m.simulation.step
    dz = float(np.abs(np.asarray(run["z"]) - np.asarray(ref["z"])).max())
    dx = float(np.abs(np.asarray(run["x"]) - np.asarray(ref["x"])).max())
    effect = float(np.abs(np.asarray(other["z"]) - np.asarray(ref["z"])).max())
    assert dz < bound and dx < 0.01, (dz, dx)
    assert effect > 10 * bound, effect


def _reference_hearing_true_motion(m):
    """The reference with the neighbours' navigated x but their true v and a (what a wiring
    that left v, a on the vehicles would compute)."""
    said = monolithic.ReferenceStepper.said

    def x_only(self, x, v, a):
        return said(self, x, v, a)[0], v, a
    monolithic.ReferenceStepper.said = x_only
    try:
        return monolithic.simulate(m)
    finally:
        monolithic.ReferenceStepper.said = said


@pytest.mark.parametrize("extra", [(), LINKED], ids=["direct", "link"])
def test_cosimulation_and_reference_hear_the_navigated_motion_alike(fmus, extra):
    """Drag vehicles, whose law (14) reads the neighbours' y = c x + v and dy/dt = c v + a: the
    neighbours' v and a are their filters' (v_nav, a_nav after the step at t_n, heard at
    t_n + h) in both.  Bound on z as above, a tenth of M h; on x, what that depth error moves
    the flow by over the mission, |dfx/dz| <= alpha (pi/H)^2, times the bound and the stop
    time (0.06 m; measured 0.01 m, dz 0.03 m).  The filters' motion matters: hearing the true
    v and a instead moves z by 5.5-6 m within these 12 s (more than five bounds)."""
    m = _mission("navigated", "simulation.stop_time=12", *DRAG, *extra)
    assert m.drifter.model == "drag"
    run, ref = cosim.simulate(m, fmus), monolithic.simulate(m)
    other = _reference_hearing_true_motion(m)
    assert run.error is None and ref.error is None and other.error is None
    bound = 0.1 * m.controller.M * m.simulation.step
    w = m.wave
    x_bound = w.alpha * (np.pi / w.H) ** 2 * bound * m.simulation.stop_time
    dz = float(np.abs(np.asarray(run["z"]) - np.asarray(ref["z"])).max())
    dx = float(np.abs(np.asarray(run["x"]) - np.asarray(ref["x"])).max())
    effect = float(np.abs(np.asarray(other["z"]) - np.asarray(ref["z"])).max())
    assert dz < bound and dx < x_bound, (dz, dx, x_bound)
    assert effect > 5 * bound, effect


def test_a_sharded_run_hears_the_navigated_neighbours_as_one_process(fmus):
    """The neighbours' x_nav crosses the shards' boundary with the broadcast: the same records."""
    m = _mission("navigated", "simulation.stop_time=6", *LINKED)
    one, two = cosim.simulate(m, fmus), cosim.simulate(m, fmus, processes=2)
    assert one.error is None and two.error is None
    for name in ("x", "z", "u"):
        assert np.array_equal(np.asarray(one[name]), np.asarray(two[name])), name
