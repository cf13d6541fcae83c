"""Mission files (TOML) -> a validated, immutable Mission; one clear error per bad key.

Every number a run uses comes from here; nothing downstream re-reads the file.  ``--set
section.key=value`` overrides are applied to the parsed table before validation, so they are
checked exactly like the file.
"""
from __future__ import annotations

import json
import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from fmus.model import vehicle
from .site import Site, SiteError, parse_metadata, parse_site


class MissionError(ValueError):
    """A mission that cannot run; the message names the key (``section.key: what is wrong``)."""


@dataclass(frozen=True)
class Wave:
    H: float = 100.0  #: water depth [m]
    alpha: float = 10.0  #: ordering parameter, proportional to the wave amplitude [m^2/s]
    k: float = 2 * math.pi / 50  #: wavenumber [rad/m]
    omega: float = 2 * math.pi / 50  #: frequency [rad/s]
    phi: float = 0.0  #: initial phase [rad]


@dataclass(frozen=True)
class DrifterModel:
    model: str = "lagrangian"  #: "lagrangian" (3) or "drag" (2)
    cd_over_m: float = 0.0  #: drag parameter over mass [1/s], drag model only

    @property
    def model_id(self) -> int:
        return vehicle.MODELS[self.model]


@dataclass(frozen=True)
class Controller:
    A: float = 0.5  #: virtual-law magnitude, < 1/(1 + epsilon)
    C: float = 0.45  #: depth-law convergence rate [1/s]
    M: float = 20.0  #: bound on the depth-rate command [m/s]
    epsilon: float = 0.1  #: margin of the theorems' conditions


REFERENCE_CONTROL = ("sampled", "continuous")
COUPLING = ("extrapolated", "held")


@dataclass(frozen=True)
class Simulation:
    step: float = 0.1  #: communication step [s]
    stop_time: float = 1500.0  #: [s]
    record_interval: float = 1.0  #: [s], rounded to a whole number of steps
    tolerance: float = 0.05  #: spread [m] below which the drifters count as met
    reference_substeps: int = 1  #: RK4 steps of the monolithic reference per communication step
    #: how the reference closes the loop: "sampled" holds each drifter's commands over the
    #: communication step (as the controller FMU does), "continuous" re-evaluates them at every
    #: RK4 stage (the paper's continuous-time loop); docs/math.md
    reference_control: str = "sampled"
    #: how each vehicle sees the water over a step: "extrapolated" along its path with the flow's
    #: gradient (second order, when both blocks have it) or "held" (zero-order hold, first order)
    coupling: str = "extrapolated"

    @property
    def n_steps(self) -> int:
        return int(round(self.stop_time / self.step))

    @property
    def record_every(self) -> int:
        return max(1, int(round(self.record_interval / self.step)))


@dataclass(frozen=True)
class Plan:
    """``[mission]``: which phases run, and how the drifters estimate and surface."""
    estimate: bool = True  #: estimate the wave first (False: the controllers are given the truth)
    surface: bool = True  #: surface together once met (False: rendezvous until stop_time)
    dwell_time: float = 60.0  #: a drifter is ready once met for this long [s]
    noise: float = 0.0  #: measurement noise, a fraction of each signal's scale (docs/estimation.md)
    seed: int = 0  #: seed of the noise
    z1: float | None = None  #: first estimation depth [m] (default: the estimator chooses)
    z2: float | None = None  #: second estimation depth [m]


@dataclass(frozen=True)
class Start:
    x: float
    z: float
    v: float = 0.0


@dataclass(frozen=True)
class BlockSpec:
    """A swapped-in FMU for one role (``[blocks.ocean]``, ``[blocks.vehicle]``, ``[blocks.controller]``)."""
    fmu: Path
    map: tuple[tuple[str, str], ...] = ()  #: (FMU variable name, contract name)
    parameters: tuple[tuple[str, object], ...] = ()  #: (FMU parameter name, start value)


BLOCK_ROLES = ("ocean", "vehicle", "controller")


@dataclass(frozen=True)
class Mission:
    wave: Wave = field(default_factory=Wave)
    drifter: DrifterModel = field(default_factory=DrifterModel)
    controller: Controller = field(default_factory=Controller)
    simulation: Simulation = field(default_factory=Simulation)
    plan: Plan = field(default_factory=Plan)
    drifters: tuple[Start, ...] = ()
    name: str = "mission"
    blocks: tuple[tuple[str, BlockSpec], ...] = ()  #: (role, spec) for swapped-in FMUs
    site: Site | None = None  #: ``[site]``: where x = 0 is and when t = 0 is (orchestrator/site.py)
    metadata: tuple[tuple[str, str], ...] = ()  #: ``[metadata]``: ACDD attributes of the NetCDF file

    @property
    def order(self) -> list[int]:
        """Drifter indices sorted by initial x: the line graph's order (ERRATA 8)."""
        return sorted(range(len(self.drifters)), key=lambda i: (self.drifters[i].x, i))

    def with_step(self, step: float) -> "Mission":
        return replace(self, simulation=replace(self.simulation, step=step))


_SECTIONS = {"wave": Wave, "drifter": DrifterModel, "controller": Controller,
             "simulation": Simulation, "mission": Plan}
_FIELDS = {"mission": "plan"}  # section name -> Mission field, where they differ
_TOP_LEVEL = set(_SECTIONS) | {"drifters", "name", "blocks", "site", "metadata"}
_FREE_SECTIONS = ("site", "metadata")  #: parsed by orchestrator/site.py, overridable too


def _number(section: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MissionError(f"{section}.{key}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise MissionError(f"{section}.{key}: must be finite, got {value!r}")
    return value


def _section(name: str, table) -> object:
    cls = _SECTIONS[name]
    if not isinstance(table, dict):
        raise MissionError(f"{name}: expected a table [{name}], got {table!r}")
    defaults = cls()
    values = {}
    for key, value in table.items():
        if not hasattr(defaults, key) or key.startswith("_"):
            known = ", ".join(f.name for f in cls.__dataclass_fields__.values())
            raise MissionError(f"{name}.{key}: unknown key (known: {known})")
        default = getattr(defaults, key)
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise MissionError(f"{name}.{key}: expected true or false, got {value!r}")
            values[key] = value
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise MissionError(f"{name}.{key}: expected a string, got {value!r}")
            values[key] = value
        elif isinstance(default, int) and not isinstance(default, bool):
            if isinstance(value, bool) or not isinstance(value, int):
                raise MissionError(f"{name}.{key}: expected an integer, got {value!r}")
            values[key] = value
        else:
            values[key] = _number(name, key, value)
    return cls(**values)


def _positive(section: str, obj, *keys: str) -> None:
    for key in keys:
        if not getattr(obj, key) > 0:
            raise MissionError(f"{section}.{key}: must be > 0, got {getattr(obj, key)!r}")


def _validate(m: Mission) -> None:
    _positive("wave", m.wave, "H", "k", "omega")
    if m.drifter.model not in vehicle.MODELS:
        raise MissionError(f"drifter.model: expected one of {sorted(vehicle.MODELS)}, "
                           f"got {m.drifter.model!r}")
    if m.drifter.model == "drag" and not m.drifter.cd_over_m > 0:
        raise MissionError(f"drifter.cd_over_m: the drag model needs cd_over_m > 0, "
                           f"got {m.drifter.cd_over_m!r}")
    if m.drifter.cd_over_m < 0:
        raise MissionError(f"drifter.cd_over_m: must be >= 0, got {m.drifter.cd_over_m!r}")
    _positive("controller", m.controller, "A", "C", "M", "epsilon")
    if m.controller.A * (1 + m.controller.epsilon) >= 1:
        raise MissionError(f"controller.A: must be < 1/(1 + epsilon) = "
                           f"{1 / (1 + m.controller.epsilon):.4g} so |w| < 1 (ERRATA 7), "
                           f"got {m.controller.A!r}")
    s = m.simulation
    _positive("simulation", s, "step", "stop_time", "record_interval", "tolerance",
              "reference_substeps")
    if s.reference_control not in REFERENCE_CONTROL:
        raise MissionError(f"simulation.reference_control: expected one of "
                           f"{list(REFERENCE_CONTROL)}, got {s.reference_control!r}")
    if s.coupling not in COUPLING:
        raise MissionError(f"simulation.coupling: expected one of {list(COUPLING)}, "
                           f"got {s.coupling!r}")
    if s.step > s.stop_time:
        raise MissionError(f"simulation.step: larger than stop_time ({s.step} > {s.stop_time})")
    p = m.plan
    if p.noise < 0:
        raise MissionError(f"mission.noise: must be >= 0, got {p.noise!r}")
    if not p.dwell_time > 0:
        raise MissionError(f"mission.dwell_time: must be > 0, got {p.dwell_time!r}")
    for key in ("z1", "z2"):
        z = getattr(p, key)
        if z is not None and not -m.wave.H < z < 0:
            raise MissionError(f"mission.{key}: estimation depth must lie inside the water column "
                               f"(-H, 0) = ({-m.wave.H:g}, 0), got {z!r}")
        if z is not None and abs(math.cos(math.pi * z / m.wave.H)) < 1e-9:
            raise MissionError(f"mission.{key}: mid-depth has no horizontal flow to time, got {z!r}")
    if p.z1 is not None and p.z2 is not None and \
            abs(math.cos(math.pi * p.z1 / m.wave.H) ** 2 - math.cos(math.pi * p.z2 / m.wave.H) ** 2) < 1e-6:
        raise MissionError(f"mission.z2: must differ from z1 (and from its mirror image about "
                           f"mid-depth, -H - z1), got z1 = {p.z1!r}, z2 = {p.z2!r}")
    if len(m.drifters) < 2:
        raise MissionError(f"drifters: a rendezvous needs at least 2 [[drifters]], "
                           f"got {len(m.drifters)}")
    for i, d in enumerate(m.drifters):
        if not -m.wave.H <= d.z <= 0:
            raise MissionError(f"drifters[{i}].z: must lie in the water column [-H, 0] = "
                               f"[{-m.wave.H:g}, 0], got {d.z!r}")


def _drifters(rows) -> tuple[Start, ...]:
    if not isinstance(rows, list):
        raise MissionError("drifters: expected an array of tables [[drifters]]")
    out = []
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            raise MissionError(f"drifters[{i}]: expected a table with x, z (and v)")
        for key in row:
            if key not in ("x", "z", "v"):
                raise MissionError(f"drifters[{i}].{key}: unknown key (known: x, z, v)")
        for key in ("x", "z"):
            if key not in row:
                raise MissionError(f"drifters[{i}].{key}: missing")
        out.append(Start(**{k: _number(f"drifters[{i}]", k, v) for k, v in row.items()}))
    return tuple(out)


def _block_fmu(where: str, name: str, base: Path) -> Path:
    """A path to an FMU file (relative to the mission), or one of this project's block names (its
    path in build/fmus; parsing builds nothing: the run builds it if needed, cosim.blocks_for)."""
    from . import build

    if not name.endswith(".fmu") and name in build.ALL_BLOCKS:
        return build.fmu_path(name)
    fmu = (base / name).resolve()
    if not fmu.is_file():
        raise MissionError(f"{where}.fmu: no such file {fmu} (project blocks: "
                           f"{', '.join(build.ALL_BLOCKS)})")
    return fmu


def _blocks(table, base: Path) -> tuple[tuple[str, BlockSpec], ...]:
    if not isinstance(table, dict):
        raise MissionError("blocks: expected tables [blocks.ocean], [blocks.vehicle], ...")
    out = []
    for role, spec in table.items():
        where = f"blocks.{role}"
        if role not in BLOCK_ROLES:
            raise MissionError(f"{where}: unknown role (known: {', '.join(BLOCK_ROLES)})")
        if not isinstance(spec, dict):
            raise MissionError(f"{where}: expected a table")
        for key in spec:
            if key not in ("fmu", "map", "parameters"):
                raise MissionError(f"{where}.{key}: unknown key (known: fmu, map, parameters)")
        if not isinstance(spec.get("fmu"), str):
            raise MissionError(f"{where}.fmu: expected the path of an FMU file or a project "
                               f"block name")
        fmu = _block_fmu(where, spec["fmu"], base)
        mapping = spec.get("map", {})
        if not isinstance(mapping, dict) or not all(isinstance(v, str) for v in mapping.values()):
            raise MissionError(f"{where}.map: expected {{ fmu_name = \"contract_name\", ... }}")
        params = spec.get("parameters", {})
        if not isinstance(params, dict):
            raise MissionError(f"{where}.parameters: expected {{ name = value, ... }}")
        for name, value in params.items():
            if not isinstance(value, (bool, int, float)):
                raise MissionError(f"{where}.parameters.{name}: expected a number or boolean, "
                                   f"got {value!r}")
        out.append((role, BlockSpec(fmu, tuple(mapping.items()), tuple(params.items()))))
    return tuple(out)


def parse_override(text: str) -> tuple[str, object]:
    """'section.key=value' -> ('section.key', value); value is TOML, else a plain string."""
    if "=" not in text:
        raise MissionError(f"--set {text}: expected section.key=value")
    path, raw = text.split("=", 1)
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return path.strip(), value


_DRIFTER_KEY = re.compile(r"drifters\[(\d+)\]\.(\w+)")


def apply_override(table: dict, key: str, value, what: str | None = None) -> None:
    """Set ``section.key`` or ``drifters[i].key`` in a parsed mission table, in place.

    Only the shape is checked here (known section, existing drifter); the value and an unknown key
    are checked by ``from_table`` like any value of the file.  ``what`` names the source in errors.
    """
    what = what or key
    match = _DRIFTER_KEY.fullmatch(key)
    if match:
        index, name = int(match.group(1)), match.group(2)
        rows = table.get("drifters", [])
        if not isinstance(rows, list) or index >= len(rows):
            count = len(rows) if isinstance(rows, list) else 0
            raise MissionError(f"{what}: no drifters[{index}] (the mission has {count} drifters)")
        rows[index][name] = value
        return
    parts = key.split(".")
    if len(parts) != 2 or not all(parts):
        raise MissionError(f"{what}: expected section.key or drifters[i].key")
    section, name = parts
    if section not in _SECTIONS and section not in _FREE_SECTIONS:
        raise MissionError(f"{what}: unknown section {section!r} (known: "
                           f"{', '.join(sorted([*_SECTIONS, *_FREE_SECTIONS]))}, drifters[i])")
    sub = table.setdefault(section, {})
    if not isinstance(sub, dict):
        raise MissionError(f"{what}: {section} is not a table")
    sub[name] = value


def from_table(table: dict, name: str = "mission", base: Path | None = None) -> Mission:
    """Validate a parsed TOML table into a Mission; relative FMU paths are taken from ``base``."""
    for key in table:
        if key not in _TOP_LEVEL:
            raise MissionError(f"{key}: unknown section (known: {', '.join(sorted(_TOP_LEVEL))})")
    parts = {_FIELDS.get(key, key): _section(key, table[key]) for key in _SECTIONS if key in table}
    try:
        site = parse_site(table["site"]) if "site" in table else None
        metadata = parse_metadata(table.get("metadata", {}))
    except SiteError as exc:
        raise MissionError(str(exc)) from None
    mission = Mission(**parts, drifters=_drifters(table.get("drifters", [])),
                      name=str(table.get("name", name)),
                      blocks=_blocks(table.get("blocks", {}), base or Path.cwd()),
                      site=site, metadata=metadata)
    _validate(mission)
    return mission


def to_table(mission: Mission) -> dict:
    """Mission -> the complete table ``from_table`` reads back (every value, defaults included)."""
    table = {"name": mission.name}
    for section in _SECTIONS:
        obj = getattr(mission, _FIELDS.get(section, section))
        table[section] = {f: getattr(obj, f) for f in obj.__dataclass_fields__
                          if getattr(obj, f) is not None}  # None: "not set" (TOML has no null)
    table["drifters"] = [{"x": d.x, "z": d.z, "v": d.v} for d in mission.drifters]
    if mission.site is not None:
        table["site"] = {f: getattr(mission.site, f) for f in mission.site.__dataclass_fields__}
    if mission.metadata:
        table["metadata"] = dict(mission.metadata)
    if mission.blocks:
        table["blocks"] = {role: {"fmu": str(spec.fmu), "map": dict(spec.map),
                                  "parameters": dict(spec.parameters)}
                           for role, spec in mission.blocks}
    return table


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"
    return repr(value)  # ints, and floats that round-trip exactly


def to_toml(mission: Mission) -> str:
    """The mission as a TOML file (what ran, every value written out)."""
    table = to_table(mission)
    lines = [f"name = {_toml_value(table['name'])}"]
    for section in _SECTIONS:
        lines += ["", f"[{section}]"] + [f"{k} = {_toml_value(v)}"
                                        for k, v in table[section].items()]
    for section in _FREE_SECTIONS:
        if section in table:
            lines += ["", f"[{section}]"] + [f"{k} = {_toml_value(v)}"
                                            for k, v in table[section].items()]
    for row in table["drifters"]:
        lines += ["", "[[drifters]]"] + [f"{k} = {_toml_value(v)}" for k, v in row.items()]
    for role, spec in table.get("blocks", {}).items():
        lines += ["", f"[blocks.{role}]"] + [f"{k} = {_toml_value(v)}" for k, v in spec.items()]
    return "\n".join(lines) + "\n"


def read_table(path: str | Path) -> dict:
    """Parse a mission file; one clear error if it is missing or not TOML."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise MissionError(f"{path}: no such mission file") from None
    except tomllib.TOMLDecodeError as exc:
        raise MissionError(f"{path}: not valid TOML ({exc})") from None


def load(path: str | Path, overrides: list[str] = ()) -> Mission:
    """Read, override and validate a mission file."""
    table = read_table(path)
    for text in overrides:
        key, value = parse_override(text)
        apply_override(table, key, value, what=f"--set {text}")
    return from_table(table, name=Path(path).stem, base=Path(path).resolve().parent)
