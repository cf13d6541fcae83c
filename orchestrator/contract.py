"""The block interface contract: what an FMU must offer to play a role, checked before t = 0.

A third-party FMU only has to meet this contract (docs/interfaces.md).  Its variable names may
differ: the mission maps them (``[blocks.ocean] map = { u_water = "fx" }``: FMU name -> contract
name).  ``check`` returns one line per problem; the master refuses to start if there is any.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from fmus.model import signals
from fmus.model.autonomy import FROM_LEFT, FROM_RIGHT
from fmus.model.settings import PARAMETERS
from . import fmu_archive
from .system import CONTROLLER, LINK, OCEAN, VEHICLE


@dataclass(frozen=True)
class Var:
    name: str
    causality: str  # "parameter", "input" or "output"
    type: str = "Real"
    unit: str = ""
    required: bool = True
    meaning: str = ""


def _signals(group, causality: str, required: bool = True, rename=None, prefix: str = ""):
    """Contract variables for signals of the one table (fmus/model/signals.py), of its types."""
    return tuple(Var(rename(g.name) if rename else g.name, causality, type=g.type,
                     unit=g.unit if g.type == signals.REAL else "", required=required,
                     meaning=prefix + g.description) for g in group)


_GRADIENT_NOTE = ("optional on both sides, connected when both have them (the vehicle then "
                  "extrapolates the flow over the step: second-order coupling): ")
_STAMP_NOTE = ("optional: where and when the flow was sampled (the readers then do not depend on "
               "the master's call order, docs/ssp.md): ")
_OWN, _SIDE = signals.OWN, signals.NEIGHBOUR
_BROADCAST = signals.by_name(signals.BROADCAST)
_HEARD = {"left": [_BROADCAST[n] for n in FROM_LEFT], "right": [_BROADCAST[n] for n in FROM_RIGHT]}
_REVISION_NOTE = "optional: "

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
        Var("u_max", "parameter", unit="m/s", required=False,
            meaning="largest vertical speed through the water (0: no limit); set only when the "
                    "mission gives [drifter] u_max"),
        Var("tau", "parameter", unit="s", required=False,
            meaning="response time of the vertical speed (0: at once); set only when the "
                    "mission gives [drifter] tau > 0"),
        Var("pump_rate", "parameter", unit="m3/s", required=False,
            meaning="largest volume rate of the buoyancy pump (0: no rate limit); set only when "
                    "the mission gives [drifter] pump_rate > 0"),
        Var("volume", "parameter", unit="m3", required=False,
            meaning="displaced volume change that gives u_max; set only when the mission gives "
                    "[drifter] volume > 0"),
        Var("pump_efficiency", "parameter", unit="1", required=False,
            meaning="fraction of the pump's energy that becomes work against the sea; set only "
                    "when the mission gives [drifter] pump_efficiency > 0"),
        *_signals(signals.ENERGY, "output", required=False,
                  prefix="optional (read when the mission has a pump model): "),
    ),
    CONTROLLER: (
        *_signals(_OWN, "input", prefix="own "),
        *(v for side in signals.SIDES for v in _signals(
            _SIDE, "input", rename=lambda n, side=side: signals.neighbour_input(n, side),
            prefix=f"{side} neighbour's ")),
        # a link's (or range sensor's) send time and range: what the relative laws read
        *(v for side in signals.SIDES for v in _signals(
            signals.MESSAGE, "input", required=False,
            rename=lambda n, side=side: signals.neighbour_input(n, side),
            prefix=f"optional (over a link; the relative laws read them): {side} neighbour's ")),
        *_signals(signals.FLOW[:1], "input", required=False, prefix="of fz's flow sample: "),
        *_signals(signals.SAMPLE, "input", required=False, prefix=_STAMP_NOTE + "of fx, fz: "),
        *_signals(signals.GRADIENT[3:], "input", required=False,
                  prefix="optional: of fz's flow sample (a stale fz is brought to the controller's "
                         "own instant with it): "),
        *_signals(signals.CONTROL[:1], "output"),
        *_signals(signals.CONTROL[1:], "output", required=False),
        *_signals((signals.RECOVER,), "output", required=False, prefix="optional: "),
        # the broadcast (optional: a controller without it does not cooperate), in its types:
        # flags Boolean, counts and the phase code Integer (docs/interfaces.md)
        *_signals(signals.BROADCAST, "output", required=False, prefix="optional, to the "
                  "neighbours: "),
        *(v for side in signals.SIDES for v in _signals(
            _HEARD[side], "input", required=False,
            rename=lambda n, side=side: signals.neighbour_input(n, side),
            prefix=f"optional: {side} neighbour's ")),
        *_signals((signals.DISCRETE_REVISION,), "output", required=False, prefix=_REVISION_NOTE),
        # where it says it is and how it moves (read with [sensors] neighbours = "navigated",
        # docs/sensing.md)
        *_signals(signals.NAVIGATED_STATE, "output", required=False,
                  prefix='optional (read when the mission has [sensors] neighbours = "navigated"): '),
        # the Settings' encoding: optional, a controller takes those it has
        *(Var(p.name, "parameter", type=p.kind.capitalize(), unit=p.unit or "", required=False,
              meaning=p.description) for p in PARAMETERS),
    ),
    # one per directed neighbour pair (docs/links.md): a network simulator can take its place
    LINK: (
        *_signals(signals.LINKED, "input", prefix="sender's "),
        *_signals((signals.RECEIVER,), "input", required=False,
                  prefix="optional (for the range): "),
        *_signals(signals.LINKED, "output", rename=signals.held,
                  prefix="the held (last arrived) message: sender's "),
        *_signals(signals.MESSAGE[:1], "output"),
        *_signals(signals.MESSAGE[1:], "output", required=False,
                  prefix="optional (the relative law needs it): "),
        *_signals((signals.DISCRETE_REVISION,), "output", required=False, prefix=_REVISION_NOTE),
        Var("delay", "parameter", unit="s", required=False,
            meaning="time from sending a message to its arrival"),
        Var("period", "parameter", unit="s", required=False,
            meaning="time between two messages of the sender"),
        Var("loss", "parameter", unit="1", required=False,
            meaning="probability that a message is lost"),
        Var("range_sigma", "parameter", unit="m", required=False,
            meaning="standard deviation of the range error"),
        Var("seed", "parameter", type="Integer", required=False,
            meaning="seed of the losses and range errors"),
        Var("stream", "parameter", type="Integer", required=False,
            meaning="the link's number in the mission (its own draws under one seed)"),
        # the shared channel (docs/links.md): set only when the mission has them
        Var("offset", "parameter", unit="s", required=False,
            meaning="time of the sender's first slot (TDMA)"),
        Var("sound_speed", "parameter", unit="m/s", required=False,
            meaning="the delay grows by range / sound_speed (TDMA)"),
        Var("guard_time", "parameter", unit="s", required=False,
            meaning="a message travelling longer is lost (TDMA)"),
        Var("sound_speed_error", "parameter", unit="1", required=False,
            meaning="relative bias of the measured range"),
        *(Var(n, "parameter", unit="1", required=False, meaning=f"Gilbert-Elliott loss: {m}")
          for n, m in (("p_good_bad", "good -> bad per message"),
                       ("p_bad_good", "bad -> good per message"),
                       ("loss_good", "loss in the good state"),
                       ("loss_bad", "loss in the bad state"))),
    ),
}


#: why a flag or a count must come in its own type (a Real one is refused: docs/interfaces.md)
_TYPE_NOTE = {signals.BOOLEAN: " (a flag; see docs/interfaces.md, Integer and Boolean signals)",
              signals.INTEGER: " (a count or a code; see docs/interfaces.md, Integer and Boolean "
                               "signals)"}


def check(path: Path, role: str, mapping: dict[str, str] | None = None,
          names: bool = True, parameters: dict | None = None) -> list[str]:
    """Problems that stop ``path`` from playing ``role`` (empty list: it fits).

    ``mapping`` is FMU variable name -> contract name; ``names=False`` skips fmpy's variable-name
    grammar check (for the FMUs `drifters build` made and validated in full).  fmpy's validation
    is skipped altogether for an FMU whose build record still matches (``orchestrator/validated``);
    the contract's own checks always run.
    """
    return examine(path, role, mapping, names, parameters)[1]


_EXAMINED: dict = {}  #: examine()'s answers in this process, by arguments and file identity


def examine(path: Path, role: str, mapping: dict[str, str] | None = None,
            names: bool = True, parameters: dict | None = None) -> tuple[object, list[str]]:
    """``check``, also returning the model description it read (None if it could not).  The
    command line checks the blocks before the run and the master again as it opens them: the
    second look at an unchanged file is free."""
    from . import validated as records

    try:
        st = Path(path).stat()
        record = records.record_path(path)
        noted = record.stat() if record.exists() else None
        key = (str(Path(path).resolve()), st.st_mtime_ns, st.st_size, st.st_ino,
               noted and (noted.st_mtime_ns, noted.st_size, noted.st_ino), role,
               repr(sorted((mapping or {}).items())), names,
               repr(sorted((parameters or {}).items())))
    except (OSError, RuntimeError, ValueError):
        key = None
    if key is not None and key in _EXAMINED:
        md, problems = _EXAMINED[key]
        return md, list(problems)
    md, problems = _examine(path, role, mapping, names, parameters)
    if key is not None:
        if len(_EXAMINED) > 256:  # a long-lived process (a sweep worker, a notebook)
            _EXAMINED.clear()
        _EXAMINED[key] = (md, tuple(problems))
    return md, problems


def _examine(path: Path, role: str, mapping: dict[str, str] | None = None,
             names: bool = True, parameters: dict | None = None) -> tuple[object, list[str]]:
    from . import validated as records

    label = f"{role} block {Path(path).name}"
    path = Path(path)
    try:
        if not path.is_file():
            return None, [f"{label}: no such FMU file {path}"]
        version, xml, members = fmu_archive.peek(path)
    except (OSError, RuntimeError, ValueError) as exc:  # a symlink loop, unreadable, ...
        return None, [f"{label}: cannot read {path} ({getattr(exc, 'strerror', None) or exc})"]
    if version is None:
        return None, [f"{label}: not an FMU (no readable modelDescription.xml in a zip archive)"]
    if version not in ("2.0", "3.0"):
        return None, [f"{label}: FMI version {version}, expected 2.0 or 3.0"]
    validated = records.matches(path, xml, members)
    try:
        md, invalid = fmu_archive.read_model_description(path, validate=not (validated or names))
    except Exception as exc:
        return None, [f"{label}: cannot read modelDescription.xml ({exc})"]
    if names and not validated:
        invalid = fmu_archive.fmpy_problems(path, names=True)
    problems = [f"{label}: fmpy validation: {p}" for p in invalid]
    if md.coSimulation is None:
        return md, problems + [f"{label}: no co-simulation interface (CoSimulation element missing)"]
    binary = fmu_archive.platform_binary(md.coSimulation.modelIdentifier, version)
    if binary not in members:
        problems.append(f"{label}: no binary for this platform ({binary} missing)")
    else:
        problems += [f"{label}: {p}" for p in fmu_archive.archive_problems(path, md, binary, members)]
    problems += [f"{label}: {p}" for p in _duplicate_references(md)]
    mapping = dict(mapping or {})
    to_fmu = {contract: fmu for fmu, contract in mapping.items()}
    known = {v.name for v in CONTRACT[role]}
    for fmu_name, contract in mapping.items():
        if contract not in known:
            problems.append(f"{label}: map {fmu_name!r} -> {contract!r}: {contract!r} is not a "
                            f"{role} variable (known: {', '.join(sorted(known))})")
    variables = {v.name: v for v in md.modelVariables}
    for fmu_name, contract in mapping.items():  # one-to-one with the FMU's unmapped names too
        if contract != fmu_name and contract in variables and contract not in mapping:
            problems.append(f"{label}: map {fmu_name!r} -> {contract!r}: the FMU has a variable "
                            f"{contract!r} of its own, so two of its variables would be the "
                            f"contract's {contract!r}; map {contract!r} to another name or "
                            f"leave {fmu_name!r} out")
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
            problems.append(f"{label}: variable {shown}: type {found.type}, expected {var.type}"
                            + _TYPE_NOTE.get(var.type, ""))
    problems += [f"{label}: {p}" for p in parameter_problems(md, parameters or {}, mapping)]
    return md, problems


def _duplicate_references(md) -> list[str]:
    """Two variables of one type on one valueReference are aliases in FMI 2.0: harmless for
    locals, but two inputs, outputs or parameters aliased would carry one value as two signals."""
    seen, problems = {}, []
    for v in md.modelVariables:
        if v.causality not in ("input", "output", "parameter"):
            continue
        key = (v.type, v.valueReference)
        if key in seen:
            problems.append(f"variables {seen[key]} and {v.name} share valueReference "
                            f"{v.valueReference} ({v.type})")
        else:
            seen[key] = v.name
    return problems


_INT32 = (-2**31, 2**31 - 1)


def parameter_problems(md, parameters: dict, mapping: dict | None = None) -> list[str]:
    """Block ``parameters`` against the FMU's declared parameters: name, type, min/max, and for
    a contract parameter (H, k, ...) the range of the mission key it stands for."""
    mapping = mapping or {}
    by_name = {v.name: v for v in md.modelVariables}
    problems = []
    for name, value in parameters.items():
        var = by_name.get(name)
        where = f"parameters.{name}"
        if var is None or var.causality != "parameter":
            problems.append(f"{where}: the FMU has no parameter {name!r}")
            continue
        if var.variability == "constant":
            problems.append(f"{where}: a constant cannot be set")
            continue
        shown = repr(value) if len(repr(value)) < 40 else repr(value)[:40] + "..."
        if var.type == "Boolean":
            if not isinstance(value, bool):
                problems.append(f"{where}: expected true or false (Boolean), got {shown}")
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            problems.append(f"{where}: expected a number ({var.type}), got {shown}")
            continue
        if var.type == "Integer":
            if isinstance(value, float) and not value.is_integer():
                problems.append(f"{where}: expected an integer (Integer), got {shown}")
                continue
            try:
                value = int(value)
            except (OverflowError, ValueError):
                problems.append(f"{where}: expected a finite integer, got {shown}")
                continue
            lo, hi = _INT32
        elif var.type == "Real":
            try:
                value = float(value)
            except OverflowError:
                problems.append(f"{where}: {shown} is too large for a Real")
                continue
            if not math.isfinite(value):
                problems.append(f"{where}: must be finite, got {shown}")
                continue
            lo, hi = -math.inf, math.inf
        else:
            problems.append(f"{where}: a {var.type} parameter cannot be set from a mission")
            continue
        lo = max(lo, _bound(var.min, lo))
        hi = min(hi, _bound(var.max, hi))
        if not lo <= value <= hi:
            problems.append(f"{where}: {shown} is outside [{lo:g}, {hi:g}] (the FMU's "
                            f"declared {'min/max' if var.min is not None or var.max is not None else 'Integer range'})")
            continue
        meaning = _MEANING.get(mapping.get(name, name)) or _block_meaning(md, name)
        if meaning is not None:
            from .mission import RANGES

            r = RANGES[meaning]
            if value not in r:
                problems.append(f"{where}: {shown} is outside {r.text()} {r.unit} "
                                f"(as {meaning}: {r.why})")
        if mapping.get(name, name) == "model" and value not in _MODEL_IDS:
            problems.append(f"{where}: {shown} is not a drifter model (known: "
                            f"{sorted(_MODEL_IDS)})")
    return problems


#: a block parameter named as a contract parameter means what the mission's key means
_MEANING = {"H": "wave.H", "alpha": "wave.alpha", "k": "wave.k", "omega": "wave.omega",
            "phi": "wave.phi", "cd_over_m": "drifter.cd_over_m", "A": "controller.A",
            "C": "controller.C", "M": "controller.M"}


#: the project's other blocks (by modelName): their own parameters' ranges in mission.RANGES,
#: "<block>.<name>" with a trailing wave number i written "<i>"
_BLOCK_RANGES = {"WaveSuperposition": "wave_superposition", "QuadraticDrifter": "quadratic_drifter"}


def _block_meaning(md, name: str) -> str | None:
    import re

    from .mission import RANGES

    block = _BLOCK_RANGES.get(md.modelName)
    if block is None:
        return None
    key = f"{block}.{re.sub(r'[0-9]+$', '<i>', name)}"
    return key if key in RANGES else None


def _model_ids():
    from fmus.model.vehicle import MODELS

    return set(MODELS.values())


_MODEL_IDS = _model_ids()


def _bound(text, default):
    if text is None:
        return default
    try:
        return float(text)
    except (TypeError, ValueError):
        return default
