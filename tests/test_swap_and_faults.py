"""Swapping in FMUs the project did not build, and a master that survives their faults."""
import ctypes
import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from fault_outcome import fault_outcome

from orchestrator import cosim, mission, system
from orchestrator.faults import Fault
from orchestrator.master import Master

ROOT = pathlib.Path(__file__).resolve().parents[1]
FIG2 = ROOT / "examples" / "fig2_rendezvous.toml"
RENAMED_MAP = ('map = { u_water = "fx", w_water = "fz", px = "x", pz = "z", depth_H = "H", '
               'wave_alpha = "alpha", wave_k = "k", wave_omega = "omega", wave_phi = "phi" }')


def mission_with_ocean(tmp_path, fmu, extra="", overrides=()):
    path = tmp_path / "swapped.toml"
    path.write_text(FIG2.read_text() + f'\n[blocks.ocean]\nfmu = "{fmu}"\n{extra}\n')
    return mission.load(path, list(overrides))


@pytest.fixture(scope="module")
def ours(fmus):
    """Our wave_field with the flow held over the step, as it is with a probe without gradient."""
    m = mission.load(FIG2, ["simulation.coupling=held"])
    return cosim.simulate(m, fmus).summary()["meeting_point"]


@pytest.mark.parametrize("probe, extra", [("wave_probe", ""), ("wave_probe_renamed", RENAMED_MAP)])
def test_a_c_ocean_probe_gives_the_same_meeting_point(tmp_path, fmus, foreign_fmus, ours,
                                                      probe, extra):
    m = mission_with_ocean(tmp_path, foreign_fmus[probe], extra)
    run = cosim.simulate(m, fmus)
    assert run.error is None
    mp = run.summary()["meeting_point"]
    assert abs(mp["x"] - ours["x"]) < 0.01 and abs(mp["z"] - ours["z"]) < 0.01


def test_unmapped_renamed_probe_is_refused_naming_each_missing_variable(tmp_path, fmus, foreign_fmus):
    m = mission_with_ocean(tmp_path, foreign_fmus["wave_probe_renamed"])
    with pytest.raises(Exception) as err:
        cosim.simulate(m, fmus)
    lines = str(err.value).splitlines()
    assert {"x", "z", "fx", "fz"} == {line.split("variable ")[1].split(":")[0] for line in lines}


# the last record kept: step faults hit doStep at t = 1 s (t = 1 is recorded before it), output
# faults hit the reads at t = 1 s (before its record), the stall is seen at the 1.5 s record
LAST_RECORD = {"fault_getreal_error": 0.5, "fault_nan": 0.5, "fault_inf": 0.5}
FAULTS = {  # fault FMU -> what the one-line message must say (faults start at t = 1 s)
    "fault_discard": "doStep returned fmi2Discard at t=1 s",
    "fault_error": "doStep returned fmi2Error at t=1 s",
    "fault_fatal": "doStep returned fmi2Fatal at t=1 s",
    "fault_getreal_error": "fmi2GetReal returned fmi2Error at t=1 s",
    "fault_nan": "output fx = nan at t=1 s",
    "fault_inf": "output fx = inf at t=1 s",
    "fault_stall": "reports time 1 s after stepping to t=1.5 s",
    "raising_probe": "doStep returned fmi2Fatal at t=1 s",
}


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_a_faulting_block_stops_the_run_keeping_every_record(tmp_path, fmus, foreign_fmus, fault):
    text = FIG2.read_text().replace("stop_time = 1500.0", "stop_time = 4.0").replace(
        "record_interval = 1.0", "record_interval = 0.5")
    path = tmp_path / "faulty.toml"
    path.write_text(text + f'\n[blocks.ocean]\nfmu = "{foreign_fmus[fault]}"\n')
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(path), "--out",
                          str(out), "--fmu-dir", str(pathlib.Path(fmus["drifter"]).parent)],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert res.returncode == 1, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert FAULTS[fault] in lines[0] and "ocean" in lines[0], lines[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False and FAULTS[fault] in summary["error"]
    t = np.loadtxt(out / "trajectories.csv", delimiter=",", skiprows=1, ndmin=2)[:, 0]
    assert t[0] == 0.0 and t[-1] == LAST_RECORD.get(fault, 1.0)
    assert np.all(np.diff(t) > 0)


@pytest.mark.parametrize("fault", ["fault_error", "fault_fatal"])
def test_an_instance_is_never_called_after_error_or_fatal(tmp_path, fmus, foreign_fmus, fault):
    m = mission_with_ocean(tmp_path, foreign_fmus[fault], overrides=["simulation.stop_time=3"])
    blocks = cosim.blocks_for(m, fmus)
    master = Master(system.build(m), blocks)
    master.setup(0.0, 3.0)
    with pytest.raises(Fault) as err:
        master.run(0.1, 30, 5, lambda t, values: None)
    failed = master.instances[err.value.instance]
    assert failed.failed
    calls = []  # (FMI function, component) of every call made from now on, to any instance
    functions = failed.slave._functions  # one table shared by every instance of this FMU
    for name, fn in list(functions.items()):
        functions[name] = lambda *a, _n=name, _f=fn: calls.append((_n, a[0] if a else None)) or _f(*a)
    master.close()
    assert calls  # the healthy instances were terminated and freed through the same table
    ours = ctypes.c_void_p(failed.slave.component).value
    assert [n for n, comp in calls if ctypes.c_void_p(comp).value == ours] == []
    assert all(not live.alive for live in master.instances.values())


def test_inputs_whose_source_lacks_the_output_keep_their_start_value(tmp_path, fmus, foreign_fmus):
    """The C probe has no flow gradient and no sample stamps: their connections vanish and the
    vehicle's and controller's inputs keep the start values the FMUs declare (a stamp of -1e300
    says "no stamp"; the master must not overwrite it with 0, i.e. "sampled at t = 0 at x = 0")."""
    from fmpy import read_model_description

    m = mission_with_ocean(tmp_path, foreign_fmus["wave_probe"],
                           overrides=["simulation.stop_time=2"])
    master = Master(system.build(m), cosim.blocks_for(m, fmus))
    try:
        master.setup(0.0, 2.0)
        master.run(m.simulation.step, 5, 1, lambda t, values: None)
        for name, block in (("vehicle0", "drifter"), ("ctrl0", "controller")):
            live = master.instances[name]
            declared = {v.name: v for v in read_model_description(str(fmus[block])).modelVariables}
            for var in ("t_sample", "x_sample", "z_sample"):
                (value,) = live.slave.getReal([declared[var].valueReference])
                assert value == float(declared[var].start) == -1e300, (name, var, value)
                assert master.slot_of(name, var) is None, (name, var)  # never set
    finally:
        master.close()


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_a_fault_is_the_same_with_or_without_the_c_loop(tmp_path, fmus, foreign_fmus, fault,
                                                         monkeypatch):
    """The master's C loop (phase_calls.run_ops) against its calls phase by phase and its
    clocks read one by one: the same fault, message, place and FMU steps made (the failed
    call's own step not counted)."""
    from orchestrator import phase_calls

    def run(programs: bool):
        if not programs:
            monkeypatch.setattr(phase_calls, "ops_runner", lambda: None)
        m = mission_with_ocean(tmp_path, foreign_fmus[fault], overrides=["simulation.stop_time=2"])
        master = Master(system.build(m), cosim.blocks_for(m, fmus))

        def check(master):
            assert (master._programs is not None) == programs

        try:
            return fault_outcome(master, check)
        finally:
            monkeypatch.undo()

    with_c = run(True)
    assert FAULTS[fault] in with_c[0] and with_c[2] > 0
    assert run(False) == with_c
