"""trajectories.nc: a CF-1.11 trajectory file (discrete sampling geometry), streamed as the run goes.

The layout is CF's orthogonal multidimensional representation (section 9.3.1, Appendix H.4): all
drifters share the record times, so ``time(obs)`` is one-dimensional and every signal is
``(trajectory, obs)`` with ``obs`` unlimited; each chunk of records is appended along ``obs`` and
synced.  There is no longitude or latitude: ``x`` runs along the wave's propagation and ``z`` is
height above the surface (CF ``height``, positive up).  The mission that ran is a global attribute
(TOML), like the configuration that Parcels and OpenDrift store in theirs.
"""
from __future__ import annotations

import datetime as dt
import errno
from pathlib import Path

import numpy as np

from .. import __version__
from ..mission import Mission, to_toml
from ..results import SIGNALS

EPOCH = "1970-01-01 00:00:00"  #: missions carry no date: t = 0 is written as this epoch

#: CF attributes per signal; a standard_name only where CF has one that fits
ATTRIBUTES = {
    "x": dict(long_name="position along wave propagation", units="m", axis="X",
              coordinates="time"),
    "z": dict(standard_name="height", long_name="height above the sea surface (surface 0, "
              "bottom -H)", units="m", positive="up", axis="Z", coordinates="time"),
    "v": dict(long_name="drifter velocity along wave propagation (dx/dt)", units="m s-1",
              coordinates="time x z"),
    "u": dict(long_name="vertical velocity command relative to the water (controller output u)",
              units="m s-1", coordinates="time x z"),
    "w": dict(long_name="virtual target of the transformed depth cos(pi z / H) (law (9)/(14))",
              units="1", coordinates="time x z"),
    "e": dict(long_name="depth tracking error cos(pi z / H) - w", units="1",
              coordinates="time x z"),
    "phase": dict(long_name="mission phase of the drifter", units="1", coordinates="time x z",
                  flag_values=[-1, 0, 1, 2, 3, 4],
                  flag_meanings="failed estimate consensus rendezvous surface done"),
}


def _netcdf4():
    try:
        import netCDF4
    except ImportError:  # pragma: no cover - a dependency; one line if it is missing anyway
        from ..mission import MissionError

        raise MissionError("--format netcdf: needs the netCDF4 package (pip install netCDF4)") \
            from None
    return netCDF4


class NetCDFSink:
    """A Recorder sink writing DIR/trajectories.nc; ``close`` records how the run ended."""

    def __init__(self, path: Path, mission: Mission, source: str, command: str = "",
                 chunk_rows: int = 1024):
        _netcdf4()  # one line now if the package is missing
        self.path = Path(path)
        self.rows = 0
        self._ds = None
        self._args = (mission, source, command, chunk_rows)

    def _open(self) -> None:
        """Create the file: at the first records (a run refused at set-up leaves an earlier
        run's file alone)."""
        netCDF4 = _netcdf4()
        mission, source, command, chunk_rows = self._args
        n = len(mission.drifters)
        ds = self._ds = netCDF4.Dataset(self.path, "w", format="NETCDF4")
        now = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
        ds.setncatts({
            "Conventions": "CF-1.11",
            "featureType": "trajectory",
            "title": f"{mission.name}: underwater drifters in an internal wave ({source})",
            "source": f"drifters-cosim {__version__}: " + (
                "FMI 2.0 co-simulation (fmpy master, pythonfmu FMUs)" if source == "co-simulation"
                else "monolithic closed-loop reference (RK4)"),
            "history": f"{now} created by: {command or 'drifters'}",
            "references": "Coordinated rendezvous of underwater drifters in ocean internal waves",
            "date_created": now,
            "mission": to_toml(mission),
            "drifters_model": mission.drifter.model,
        })
        ds.createDimension("trajectory", n)
        ds.createDimension("obs", None)
        traj = ds.createVariable("trajectory", "i4", ("trajectory",))
        traj.setncatts({"cf_role": "trajectory_id",
                        "long_name": "drifter index in the mission ([[drifters]] order)"})
        traj[:] = np.arange(n, dtype=np.int32)
        time = ds.createVariable("time", "f8", ("obs",), chunksizes=(chunk_rows,))
        time.setncatts({"standard_name": "time", "long_name": "mission time t", "axis": "T",
                        "units": f"seconds since {EPOCH}", "calendar": "standard"})
        rows = max(1, min(chunk_rows, (4 << 20) // (8 * n)))  # chunks of at most 4 MiB
        self._vars = []
        for signal in SIGNALS:
            var = ds.createVariable(signal, "f8", ("trajectory", "obs"), chunksizes=(n, rows))
            var.setncatts(ATTRIBUTES[signal])
            self._vars.append(var)
        self._time = time
        ds.sync()

    def write(self, block: np.ndarray) -> None:
        from .writers import DiskFull, room_for

        if self._ds is None:
            self._open()
        # a chunk the disk cannot take is not begun: the file stays readable up to the last one
        room_for(self.path, 2 * block.nbytes + (64 << 10), self.path)
        a, b = self.rows, self.rows + len(block)
        try:
            self._time[a:b] = block[:, 0]
            for j, var in enumerate(self._vars):
                var[:, a:b] = block[:, 1 + j::len(SIGNALS)].T
            self._ds.sync()
        except RuntimeError as exc:  # HDF5's error, e.g. the disk filled up under us
            raise DiskFull(errno.EIO, f"cannot write ({exc})", str(self.path)) from None
        self.rows = b

    def discard(self) -> None:
        """The run never started: remove the file only if this sink made it."""
        if self._ds is not None:
            self._ds.close()
            self._ds = None
            self.path.unlink(missing_ok=True)

    def close(self, status: dict | None = None) -> None:
        status = status or {}
        if self._ds is None:
            if status.get("error") == "not started":
                return
            self._open()
        if status.get("error"):
            self._ds.setncattr("comment", f"run stopped early after {self.rows} records: "
                                          f"{status['error']}")
        self._ds.setncattr("completed", "false" if status.get("error") else "true")
        self._ds.close()
