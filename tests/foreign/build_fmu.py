"""Build the foreign test FMUs: C ocean probes (gcc) and a pythonfmu probe that raises.

Nothing here imports the project: the C FMUs are compiled from ``wave_probe.c`` / ``fault_probe.c``
with their modelDescription.xml generated from the variable tables below (the same table gives the
C compiler its value references and start values, so XML and binary cannot disagree).

Public functions::

    build_c_fmu(source, model_description_xml, dest, *, defines=None, include_sources=True,
                validate=True) -> Path
    probe_variables(names=None, vrs=None, order=None, fault=None, fault_time=1.0) -> list[Var]
    model_description(model_identifier, variables, description, guid=None) -> str
    build_wave_probe(directory, renamed=False) -> Path
    build_fault_probe(directory, fault, fault_time=1.0) -> Path
    build_raising_probe(directory, fault_time=1.0) -> Path
    build_all(directory, fault_time=1.0) -> dict[str, Path]
    fmu_problems(path) -> list[str]
"""
from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path
from xml.etree import ElementTree as ET
from xml.sax.saxutils import quoteattr

HERE = Path(__file__).resolve().parent
WAVE_SOURCE = HERE / "wave_probe.c"
FAULT_SOURCE = HERE / "fault_probe.c"
RAISING_SCRIPT = HERE / "raising_probe.py"
RAISING_MODULE = "drifters_raising_probe"  # unique script module name inside the FMU

#: fault code -> short name, the behaviour is documented in fault_probe.c and docs/foreign_fmus.md
FAULT_MODES = {1: "discard", 2: "error", 3: "fatal", 4: "nan", 5: "inf", 6: "stall",
               7: "getreal_error"}

UNITS = {"m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m2/s": {"m": 2, "s": -1}, "rad": {"rad": 1},
         "rad/m": {"rad": 1, "m": -1}, "rad/s": {"rad": 1, "s": -1}, "s": {"s": 1}}


@dataclass(frozen=True)
class Var:
    """One ScalarVariable; ``role`` is its C macro suffix (VR_<role>, START_<role>)."""
    role: str
    name: str
    vr: int
    type: str  # "Real" | "Integer"
    causality: str
    variability: str
    initial: str | None
    start: float | int | None
    unit: str | None
    description: str
    minimum: int | None = None
    maximum: int | None = None


_K = 0.12566370614359174
# role, default name, default vr, type, causality, variability, initial, start, unit, description
_OCEAN = [
    ("H", "H", 0, "Real", "parameter", "fixed", "exact", 100.0, "m", "water depth"),
    ("ALPHA", "alpha", 1, "Real", "parameter", "fixed", "exact", 10.0, "m2/s",
     "ordering parameter, proportional to the wave amplitude"),
    ("K", "k", 2, "Real", "parameter", "fixed", "exact", _K, "rad/m", "horizontal wavenumber"),
    ("OMEGA", "omega", 3, "Real", "parameter", "fixed", "exact", _K, "rad/s", "wave frequency"),
    ("PHI", "phi", 4, "Real", "parameter", "fixed", "exact", 0.0, "rad", "initial phase"),
    ("X", "x", 5, "Real", "input", "continuous", None, 0.0, "m",
     "probe position along the wave propagation direction"),
    ("Z", "z", 6, "Real", "input", "continuous", None, -50.0, "m",
     "probe height (surface 0, bottom -H)"),
    ("FX", "fx", 7, "Real", "output", "continuous", "exact", None, "m/s",
     "horizontal water velocity at (x, z, t)"),
    ("FZ", "fz", 8, "Real", "output", "continuous", "exact", None, "m/s",
     "vertical water velocity at (x, z, t), positive up"),
]

#: the renamed variant: other names, other value references, another order in the XML
RENAMED_NAMES = {"H": "depth_H", "ALPHA": "wave_alpha", "K": "wave_k", "OMEGA": "wave_omega",
                 "PHI": "wave_phi", "X": "px", "Z": "pz", "FX": "u_water", "FZ": "w_water"}
RENAMED_VRS = {"FX": 100, "FZ": 101, "X": 200, "Z": 201, "H": 300, "ALPHA": 301, "K": 302,
               "OMEGA": 303, "PHI": 304}
RENAMED_ORDER = ["FX", "FZ", "X", "Z", "H", "ALPHA", "K", "OMEGA", "PHI"]


def _flow(x, z, t, H, alpha, k, omega, phi):
    """(1), in the same operation order as wave_probe.c (used for the outputs' start values)."""
    import math
    th = k * x - omega * t + phi
    q = math.pi / H * z
    return alpha * math.pi / H * math.cos(q) * math.sin(th), -alpha * k * math.sin(q) * math.cos(th)


def probe_variables(names: dict | None = None, vrs: dict | None = None, order: list | None = None,
                    fault: int | None = None, fault_time: float = 1.0) -> list[Var]:
    """The probe's variables; ``fault`` not None adds ``fault``, ``fault_time`` and ``time``."""
    names, vrs = names or {}, vrs or {}
    variables = [Var(role, names.get(role, name), vrs.get(role, vr), *rest)
                 for role, name, vr, *rest in _OCEAN]
    by_role = {v.role: v for v in variables}
    fx, fz = _flow(by_role["X"].start, by_role["Z"].start, 0.0,
                   *(by_role[r].start for r in ("H", "ALPHA", "K", "OMEGA", "PHI")))
    by_role["FX"], by_role["FZ"] = replace(by_role["FX"], start=fx), replace(by_role["FZ"], start=fz)
    roles = order or [v.role for v in variables]
    variables = [by_role[r] for r in roles]
    if fault is not None:
        variables += [
            Var("FAULT", names.get("FAULT", "fault"), vrs.get("FAULT", 9), "Integer", "parameter",
                "fixed", "exact", int(fault), None,
                "injected fault: 0 none, 1 doStep Discard, 2 doStep Error, 3 doStep Fatal, "
                "4 outputs NaN, 5 outputs +inf, 6 doStep OK without advancing time, "
                "7 fmi2GetReal Error", 0, 7),
            Var("FAULT_TIME", names.get("FAULT_TIME", "fault_time"), vrs.get("FAULT_TIME", 10),
                "Real", "parameter", "fixed", "exact", float(fault_time), "s",
                "the fault is injected from this time on"),
            Var("TIME", "time", vrs.get("TIME", 11), "Real", "independent", "continuous", None,
                None, "s", "the FMU's own clock (readable with fmi2GetReal)"),
        ]
    return variables


def _number(value) -> str:
    return repr(int(value)) if isinstance(value, int) else repr(float(value))


def model_description(model_identifier: str, variables: list[Var], description: str,
                      guid: str | None = None) -> str:
    """FMI 2.0 co-simulation modelDescription.xml text for a probe built from wave_probe.c."""
    if guid is None:
        spec = model_identifier + repr(variables)
        guid = str(uuid.uuid5(uuid.NAMESPACE_URL, "drifters-tests:" + spec))
    used_units = sorted({v.unit for v in variables if v.unit})
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(model_identifier)} '
        f'guid="{{{guid}}}" description={quoteattr(description)} author="drifters project (tests)" '
        'generationTool="drifters tests/foreign/build_fmu.py + gcc" '
        'variableNamingConvention="structured" numberOfEventIndicators="0">',
        f'  <CoSimulation modelIdentifier={quoteattr(model_identifier)} needsExecutionTool="false" '
        'canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" '
        'maxOutputDerivativeOrder="0" canRunAsynchronuously="false" '
        'canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" '
        'canGetAndSetFMUstate="false" canSerializeFMUstate="false" '
        'providesDirectionalDerivative="false"/>',
        '  <UnitDefinitions>',
    ]
    for unit in used_units:
        base = " ".join(f'{k}="{e}"' for k, e in UNITS[unit].items())
        lines += [f'    <Unit name="{unit}">', f'      <BaseUnit {base}/>', '    </Unit>']
    lines += [
        '  </UnitDefinitions>',
        '  <LogCategories>',
        '    <Category name="logStatusDiscard" description="fmi2Discard messages"/>',
        '    <Category name="logStatusError" description="fmi2Error messages"/>',
        '    <Category name="logStatusFatal" description="fmi2Fatal messages"/>',
        '    <Category name="logAll" description="all messages (with debug logging on)"/>',
        '  </LogCategories>',
        '  <ModelVariables>',
    ]
    index = {}
    for i, v in enumerate(variables, start=1):
        index[v.role] = i
        attrs = (f'name={quoteattr(v.name)} valueReference="{v.vr}" '
                 f'description={quoteattr(v.description)} causality="{v.causality}" '
                 f'variability="{v.variability}"')
        if v.initial:
            attrs += f' initial="{v.initial}"'
        typ = []
        if v.start is not None:
            typ.append(f'start="{_number(v.start)}"')
        if v.unit:
            typ.append(f'unit="{v.unit}"')
        if v.minimum is not None:
            typ += [f'min="{v.minimum}"', f'max="{v.maximum}"']
        lines += [f'    <ScalarVariable {attrs}>', f'      <{v.type} {" ".join(typ)}/>'.replace(" />", "/>"),
                  '    </ScalarVariable>']
    lines += ['  </ModelVariables>', '  <ModelStructure>', '    <Outputs>']
    deps = f'{index["X"]} {index["Z"]}'
    for v in variables:
        if v.causality == "output":
            lines.append(f'      <Unknown index="{index[v.role]}" dependencies="{deps}" '
                         'dependenciesKind="dependent dependent"/>')
    lines += ['    </Outputs>', '  </ModelStructure>', '</fmiModelDescription>', '']
    return "\n".join(lines)


def _local_includes(source: Path) -> list[Path]:
    """source and the files it #includes with quotes, recursively (same folder)."""
    seen, todo = [], [source]
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.append(f)
        for name in re.findall(r'^\s*#\s*include\s+"([^"]+)"', f.read_text(), re.M):
            todo.append(f.parent / name)
    return seen


def _define_value(value) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, int):
        return str(value)
    text = repr(float(value))
    return text if any(c in text for c in ".einf") else text + ".0"


def fmu_problems(path: str | Path) -> list[str]:
    """fmpy's validation problems of an FMU (empty: none)."""
    from fmpy.validation import validate_fmu
    return validate_fmu(str(path))


def build_c_fmu(source: Path, model_description_xml: str | Path, dest: Path, *,
                defines: dict | None = None, include_sources: bool = True,
                validate: bool = True) -> Path:
    """Compile ``source`` with gcc into an FMI 2.0 co-simulation FMU at ``dest``.

    ``model_description_xml`` is the XML text or a path to it; its CoSimulation modelIdentifier
    names the binary ``binaries/linux64/<modelIdentifier>.so``.  ``defines`` become ``-DNAME=VALUE``
    (and a ``sources/<modelIdentifier>_config.h`` so that the shipped sources rebuild the same
    binary).  With ``validate`` the FMU must pass fmpy's validation (else ValueError).
    """
    source, dest = Path(source).resolve(), Path(dest)
    xml = model_description_xml
    if isinstance(xml, Path) or (isinstance(xml, str) and not xml.lstrip().startswith("<")):
        xml = Path(xml).read_text()
    cs = ET.fromstring(xml.encode()).find("CoSimulation")
    if cs is None:
        raise ValueError("model description has no CoSimulation element")
    identifier = cs.get("modelIdentifier")
    defines = dict(defines or {})
    gcc = shutil.which("gcc")
    if gcc is None:
        raise RuntimeError("gcc not found")
    with tempfile.TemporaryDirectory(prefix=f"{identifier}_") as tmp:
        tmp = Path(tmp)
        binary = tmp / "binaries" / "linux64" / f"{identifier}.so"
        binary.parent.mkdir(parents=True)
        cmd = [gcc, "-shared", "-fPIC", "-O2", "-Wall", "-Wextra", "-Werror",
               *(f"-D{k}={_define_value(v)}" for k, v in defines.items()),
               "-I", str(source.parent), "-o", str(binary), str(source), "-lm"]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode != 0:
            raise RuntimeError(f"gcc failed ({' '.join(cmd)}):\n{run.stderr}")
        (tmp / "modelDescription.xml").write_text(xml, encoding="utf-8")
        if include_sources:
            src_dir = tmp / "sources"
            src_dir.mkdir()
            for f in _local_includes(source):
                shutil.copy2(f, src_dir / f.name)
            if defines:
                config = [f"/* gcc -shared -fPIC -O2 -include {identifier}_config.h {source.name} -lm */"]
                config += [f"#define {k} {_define_value(v)}" for k, v in defines.items()]
                (src_dir / f"{identifier}_config.h").write_text("\n".join(config) + "\n")
        dest.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zf:
            for f in sorted(tmp.rglob("*")):
                if f.is_file():
                    zf.write(f, f.relative_to(tmp).as_posix())
    if validate:
        problems = fmu_problems(dest)
        if problems:
            raise ValueError(f"{dest}: fmpy validation failed: {problems}")
    return dest


def _c_defines(variables: list[Var], guid_xml: str) -> dict:
    guid = ET.fromstring(guid_xml.encode()).get("guid")
    defines = {"FMU_GUID": f'"{guid}"'}
    for v in variables:
        defines[f"VR_{v.role}"] = v.vr
        if v.start is not None and v.causality != "output":
            defines[f"START_{v.role}"] = v.start
    return defines


def build_wave_probe(directory: Path, renamed: bool = False) -> Path:
    """wave_probe.fmu (model WaveProbe: the wave_field interface) or, with ``renamed``,
    wave_probe_renamed.fmu (WaveProbeRenamed: RENAMED_NAMES, RENAMED_VRS, RENAMED_ORDER)."""
    if renamed:
        variables = probe_variables(RENAMED_NAMES, RENAMED_VRS, RENAMED_ORDER)
        identifier, file = "WaveProbeRenamed", "wave_probe_renamed.fmu"
    else:
        variables = probe_variables()
        identifier, file = "WaveProbe", "wave_probe.fmu"
    xml = model_description(identifier, variables,
                            "Foreign (C) probe of the internal wave (1); z up, surface 0, bottom -H")
    return build_c_fmu(WAVE_SOURCE, xml, Path(directory) / file,
                       defines=_c_defines(variables, xml))


def build_fault_probe(directory: Path, fault: int, fault_time: float = 1.0) -> Path:
    """fault_<mode>.fmu (model FaultProbe<Mode>): the probe with `fault` and `fault_time` starting
    at the given values (both remain settable parameters)."""
    mode = FAULT_MODES[fault]
    variables = probe_variables(fault=fault, fault_time=fault_time)
    identifier = "FaultProbe" + "".join(part.capitalize() for part in mode.split("_"))
    xml = model_description(identifier, variables,
                            f"Internal wave probe (1) with injected fault {fault} ({mode}) "
                            f"from t = fault_time")
    defines = _c_defines(variables, xml)
    return build_c_fmu(FAULT_SOURCE, xml, Path(directory) / f"fault_{mode}.fmu", defines=defines)


def build_raising_probe(directory: Path, fault_time: float = 1.0) -> Path:
    """raising_probe.fmu: pythonfmu RaisingProbe (module drifters_raising_probe), do_step raises
    RuntimeError from t = fault_time on (``fault_time`` here sets the parameter's start value)."""
    from pythonfmu.builder import FmuBuilder

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="drifters_raising_") as tmp:
        staged = Path(tmp) / f"{RAISING_MODULE}.py"
        text = RAISING_SCRIPT.read_text()
        assert text.count("self.fault_time = 1.0") == 1
        text = text.replace("self.fault_time = 1.0", f"self.fault_time = {float(fault_time)!r}")
        staged.write_text(text)
        built = FmuBuilder.build_FMU(staged, dest=directory / "raising_probe.fmu")
    return Path(built)


def build_all(directory: Path, fault_time: float = 1.0) -> dict[str, Path]:
    """Every foreign FMU into ``directory``; keys: wave_probe, wave_probe_renamed,
    fault_<mode> for each FAULT_MODES value, raising_probe."""
    directory = Path(directory)
    fmus = {"wave_probe": build_wave_probe(directory),
            "wave_probe_renamed": build_wave_probe(directory, renamed=True)}
    for code, mode in FAULT_MODES.items():
        fmus[f"fault_{mode}"] = build_fault_probe(directory, code, fault_time)
    fmus["raising_probe"] = build_raising_probe(directory, fault_time)
    return fmus


if __name__ == "__main__":  # python tests/foreign/build_fmu.py [directory]
    import sys

    out = Path(sys.argv[1] if len(sys.argv) > 1 else "build/foreign_fmus")
    for key, path in build_all(out).items():
        print(f"{key:20s} {path}")
