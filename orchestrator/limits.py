"""The size of a run, estimated before it starts; absurd sizes are refused unless --allow-long.

A step of 1e-9 s or a sweep of 1e10 points is valid TOML and every value may sit in its range, but
the run would never end (or its files would never fit).  The estimate uses the measured cost of the
master (docs/performance.md: ~10 us per FMU step) and of the reference; the limits are generous for
any mission of the paper and say what the run would cost, so the user can decide with
``--allow-long``.
"""
from __future__ import annotations

from dataclasses import dataclass

from .mission import Mission, MissionError

US_PER_FMU_STEP = 12.0  #: co-simulation, measured (docs/performance.md), rounded up
US_PER_REFERENCE_STEP = 40.0  #: one RK4 substep of the whole fleet, plus its share of the logic
BYTES_PER_VALUE = 14  #: a CSV cell ("%.10g" and the comma); the NetCDF file is smaller
MAX_WALL_S = 3600.0  #: a run estimated to take longer needs --allow-long
MAX_FILE_BYTES = 4 * 2**30  #: a trajectory file estimated larger needs --allow-long
MAX_SWEEP_MISSIONS = 10_000  #: a sweep of more missions needs --allow-long
HARD_SWEEP_MISSIONS = 1_000_000  #: built in memory before submission: never more than this


@dataclass(frozen=True)
class Work:
    steps: int  #: communication steps
    fmu_steps: int  #: doStep calls (co-simulation) or fleet RK4 substeps (reference)
    records: int
    file_bytes: int
    wall_s: float

    def text(self) -> str:
        return (f"{self.steps:.3g} steps, {self.fmu_steps:.3g} FMU steps, {self.records:.3g} "
                f"records (~{_size(self.file_bytes)}), ~{_duration(self.wall_s)}")


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} B"  # pragma: no cover


def _duration(s: float) -> str:
    if s < 120:
        return f"{s:.3g} s"
    if s < 7200:
        return f"{s / 60:.3g} min"
    if s < 2 * 86400:
        return f"{s / 3600:.3g} h"
    return f"{s / 86400:.3g} days"


def estimate(mission: Mission, reference: bool = False) -> Work:
    sim = mission.simulation
    n = len(mission.drifters)
    steps = sim.n_steps
    records = steps // sim.record_every + 1
    if reference:
        fmu_steps = steps * sim.reference_substeps
        wall = fmu_steps * US_PER_REFERENCE_STEP * (1 + n / 64) * 1e-6
    else:
        from .system import uses_links  # (system imports mission, which imports this lazily)

        # ocean, vehicle and controller per drifter, and a link per directed pair with [link]
        # or for a relative law's ranges
        fmu_steps = (3 * n + (2 * (n - 1) if uses_links(mission) else 0)) * steps
        wall = fmu_steps * US_PER_FMU_STEP * 1e-6
    file_bytes = records * (1 + 7 * n) * BYTES_PER_VALUE
    return Work(steps, fmu_steps, records, file_bytes, wall)


def check(mission: Mission, allow_long: bool = False, reference: bool = False) -> Work:
    """The mission's Work; MissionError with the estimate if it is beyond the limits."""
    work = estimate(mission, reference)
    if allow_long:
        return work
    if work.wall_s > MAX_WALL_S:
        raise MissionError(f"simulation: this run would take {work.text()} (limit "
                           f"{_duration(MAX_WALL_S)}); raise simulation.step or lower stop_time, "
                           f"or pass --allow-long")
    if work.file_bytes > MAX_FILE_BYTES:
        raise MissionError(f"simulation.record_interval: this run would record {work.text()} "
                           f"(limit {_size(MAX_FILE_BYTES)}); raise record_interval, or pass "
                           f"--allow-long")
    return work


def check_sweep_size(count: int, what: str, allow_long: bool = False) -> None:
    """Refuse a sweep of ``count`` missions before any is built."""
    if count > HARD_SWEEP_MISSIONS:
        raise MissionError(f"{what}: {count:.3g} missions (at most {HARD_SWEEP_MISSIONS:g}, "
                           f"built in memory before any starts)")
    if count > MAX_SWEEP_MISSIONS and not allow_long:
        raise MissionError(f"{what}: {count:.3g} missions (limit {MAX_SWEEP_MISSIONS:g}); "
                           f"pass --allow-long to run them")


def check_sweep_work(works: list[Work], what: str, workers: int, allow_long: bool = False) -> None:
    wall = sum(w.wall_s for w in works) / max(1, workers)
    if wall > MAX_WALL_S * 4 and not allow_long:
        steps = sum(w.fmu_steps for w in works)
        raise MissionError(f"{what}: {len(works)} missions, {steps:.3g} FMU steps, "
                           f"~{_duration(wall)} on {workers} workers (limit "
                           f"{_duration(4 * MAX_WALL_S)}); pass --allow-long to run them")


def markdown_lines() -> list[str]:
    return [f"a run estimated at more than {_duration(MAX_WALL_S)} (co-simulation: "
            f"{US_PER_FMU_STEP:g} us per FMU step, 3 FMU steps per drifter and step; reference: "
            f"{US_PER_REFERENCE_STEP:g} us per RK4 substep of a small fleet)",
            f"a trajectory file estimated larger than {_size(MAX_FILE_BYTES)} "
            f"({BYTES_PER_VALUE} bytes per CSV value)",
            f"a sweep of more than {MAX_SWEEP_MISSIONS:g} missions, or more than "
            f"{_duration(4 * MAX_WALL_S)} of work on its workers; never more than "
            f"{HARD_SWEEP_MISSIONS:g} missions"]
