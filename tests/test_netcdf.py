"""`--format netcdf`: a CF-1.11 trajectory file holding the same numbers as trajectories.csv."""
import pathlib
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from orchestrator import mission
from orchestrator.observers.writers import read_csv
from orchestrator.results import SIGNALS

xr = pytest.importorskip("xarray")

ROOT = pathlib.Path(__file__).resolve().parents[1]
FIG2 = ROOT / "examples" / "fig2.toml"
SHORT = ["--set", "simulation.stop_time=40", "--set", "simulation.record_interval=0.5"]


def drifters(*args):
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=ROOT)


@pytest.fixture(scope="module")
def both(tmp_path_factory, fmus):
    fmu_dir = pathlib.Path(fmus["drifter"]).parent
    out = {}
    for fmt in ("csv", "netcdf"):
        out[fmt] = tmp_path_factory.mktemp(fmt)
        res = drifters("run", FIG2, "--out", out[fmt], "--fmu-dir", fmu_dir, "--format", fmt,
                       *SHORT)
        assert res.returncode == 0, res.stderr
    return out


def test_netcdf_and_csv_hold_the_same_records(both):
    table = read_csv(both["csv"] / "trajectories.csv")
    assert not (both["csv"] / "trajectories.nc").exists()
    assert not (both["netcdf"] / "trajectories.csv").exists()
    with xr.open_dataset(both["netcdf"] / "trajectories.nc", decode_times=False) as ds:
        assert dict(ds.sizes) == {"trajectory": 4, "obs": 81}
        np.testing.assert_array_equal(ds["time"].values, table["t"])
        for s in SIGNALS:
            assert ds[s].dims == ("trajectory", "obs")
            for i in range(4):  # the CSV keeps 10 significant digits
                np.testing.assert_allclose(ds[s].values[i], table[f"{s}{i}"], rtol=1e-9,
                                           atol=1e-12)


def test_netcdf_follows_the_cf_trajectory_conventions(both):
    with xr.open_dataset(both["netcdf"] / "trajectories.nc", decode_times=False) as ds:
        a = ds.attrs
        assert a["Conventions"] == "CF-1.11" and a["featureType"] == "trajectory"
        for key in ("title", "source", "history"):
            assert a[key]
        assert "drifters run" in a["history"]
        assert ds["trajectory"].attrs["cf_role"] == "trajectory_id"
        assert list(ds["trajectory"].values) == [0, 1, 2, 3]
        t = ds["time"].attrs
        assert t["units"] == "seconds since 1970-01-01 00:00:00" and t["calendar"] == "standard"
        assert t["standard_name"] == "time"
        z = ds["z"].attrs
        assert (z["standard_name"], z["positive"], z["axis"], z["units"]) == ("height", "up", "Z", "m")
        x = ds["x"].attrs
        assert x["long_name"] == "position along wave propagation" and x["units"] == "m"
        for s in SIGNALS:
            assert ds[s].attrs["units"] and (ds[s].attrs.get("standard_name")
                                             or ds[s].attrs["long_name"])
        # the mission that ran, as TOML: reads back to the same Mission
        ran = mission.from_table(tomllib.loads(a["mission"]))
        assert ran == mission.load(FIG2, [SHORT[1], SHORT[3]])
    with xr.open_dataset(both["netcdf"] / "trajectories.nc") as ds:  # times decode as CF times
        assert str(ds["time"].values[1]) .startswith("1970-01-01T00:00:00.5")


def test_the_reference_writes_netcdf_too(tmp_path):
    res = drifters("reference", FIG2, "--out", tmp_path, "--format", "netcdf",
                   "--set", "simulation.stop_time=5")
    assert res.returncode == 0, res.stderr
    with xr.open_dataset(tmp_path / "trajectories.nc", decode_times=False) as ds:
        assert ds.sizes["obs"] == 6 and "reference" in ds.attrs["source"]
