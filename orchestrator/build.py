"""Build the three FMUs with pythonfmu: each script plus the shared physics, bundled.

Each FMU gets its slave script (a module name unique to the block) and a private package
``<script>_core`` holding copies of the shared modules (``physics.py``, ``fmu_base.py``, ...), so it
runs where this repository is not installed, and two FMUs in one process never share a module.
"""
from __future__ import annotations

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


def build(directory: Path = DEFAULT_DIR, blocks=tuple(BLOCKS)) -> list[Path]:
    """Write ``directory/<block>.fmu`` for each block; returns the paths."""
    from pythonfmu.builder import FmuBuilder

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    built = []
    for block in blocks:
        script = FMU_SOURCES / block / BLOCKS[block]
        with tempfile.TemporaryDirectory(prefix=f"drifters_{block}_") as tmp:
            staged = Path(tmp) / script.name
            shutil.copy2(script, staged)
            core = Path(tmp) / f"{script.stem}_core"
            core.mkdir()
            (core / "__init__.py").write_text('"""Shared drifters modules bundled in this FMU."""\n')
            for src in SHARED:
                shutil.copy2(src, core / src.name)
            built.append(FmuBuilder.build_FMU(staged, dest=fmu_path(block, directory),
                                              project_files=[core]))
    return [Path(p) for p in built]


def newest_source_mtime() -> float:
    files = [FMU_SOURCES / b / s for b, s in BLOCKS.items()] + SHARED
    return max(f.stat().st_mtime for f in files)


def ensure_built(directory: Path = DEFAULT_DIR) -> dict[str, Path]:
    """Build the FMUs if any is missing or older than its sources; returns block -> path."""
    paths = {b: fmu_path(b, directory) for b in BLOCKS}
    if not all(p.exists() for p in paths.values()) or \
            min(p.stat().st_mtime for p in paths.values()) < newest_source_mtime():
        build(directory)
    return paths
