"""Build the three FMUs with pythonfmu: each script plus the shared physics, bundled.

Each FMU gets a private package ``<script>_core`` holding copies of the shared modules
(``physics.py``, ``fmu_base.py``, ...) and of the block's slave script (as ``slave.py``), so it runs
where this repository is not installed, and two FMUs in one process never share a module.  The
script pythonfmu loads (``<script>.py``, a module name unique to the block) is a one-line stub that
imports the slave class from there: pythonfmu 0.7 compiles and re-executes that file at *every*
instantiation (to find the Fmi2Slave subclass), which for the full controller script cost ~0.5 ms
per instance; the stub costs a few microseconds and the class and its behaviour are unchanged.
"""
from __future__ import annotations

import ast
import shutil
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FMU_SOURCES = ROOT / "fmus"
SHARED = [Path(__file__).with_name(name) for name in ("physics.py", "fmu_base.py")]
BLOCKS = {"wave_field": "drifters_wave_field.py", "drifter": "drifters_drifter.py",
          "controller": "drifters_controller.py"}
DEFAULT_DIR = ROOT / "build" / "fmus"


def fmu_path(block: str, directory: Path = DEFAULT_DIR) -> Path:
    return Path(directory) / f"{block}.fmu"


# pythonfmu 0.7's findClass() runs this file again at every instantiation, in the module's globals,
# and then drops one reference to those globals that it never took (a Py_DECREF of the borrowed
# PyModule_GetDict result).  A full slave script hides that: each re-run leaks a class whose
# methods hold the globals.  The stub defines no function, so it takes the reference explicitly,
# one per run (8 bytes each), or the module's dict would be freed under it after the first one.
STUB = '''"""pythonfmu entry point of the {block} FMU; the slave is {core}/slave.py (fmus/{block}/{script})."""
from {core}.slave import {cls}
globals().setdefault("_findclass_refs", []).append(globals())  # see orchestrator/build.py
'''


def slave_class_name(script: Path) -> str:
    """The one class the slave script defines."""
    classes = [n.name for n in ast.parse(script.read_text()).body if isinstance(n, ast.ClassDef)]
    if len(classes) != 1:
        raise ValueError(f"{script}: expected exactly one slave class, found {classes}")
    return classes[0]


def build(directory: Path = DEFAULT_DIR, blocks=tuple(BLOCKS)) -> list[Path]:
    """Write ``directory/<block>.fmu`` for each block; returns the paths."""
    from pythonfmu.builder import FmuBuilder

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    built = []
    for block in blocks:
        script = FMU_SOURCES / block / BLOCKS[block]
        with tempfile.TemporaryDirectory(prefix=f"drifters_{block}_") as tmp:
            core = Path(tmp) / f"{script.stem}_core"
            core.mkdir()
            (core / "__init__.py").write_text('"""Shared drifters modules bundled in this FMU."""\n')
            for src in SHARED:
                shutil.copy2(src, core / src.name)
            shutil.copy2(script, core / "slave.py")
            staged = Path(tmp) / script.name
            staged.write_text(STUB.format(core=core.name, block=block, script=script.name,
                                          cls=slave_class_name(script)))
            built.append(FmuBuilder.build_FMU(staged, dest=fmu_path(block, directory),
                                              project_files=[core]))
    return [Path(p) for p in built]


def newest_source_mtime() -> float:
    files = [FMU_SOURCES / b / s for b, s in BLOCKS.items()] + SHARED + [Path(__file__)]
    return max(f.stat().st_mtime for f in files)


def ensure_built(directory: Path = DEFAULT_DIR) -> dict[str, Path]:
    """Build the FMUs if any is missing or older than its sources; returns block -> path."""
    paths = {b: fmu_path(b, directory) for b in BLOCKS}
    if not all(p.exists() for p in paths.values()) or \
            min(p.stat().st_mtime for p in paths.values()) < newest_source_mtime():
        build(directory)
    return paths
