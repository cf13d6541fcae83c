"""The FMI 3.0 build of the blocks (`drifters build --fmi 3`, orchestrator/fmi3_build.py,
fmus/native/fmi3.c): valid, simulated by fmpy, accepted by the contract, run by our master alone
and mixed with FMI 2.0 blocks, with the FMI 2.0 build's records bit for bit (same process, same
slave code: the two builds differ only in the C entry points and the description)."""
from __future__ import annotations

import pathlib
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from fmpy.fmi1 import FMICallException
from fault_outcome import fault_outcome
from fmu_surgery import altered

from orchestrator import api, build, contract, fmi3_build
from orchestrator.mission import load

ROOT = pathlib.Path(__file__).resolve().parents[1]
FIG2 = ROOT / "examples" / "fig2.toml"
FIG2_LINKS = ROOT / "examples" / "fig2_links.toml"


@pytest.fixture(scope="session")
def fmus3(fmus, tmp_path_factory) -> dict:
    """block -> FMI 3.0 FMU, made from the session's fresh FMI 2.0 builds (every block)."""
    folder = pathlib.Path(fmus["wave_field"]).parent
    fmi2 = {b: build.fmu_path(b, folder) for b in build.ALL_BLOCKS}
    out = tmp_path_factory.mktemp("fmus3")
    fmi3_build.build(fmi2, out)
    return {b: build.fmu_path(b, out) for b in build.ALL_BLOCKS}


@pytest.fixture(scope="session")
def fmus2_all(fmus) -> dict:
    folder = pathlib.Path(fmus["wave_field"]).parent
    return {b: build.fmu_path(b, folder) for b in build.ALL_BLOCKS}


def _description(path) -> bytes:
    with zipfile.ZipFile(path) as z:
        return z.read("modelDescription.xml")


@pytest.mark.parametrize("block", sorted(build.ALL_BLOCKS))
def test_each_block_is_a_valid_fmi3_fmu_that_fmpy_simulates_as_its_fmi2_twin(block, fmus3,
                                                                              fmus2_all):
    from fmpy import read_model_description, simulate_fmu
    from fmpy.validation import validate_fmu

    path = fmus3[block]
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.fmiVersion == "3.0" and md.coSimulation is not None
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    types = {v.type for v in md.modelVariables}
    assert "Float64" in types and not types & {"Real", "Integer"}
    assert [v.name for v in md.modelVariables if v.causality == "independent"] == ["time"]
    two = read_model_description(str(fmus2_all[block]))
    assert [o.variable.name for o in md.outputs] == [o.variable.name for o in two.outputs]
    units = {v.name: v.unit for v in two.modelVariables}
    assert {v.name: v.unit for v in md.modelVariables if v.name != "time"} == units
    exp = md.defaultExperiment
    result3 = simulate_fmu(str(path))  # its DefaultExperiment
    result2 = simulate_fmu(str(fmus2_all[block]))
    assert len(result3) == round((float(exp.stopTime) - float(exp.startTime)) /
                                 float(exp.stepSize)) + 1
    assert result3.dtype.names == result2.dtype.names
    for name in result3.dtype.names:  # same slave, same calls: the same numbers
        assert np.array_equal(result3[name], result2[name], equal_nan=True), name


@pytest.mark.parametrize("block", sorted(build.ALL_BLOCKS))
def test_the_contract_accepts_every_fmi3_block_in_its_role(block, fmus3):
    from orchestrator.system import BLOCK_ROLE

    assert contract.check(fmus3[block], BLOCK_ROLE[build.ALL_BLOCKS[block]]) == []


def _run_cli(mission, out, fmu_dir):
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(mission), "--out",
                           str(out), "--fmu-dir", str(fmu_dir), "--no-plots"],
                          capture_output=True, text=True, cwd=ROOT)


BROKEN3 = {
    "no binary": ({"drop": lambda n: n.startswith("binaries/x86_64-linux/")},
                  "no binary for this platform (binaries/x86_64-linux/WaveField.so missing)"),
    "Float32 output": ({"edit": lambda x: x.replace('<Float64 name="fz"', '<Float32 name="fz"')},
                       "variable fz: type Float32, expected Real"),
}


@pytest.mark.parametrize("case", sorted(BROKEN3))
def test_a_broken_fmi3_block_is_refused_with_one_line(case, tmp_path, fmus, fmus3):
    change, expected = BROKEN3[case]
    bad = altered(fmus3["wave_field"], tmp_path / "ocean.fmu", **change)
    text = FIG2.read_text().replace("stop_time = 3000.0", "stop_time = 2.0")
    mission = tmp_path / "m.toml"
    mission.write_text(text + f'\n[blocks.ocean]\nfmu = "{bad}"\n')
    res = _run_cli(mission, tmp_path / "out", pathlib.Path(fmus["drifter"]).parent)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], res.stderr
    assert lines[0].startswith("drifters: error: wave_field block ocean.fmu: "), res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "out" / "trajectories.csv").exists()


def _records(mission_file, fmus: dict, out: pathlib.Path, stop: float) -> bytes:
    text = mission_file.read_text().replace("stop_time = 3000.0", f"stop_time = {stop}")
    path = out.with_suffix(".toml")
    path.write_text(text)
    api.run(load(path), out=out, fmus=fmus)
    return (out / "trajectories.csv").read_bytes()


def _mixed(fmus2: dict, fmus3: dict, third: set) -> dict:
    return {b: (fmus3 if b in third else fmus2)[b] for b in build.BLOCKS}


def test_fig2_on_fmi3_blocks_gives_the_fmi2_records_bit_for_bit(tmp_path, fmus2_all, fmus3):
    two = _records(FIG2, _mixed(fmus2_all, fmus3, set()), tmp_path / "two", 120.0)
    three = _records(FIG2, _mixed(fmus2_all, fmus3, set(build.BLOCKS)), tmp_path / "three", 120.0)
    assert len(two.splitlines()) > 100
    assert three == two


@pytest.mark.parametrize("third", [{"wave_field"}, {"drifter", "controller"}, {"link"},
                                   {"wave_field", "drifter", "controller"}],
                         ids=["fmi3-ocean", "fmi3-vehicles-controllers", "fmi3-links",
                              "fmi2-links-only"])
def test_systems_mixing_fmi2_and_fmi3_blocks_give_the_fmi2_records(third, tmp_path, fmus2_all,
                                                                   fmus3):
    """With links: their flags (Boolean) and counts (Integer) cross between the versions."""
    two = _records(FIG2_LINKS, _mixed(fmus2_all, fmus3, set()), tmp_path / "two", 60.0)
    mixed = _records(FIG2_LINKS, _mixed(fmus2_all, fmus3, third), tmp_path / "mixed", 60.0)
    assert len(two.splitlines()) > 50
    assert mixed == two


def _instance(path, tmp_path, name):
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(path))
    unzipped = extract(str(path), unzipdir=str(tmp_path / name))
    slave = FMU3Slave(guid=md.guid, unzipDirectory=unzipped, instanceName=name,
                      modelIdentifier=md.coSimulation.modelIdentifier)
    slave.instantiate()
    slave.enterInitializationMode(startTime=0.0, stopTime=100.0)
    slave.exitInitializationMode()
    refs = {v.name: v.valueReference for v in md.modelVariables}
    return slave, refs


def test_an_fmi3_block_state_round_trips_and_another_block_refuses_it(tmp_path, fmus3):
    """Serialized at t = 5 s, restored after 5 s more: the next steps repeat bit for bit."""
    slave, refs = _instance(fmus3["drifter"], tmp_path, "d")
    outputs = [refs[n] for n in ("x", "z", "v", "a")]
    slave.setFloat64([refs["fz"], refs["u"]], [0.3, -0.1])
    t, h = 0.0, 0.1
    for _ in range(50):
        slave.doStep(t, h)
        t += h
    state = slave.serializeFMUState(slave.getFMUState())

    def steps(t):
        seen = []
        for _ in range(30):
            slave.doStep(t, h)
            t += h
            seen.append(slave.getFloat64(outputs))
        return seen

    first = steps(t)
    restored = slave.deserializeFMUState(state)
    slave.setFMUState(restored)
    again = steps(t)
    assert first == again and first[0] != first[-1]
    other, _ = _instance(fmus3["wave_field"], tmp_path, "w")
    with pytest.raises(FMICallException, match="status 3"):  # fmi3Error, the instance intact
        other.deserializeFMUState(state)
    other.doStep(0.0, h)
    slave.terminate()
    slave.freeInstance()
    other.terminate()
    other.freeInstance()


def test_the_ssp_export_of_fmi3_blocks_validates_and_fmpy_ssp_cannot_load_them(tmp_path, fmus3):
    """docs/ssp.md: fmpy 0.3.32's simulate_ssp makes every component an FMU2Slave."""
    from orchestrator import fmu_archive, ssp, ssp_tools

    mission = load(ROOT / "examples" / "fig2_rendezvous.toml")
    archive = ssp.export(mission, tmp_path / "ssp", {b: fmus3[b] for b in build.BLOCKS})
    assert ssp.validate(ssp.read_ssd(archive)) == []
    with zipfile.ZipFile(archive) as z:
        components = [n for n in z.namelist() if n.endswith(".fmu")]
        for name in components:
            z.extract(name, tmp_path / "parts")
    assert components and all(fmu_archive.fmi_version(tmp_path / "parts" / n) == "3.0"
                              for n in components)
    with pytest.raises(Exception, match=r"Cannot find shared library .*binaries/linux64/"):
        ssp_tools.run_fmpy(archive, 0.1, 1.0)


def _master_run(mission_file, fmus: dict, stop: float, monkeypatch, c_loop: bool):
    """(records, FMU steps, the kinds of the C loop's ops) of a run on ``fmus`` with the C loop
    or with every call made by Python one by one (as tests/test_phase_calls.py forces it)."""
    from orchestrator import phase_calls, system
    from orchestrator.master import Master

    if not c_loop:
        monkeypatch.setattr(phase_calls, "ops_runner", lambda: None)
        monkeypatch.setattr(phase_calls, "batch", lambda calls: None)
    m = load(mission_file, [f"simulation.stop_time={stop}"])
    master = Master(system.build(m), fmus)
    rows = []
    try:
        master.setup(0.0, stop)
        assert (master._programs is not None) == c_loop
        kinds = {kind for kind, _, _ in master._programs[3][1]} if c_loop else set()
        master.run(m.simulation.step, m.simulation.n_steps, m.simulation.record_every,
                   lambda t, values: rows.append((t, {k: v.copy() for k, v in values.items()})))
    finally:
        master.close()
        monkeypatch.undo()
    return rows, master.steps_done, kinds


@pytest.mark.parametrize("third", [set(build.BLOCKS), {"wave_field"}, {"drifter", "link"}],
                         ids=["fmi3", "fmi3-ocean", "fmi3-vehicles-links"])
def test_the_c_loop_makes_the_fmi3_calls_and_records_the_bits_of_python_s(third, fmus2_all,
                                                                          fmus3, monkeypatch):
    """No phase of FMI 3.0 calls left to Python (its Float64 gets, sets and doSteps are C's;
    the links' typed calls, made when due, stay Python's), and the records, typed ones
    included, are the bits of the calls made one by one by Python (same process)."""
    if not _c_loop_here():
        pytest.skip("no gcc: the master's C loop is not compiled here")
    fmus = _mixed(fmus2_all, fmus3, third)
    rows, steps, kinds = _master_run(FIG2_LINKS, fmus, 40.0, monkeypatch, True)
    python, python_steps, _ = _master_run(FIG2_LINKS, fmus, 40.0, monkeypatch, False)
    assert "phase" not in kinds and "call" in kinds and "typed" in kinds
    assert steps == python_steps > 0 and len(rows) == len(python) > 10
    for (t, a), (u, b) in zip(rows, python):
        assert t == u and a.keys() == b.keys()
        for key in a:
            assert a[key].tobytes() == b[key].tobytes(), (t, key)


def _c_loop_here() -> bool:
    from orchestrator import phase_calls

    return phase_calls.ops_runner() is not None


@pytest.fixture(scope="module")
def raising_probes(fmus, tmp_path_factory) -> dict:
    """fmi -> a pythonfmu ocean probe not of this project whose do_step raises from t = 1 s
    (tests/foreign/raising_probe.py), as built (FMI 2.0) and made FMI 3.0 (``fmi3_build``)."""
    from orchestrator import export_library
    from tests.foreign import build_fmu

    out = tmp_path_factory.mktemp("raising")
    probe = build_fmu.build_raising_probe(out)
    lib = export_library.library(fmi=3)
    if lib is None:
        pytest.skip("no FMI 3.0 export library here")
    return {2: probe, 3: fmi3_build.convert(probe, out / "fmi3" / "raising_probe.fmu", lib)}


@pytest.mark.parametrize("others", [2, 3], ids=["fmi2-blocks", "fmi3-blocks"])
def test_a_failed_fmi3_call_is_the_same_fault_with_or_without_the_c_loop(
        others, raising_probes, fmus2_all, fmus3, tmp_path, monkeypatch):
    """The FMI 3.0 probe's fmi3DoStep fails at t = 1 s, among FMI 2.0 or FMI 3.0 blocks: the
    fault (message, place, FMU steps made, instances never called again) is the one without
    the C loop, and the one the FMI 2.0 probe gives."""
    from orchestrator import cosim, phase_calls, system
    from orchestrator.master import Master

    if not _c_loop_here():
        pytest.skip("no gcc: the master's C loop is not compiled here")

    def run(version: int, c_loop: bool):
        probe = raising_probes[version]
        if not c_loop:
            monkeypatch.setattr(phase_calls, "ops_runner", lambda: None)
            monkeypatch.setattr(phase_calls, "batch", lambda calls: None)
        path = tmp_path / f"probe{version}.toml"
        path.write_text((ROOT / "examples" / "fig2_rendezvous.toml").read_text()
                        + f'\n[blocks.ocean]\nfmu = "{probe}"\n')
        m = load(path, ["simulation.stop_time=2"])
        blocks = {b: (fmus3 if others == 3 else fmus2_all)[b] for b in build.BLOCKS}
        master = Master(system.build(m), cosim.blocks_for(m, blocks))

        def check(master):
            assert (master._programs is not None) == c_loop
            assert {image.fmi for image in master.images.values()} == {version, others}
            assert {i.fmi for n, i in master.instances.items() if n.startswith("ocean")} \
                == {version}

        try:
            return fault_outcome(master, check)
        finally:
            monkeypatch.undo()

    with_c = run(3, True)
    assert "ocean0: doStep returned fmi3Fatal at t=1 s" in with_c[0] and with_c[2] > 0
    assert with_c[3] == ["ocean0"]
    assert run(3, False) == with_c
    fmi2 = run(2, True)  # the FMI 2.0 probe: the same fault in its own standard's words
    assert fmi2 == (with_c[0].replace("fmi3Fatal", "fmi2Fatal"), *with_c[1:])
