"""The block interface contract: what an FMU must offer to play a role, checked before t = 0.

A third-party FMU only has to meet this contract (docs/interfaces.md).  Its variable names may
differ: the mission maps them (``[blocks.ocean] map = { u_water = "fx" }``: FMU name -> contract
name).  ``check`` returns one line per problem; the master refuses to start if there is any.
"""
from __future__ import annotations

import functools
import zipfile
from dataclasses import dataclass
from pathlib import Path

from fmus.model import signals
from fmus.model.settings import PARAMETERS
from .system import CONTROLLER, OCEAN, VEHICLE


@dataclass(frozen=True)
class Var:
    name: str
    causality: str  # "parameter", "input" or "output"
    type: str = "Real"
    unit: str = ""
    required: bool = True
    meaning: str = ""


def _signals(group, causality: str, required: bool = True, rename=None, prefix: str = ""):
    """Contract variables for signals of the one table (fmus/model/signals.py)."""
    return tuple(Var(rename(g.name) if rename else g.name, causality, unit=g.unit,
                     required=required, meaning=prefix + g.description) for g in group)


_GRADIENT_NOTE = ("optional on both sides, connected when both have them (the vehicle then "
                  "extrapolates the flow over the step: second-order coupling): ")
_STAMP_NOTE = ("optional: where and when the flow was sampled (the readers then do not depend on "
               "the master's call order, docs/ssp.md): ")
_OWN, _SIDE = signals.OWN, signals.NEIGHBOUR

CONTRACT: dict[str, tuple[Var, ...]] = {
    OCEAN: (
        *_signals(signals.POSITION, "input", prefix="probe "),
        *_signals(signals.FLOW, "output", prefix="at (x, z, t): "),
        *_signals(signals.GRADIENT, "output", required=False, prefix=_GRADIENT_NOTE),
        *_signals(signals.SAMPLE, "output", required=False, prefix=_STAMP_NOTE),
        Var("H", "parameter", unit="m", required=False, meaning="water depth"),
        Var("alpha", "parameter", unit="m2/s", required=False, meaning="wave ordering parameter"),
        Var("k", "parameter", unit="rad/m", required=False, meaning="wavenumber"),
        Var("omega", "parameter", unit="rad/s", required=False, meaning="frequency"),
        Var("phi", "parameter", unit="rad", required=False, meaning="initial phase"),
    ),
    VEHICLE: (
        *_signals(signals.INITIAL[1:3], "parameter"),
        *_signals(signals.FLOW, "input", prefix="at the vehicle: "),
        *_signals((signals.COMMAND,), "input"),
        *_signals(signals.GRADIENT, "input", required=False, prefix=_GRADIENT_NOTE),
        *_signals(signals.SAMPLE, "input", required=False, prefix=_STAMP_NOTE + "of fx, fz: "),
        *_signals((signals.RECOVER,), "input", required=False, prefix="optional: "),
        *_signals(signals.STATE[:3], "output"),
        *_signals(signals.STATE[3:], "output", required=False),
        *_signals(signals.INITIAL[3:], "parameter", required=False),
        *_signals(signals.INITIAL[:1], "parameter", required=False),
        Var("model", "parameter", type="Integer", required=False,
            meaning="0 Lagrangian, 1 linear drag"),
        Var("cd_over_m", "parameter", unit="1/s", required=False, meaning="drag over mass"),
    ),
    CONTROLLER: (
        *_signals(_OWN, "input", prefix="own "),
        *(v for side in signals.SIDES for v in _signals(
            _SIDE, "input", rename=lambda n, side=side: signals.neighbour_input(n, side),
            prefix=f"{side} neighbour's ")),
        *_signals(signals.FLOW[:1], "input", required=False, prefix="of fz's flow sample: "),
        *_signals(signals.SAMPLE, "input", required=False, prefix=_STAMP_NOTE + "of fx, fz: "),
        *_signals(signals.CONTROL[:1], "output"),
        *_signals(signals.CONTROL[1:], "output", required=False),
        *_signals((signals.RECOVER,), "output", required=False, prefix="optional: "),
        # the Settings' encoding: optional, a controller takes those it has
        *(Var(p.name, "parameter", type=p.kind.capitalize(), unit=p.unit or "", required=False,
              meaning=p.description) for p in PARAMETERS),
    ),
}


def platform_binary(model_identifier: str) -> str:
    from fmpy import platform, sharedLibraryExtension

    return f"binaries/{platform}/{model_identifier}{sharedLibraryExtension}"


def fmi_version(path: Path) -> str | None:
    """fmiVersion of the FMU's modelDescription.xml, read before any FMI-version-specific parser."""
    return _peek(path)[0]


def _per_file_version(read):
    """``read(path, *args)``, cached per file version (resolved path, mtime, size) and process:
    the contract check, the master and every set-up of a sweep worker share one reading."""
    cached = functools.lru_cache(maxsize=64)(lambda path, _mtime, _size, *args: read(path, *args))

    @functools.wraps(read)
    def per_version(path, *args):
        stat = Path(path).stat()
        return cached(str(Path(path).resolve()), stat.st_mtime_ns, stat.st_size, *args)

    return per_version


@_per_file_version
def _peek(path: str) -> tuple[str | None, bytes, tuple[str, ...]]:
    """(fmiVersion or None if unreadable, modelDescription.xml, member names): one archive opening."""
    import xml.etree.ElementTree as ET

    try:
        with zipfile.ZipFile(path) as z:
            xml = z.read("modelDescription.xml")
            return ET.fromstring(xml).get("fmiVersion"), xml, tuple(z.namelist())
    except (zipfile.BadZipFile, KeyError, ET.ParseError):
        return None, b"", ()


@functools.lru_cache(maxsize=None)
def _schema(fmi_version: str):
    """The XML schema fmpy validates a modelDescription of this FMI version against, parsed once
    (fmpy's read_model_description(validate=True) parses it at every call, ~1 ms)."""
    import os

    import fmpy.model_description
    from lxml import etree

    here = os.path.dirname(fmpy.model_description.__file__)
    name = {"1.0": ("fmi1", "fmiModelDescription.xsd"), "2.0": ("fmi2", "fmi2ModelDescription.xsd")}
    return etree.XMLSchema(file=os.path.join(here, "schema",
                                             *name.get(fmi_version, ("fmi3", "fmi3ModelDescription.xsd"))))


def read_model_description(path: Path, validate: bool = True):
    """(fmpy's ModelDescription, problems): with ``validate``, the problems are those of fmpy's
    read_model_description(validate=True), schema then semantics."""
    return _read_model_description(path, validate)


@_per_file_version
def _read_model_description(path: str, validate: bool):
    from fmpy import read_model_description as fmpy_read
    from fmpy import validation
    from lxml import etree

    md = fmpy_read(path, validate=False)
    if not validate:
        return md, ()
    schema = _schema(md.fmiVersion)
    with zipfile.ZipFile(path) as zf, zf.open("modelDescription.xml") as xml:
        root = etree.parse(xml).getroot()
    if not schema.validate(root):
        return md, tuple(f"{e.level_name} (line {e.line}, column {e.column}): {e.message}"
                         for e in schema.error_log)
    return md, tuple(validation.validate_model_description(md))


def fmpy_problems(path: Path, names: bool = True) -> list[str]:
    """fmpy's validation of the FMU (``fmpy validate``): schema, semantics, model structure and,
    with ``names``, the variable-name grammar (that part alone costs ~90 ms per FMU)."""
    from fmpy.validation import validate_fmu

    if names:
        return validate_fmu(str(path))
    try:
        return list(read_model_description(path)[1])
    except Exception as exc:
        return [str(exc)]


def check(path: Path, role: str, mapping: dict[str, str] | None = None,
          names: bool = True) -> list[str]:
    """Problems that stop ``path`` from playing ``role`` (empty list: it fits).

    ``mapping`` is FMU variable name -> contract name; ``names=False`` skips fmpy's variable-name
    grammar check (for the FMUs `drifters build` made and validated in full).  fmpy's validation
    is skipped altogether for an FMU whose build record still matches (``orchestrator/validated``);
    the contract's own checks always run.
    """
    return examine(path, role, mapping, names)[1]


def examine(path: Path, role: str, mapping: dict[str, str] | None = None,
            names: bool = True) -> tuple[object, list[str]]:
    """``check``, also returning the model description it read (None if it could not)."""
    from . import validated as records

    label = f"{role} block {Path(path).name}"
    path = Path(path)
    if not path.is_file():
        return None, [f"{label}: no such FMU file {path}"]
    version, xml, members = _peek(path)
    if version is None:
        return None, [f"{label}: not an FMU (no readable modelDescription.xml in a zip archive)"]
    if version != "2.0":
        return None, [f"{label}: FMI version {version}, expected 2.0"]
    validated = records.matches(path, xml, members)
    try:
        md, invalid = read_model_description(path, validate=not (validated or names))
    except Exception as exc:
        return None, [f"{label}: cannot read modelDescription.xml ({exc})"]
    if names and not validated:
        invalid = fmpy_problems(path, names=True)
    problems = [f"{label}: fmpy validation: {p}" for p in invalid]
    if md.coSimulation is None:
        return md, problems + [f"{label}: no co-simulation interface (CoSimulation element missing)"]
    binary = platform_binary(md.coSimulation.modelIdentifier)
    if binary not in members:
        problems.append(f"{label}: no binary for this platform ({binary} missing)")
    mapping = dict(mapping or {})
    to_fmu = {contract: fmu for fmu, contract in mapping.items()}
    known = {v.name for v in CONTRACT[role]}
    for fmu_name, contract in mapping.items():
        if contract not in known:
            problems.append(f"{label}: map {fmu_name!r} -> {contract!r}: {contract!r} is not a "
                            f"{role} variable (known: {', '.join(sorted(known))})")
    variables = {v.name: v for v in md.modelVariables}
    for var in CONTRACT[role]:
        name = to_fmu.get(var.name, var.name)
        found = variables.get(name)
        shown = var.name if name == var.name else f"{var.name} (mapped to {name})"
        if found is None:
            if var.required:
                problems.append(f"{label}: variable {shown}: missing, expected {var.type} "
                                f"{var.causality} [{var.unit or '1'}] ({var.meaning})")
            continue
        if found.causality != var.causality:
            problems.append(f"{label}: variable {shown}: causality {found.causality}, "
                            f"expected {var.causality}")
        if found.type != var.type:
            problems.append(f"{label}: variable {shown}: type {found.type}, expected {var.type}")
    return md, problems


def markdown(role: str) -> str:
    """The role's contract as the table docs/interfaces.md shows (a test keeps the two equal)."""
    rows = ["| variable | causality | type | unit | required | meaning |", "|---|---|---|---|---|---|"]
    rows += [f"| `{v.name}` | {v.causality} | {v.type} | {v.unit} | "
             f"{'yes' if v.required else 'optional'} | {v.meaning} |" for v in CONTRACT[role]]
    return "\n".join(rows)
