"""The sea missions with every realistic disturbance (docs/sea.md, "Sea missions with every
disturbance"): each loads, names a source for its numbers, holds the physics its header claims
(the mode's frequency, the rotation, the 7 % lower N) and gets the go/no-go verdict the page
reports from `drifters gains`."""
import math
import pathlib
import re
import subprocess
import sys

import pytest

from fmus.model import modes
from orchestrator import cli, mission as mission_mod

ROOT = pathlib.Path(__file__).resolve().parents[1]
SEA = ROOT / "examples" / "sea"
MISSIONS = ("shelf_thermocline", "nwshelf", "deep_rotation")
M2 = 2 * math.pi / (12.4206 * 3600)  # rad/s
#: the sections whose numbers describe the sea and the vehicle (the simulation's are choices)
SEA_SECTIONS = ("site", "wave", "stratification", "current", "drifter", "link")


def _header(text):
    return "\n".join(line for line in text.splitlines() if line.startswith("#"))


def _section_keys(text):
    """(section, key) of every `key = number` line in SEA_SECTIONS."""
    section, out = None, []
    for line in text.splitlines():
        m = re.match(r"\[(\w+)\]", line)
        if m:
            section = m.group(1)
        m = re.match(r"(\w+)\s*=\s*[-\[0-9.]", line)
        if m and section in SEA_SECTIONS and m.group(1) not in ("seed", "phi"):
            out.append((section, m.group(1)))
    return out


@pytest.mark.parametrize("name", MISSIONS)
def test_each_sea_number_is_in_the_sources_header(name):
    text = (SEA / f"{name}.toml").read_text()
    head = _header(text)
    assert re.search(r"Sources?", head) and re.search(r"\((19|20)\d\d\)", head)
    assert "Where this leaves the real ocean" in head
    words = {"m2_amplitude": "M2", "s2_amplitude": "S2", "m2_direction": "along",
             "s2_direction": "along", "shear_period": "M2", "N_background": "background",
             "delta_rho": "delta_rho", "z_pycnocline": "depth", "thickness": "thickness",
             "p_good_bad": "Gilbert-Elliott", "p_bad_good": "Gilbert-Elliott",
             "loss_good": "Gilbert-Elliott", "loss_bad": "Gilbert-Elliott",
             "sound_speed_error": "0.3 %", "sound_speed": "1500", "packet_time": "packet",
             "guard_time": "guard", "latitude": "Site", "longitude": "Site", "heading": "heading",
             "pump_rate": "pump", "pump_efficiency": "efficiency", "u_max": "u_max", "tau": "tau",
             "volume": "volume", "H": "H =", "k": "wavelength", "amplitude": "mplitude",
             "N": "N", "z": "N", "shear": "shear"}
    for section, key in _section_keys(text):
        assert words[key] in head, f"{name}: {section}.{key} has no source in the header"


@pytest.mark.parametrize("name", MISSIONS)
def test_sea_mission_loads_with_a_float_a_site_and_the_shared_channel(name):
    m = mission_mod.load(SEA / f"{name}.toml")
    assert m.site is not None and m.stratification is not None and m.current is not None
    assert 0.05 <= m.drifter.u_max <= 0.1 and m.drifter.tau > 0 and m.drifter.pump_rate > 0
    assert m.link is not None and m.link.channel == "tdma"
    report = cli._gain_report(m)
    assert report["wave"]["density_contrast_kg_m3"] < cli.SEA_DENSITY_CONTRAST
    assert report["wave"]["nonlinearity"] < 1


def test_the_internal_tides_are_M2_with_the_rotation_of_their_latitude():
    """nwshelf's k and deep_rotation's N are chosen so the rotating mode 1 is M2."""
    for name, lat in (("nwshelf", -19.6), ("deep_rotation", 21.0)):
        m = mission_mod.load(SEA / f"{name}.toml")
        f = 2 * 7.2921159e-5 * math.sin(math.radians(lat))
        assert m.coriolis_f == pytest.approx(f, rel=1e-9)
        assert m.wave.omega == pytest.approx(M2, rel=1e-6)
    m = mission_mod.load(SEA / "deep_rotation.toml")
    H, k, f = m.wave.H, m.wave.k, m.coriolis_f
    N = math.sqrt(m.stratification.profile(H)(-H / 2))
    mz = math.pi / H
    # omega^2 = (N^2 k^2 + f^2 m^2) / (k^2 + m^2), written out
    assert math.sqrt((N * N * k * k + f * f * mz * mz) / (k * k + mz * mz)) == \
        pytest.approx(M2, rel=1e-9)
    # without rotation the same (k, omega) needs deep.toml's N, 7 % more
    N_flat = mission_mod.load(SEA / "deep.toml").wave.N
    assert 1 - N / N_flat == pytest.approx(0.072, abs=0.002)
    # and the same N without rotation gives a wave ~ 7 % slower than M2
    assert modes.Mode(m.stratification.profile(H), k, 0.0).omega < M2 * 0.95


@pytest.mark.parametrize("name, sets, verdict, no_go_line", [
    ("shelf_thermocline", [], "go", None),
    ("shelf_thermocline", ["--set", "mission.current_aware=false"], "NO-GO", "estimation"),
    ("nwshelf", [], "go", None),
    ("deep_rotation", [], "go", None),
])
def test_gains_verdict_is_the_one_docs_sea_reports(name, sets, verdict, no_go_line):
    res = subprocess.run([sys.executable, "-m", "orchestrator.cli", "gains",
                          str(SEA / f"{name}.toml"), *sets], capture_output=True, text=True,
                         cwd=ROOT)
    assert res.returncode == 0, res.stderr
    assert f"current: {verdict} " in res.stdout
    lines = [ln.strip() for ln in res.stdout.splitlines() if ln.strip().endswith("NO-GO")]
    assert [ln.split(":")[0] for ln in lines] == ([no_go_line] if no_go_line else [])


def test_thermocline_shelf_with_the_wave_given_meets_in_the_pycnocline():
    """The reference (~4 s): with the wave given (a mooring's), the tide, the shear, the lagged
    pumped float and the bursty TDMA channel, the fleet meets where the mode's d = 0 (inside the
    pycnocline, not at mid-depth) and surfaces."""
    from orchestrator import monolithic

    m = mission_mod.load(SEA / "shelf_thermocline.toml",
                         ["mission.estimate=false", "simulation.stop_time=3000"])
    s = monolithic.simulate(m).summary()
    assert s["error"] is None and s["surfaced"]
    zero = modes.Structure(modes.Mode(m.stratification.profile(m.wave.H), m.wave.k,
                                      m.coriolis_f)).z_of(0.0)
    assert s["meeting_point"]["z"] == pytest.approx(float(zero), abs=1.0)
    assert abs(s["meeting_point"]["z"] + m.wave.H / 2) > 10.0  # not mid-depth
    assert s["pump"]["total_energy_J"] > 0


@pytest.mark.slow
def test_thermocline_shelf_estimates_in_its_tide_meets_and_surfaces():
    """The reference (~30 s): the current-aware estimator in the shelf's tide (U/c up to 0.41,
    docs/estimation.md, "Estimation in a current"): the fixed-frame wave within the 1 % noise's
    tolerance (tests/test_go_no_go.py: 0.01 + noise), then met and surfaced together."""
    from orchestrator import monolithic

    m = mission_mod.load(SEA / "shelf_thermocline.toml", ["simulation.stop_time=10000"])
    s = monolithic.simulate(m).summary()
    assert s["error"] is None and s["surfaced"]
    for e in s["estimates"]:
        assert max(abs(e[n]) for n in ("k_rel_error", "omega_rel_error", "alpha_rel_error")) < 0.02
    assert s["surface_spread_m"] < m.simulation.tolerance


# --- the same missions with every disturbance on: the float's sensing and an LBL array -----------

#: each sea mission with [sensors] and [navigation] (docs/sea.md, "every disturbance on"), its
#: parent mission, and the keys the sensing file sets apart from the parent (with why)
SENSING = {
    # the readiness test compares filtered positions: a few filter sigmas per gap
    "shelf_thermocline_sensing_lbl": ("shelf_thermocline", {("simulation", "tolerance")}),
    "nwshelf_sensing": ("nwshelf", set()),
    "deep_rotation_sensing": ("deep_rotation", set()),
}
#: the keys whose sources the sensing files' headers must name (a word each)
SENSING_WORDS = {"depth_sigma": "repeatability", "depth_bias": "accuracy", "fz_sigma": "regression",
                 "fz_bias": "scale error", "surface_depth": "urfaced", "position_sigma": "fix",
                 "position_period": "every", "beacons": "transponders", "sound_speed_error": "0.3 %",
                 "timing_sigma": "0.1 ms", "max_range": "heard to", "outages": "outage",
                 "model_error": "model_error", "neighbours": "navigated"}


def _toml(name):
    import tomllib
    return tomllib.loads((SEA / f"{name}.toml").read_text())


@pytest.mark.parametrize("name", SENSING)
def test_sensing_file_is_its_mission_with_sensors_and_an_array(name):
    """Every section but [sensors] and [navigation] is the parent's, so the parent's sources and
    its measured rows stay the comparison (only the listed keys differ)."""
    parent, differ = SENSING[name]
    mine, theirs = _toml(name), _toml(parent)
    assert set(mine) - set(theirs) == {"sensors", "navigation"}
    for section, table in theirs.items():
        if section == "name":
            continue
        if isinstance(table, dict):
            for key in set(table) | set(mine[section]):
                if (section, key) not in differ:
                    assert mine[section].get(key) == table.get(key), f"{name}: {section}.{key}"
        else:
            assert mine[section] == table, f"{name}: {section}"
    head = _header((SEA / f"{name}.toml").read_text())
    for section in ("sensors", "navigation"):
        for key in mine[section]:
            if key not in ("seed", "sound_speed"):
                assert SENSING_WORDS[key] in head, f"{name}: {section}.{key} has no source"


@pytest.mark.parametrize("name", SENSING)
def test_sensing_file_measures_depth_fz_and_position_from_an_array_covering_the_fleet(name):
    m = mission_mod.load(SEA / f"{name}.toml")
    s, nav = m.sensors, m.navigation
    assert s.active and s.depth_sigma > 0 and s.fz_sigma > 0 and s.fz_bias > 0
    assert s.surface_depth is not None and s.depth_bias > -s.surface_depth
    # the pressure sensor's offset is 0.1 % of a full scale above the site's depth, not beyond it
    full_scale = abs(s.depth_bias) / 1e-3
    assert m.wave.H < full_scale <= 2 * m.wave.H
    assert s.depth_sigma == pytest.approx(1e-4 * full_scale, rel=1e-9)
    assert nav is not None and len(nav.beacons) >= 2 and nav.outages
    assert nav.sound_speed_error == pytest.approx(0.003)
    for d in m.drifters:  # every start hears at least two pingers
        heard = [b for b in nav.beacons if math.hypot(d.x - b[0], d.z - b[1]) <= nav.max_range]
        assert len(heard) >= 2, f"{name}: drifter at x = {d.x} hears {len(heard)} pingers"


@pytest.mark.parametrize("name", SENSING)
def test_sensing_files_gains_verdict_is_go_as_docs_sea_reports(name):
    res = subprocess.run([sys.executable, "-m", "orchestrator.cli", "gains",
                          str(SEA / f"{name}.toml")], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    assert "current: go " in res.stdout
    assert not [ln for ln in res.stdout.splitlines() if ln.strip().endswith("NO-GO")]


@pytest.mark.parametrize("name, stop", [("shelf_thermocline_sensing_lbl", 600.0),
                                        ("nwshelf_sensing", 3000.0),
                                        ("deep_rotation_sensing", 6000.0)])
def test_sensing_file_runs_with_measured_state(name, stop):
    """A short reference run (~1 s): the filtered fixes, measured depth and fz drive the fleet
    without error, and the measurement moves the run off the exact-state run of its parent."""
    from orchestrator import monolithic

    short = [f"simulation.stop_time={stop}"]
    m = mission_mod.load(SEA / f"{name}.toml", short)
    s = monolithic.simulate(m).summary()
    assert s["error"] is None and s["completed"]
    exact = monolithic.simulate(mission_mod.load(SEA / f"{SENSING[name][0]}.toml", short)).summary()
    moved = max(abs(a["z"] - b["z"]) for a, b in zip(s["drifters"], exact["drifters"]))
    assert moved > 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("name", SENSING)
def test_sensing_file_surfaces_together_on_seed_0(name):
    """The reference (3-15 s): with every disturbance on, seed 0 surfaces within the mission's
    tolerance (docs/sea.md, the rows "every disturbance on")."""
    from orchestrator import monolithic

    m = mission_mod.load(SEA / f"{name}.toml")
    s = monolithic.simulate(m).summary()
    assert s["error"] is None and s["surfaced"]
    assert s["surface_spread_m"] < m.simulation.tolerance


@pytest.mark.slow
def test_north_west_shelf_filter_without_the_tide_cancels_from_navigated_gaps_only():
    """The reference (~25 s): the navigation filter predicts with the wave alone; with the
    default model_error its velocity cannot follow the 0.27 m/s tide, alike on every drifter.
    Hearing the neighbours' navigated x the lag cancels from the gaps and the fleet surfaces
    together; hearing their true x each gap reads the own lag and the fleet does not surface in
    the 4 days (docs/sea.md, "Every disturbance on")."""
    from orchestrator import monolithic

    for neighbours, surfaces in (("navigated", True), ("exact", False)):
        m = mission_mod.load(SEA / "nwshelf_sensing.toml",
                             ["sensors.model_error=0.01", f'sensors.neighbours="{neighbours}"'])
        s = monolithic.simulate(m).summary()
        assert s["error"] is None and s["surfaced"] == surfaces, neighbours
        if surfaces:
            assert s["surface_spread_m"] < m.simulation.tolerance
