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
SHARED = [Path(__file__).with_name(name)
          for name in ("physics.py", "fmu_base.py", "estimation.py", "autonomy.py")]
BLOCKS = {"wave_field": "drifters_wave_field.py", "drifter": "drifters_drifter.py",
          "controller": "drifters_controller.py"}  # the three roles' default blocks
EXTRA_BLOCKS = {"two_layer_wave": "drifters_two_layer_wave.py",  # other blocks meeting the contract
                "wave_superposition": "drifters_wave_superposition.py",
                "quadratic_drifter": "drifters_quadratic_drifter.py"}
ALL_BLOCKS = {**BLOCKS, **EXTRA_BLOCKS}
DEFAULT_DIR = ROOT / "build" / "fmus"


def fmu_path(block: str, directory: Path = DEFAULT_DIR) -> Path:
    return Path(directory) / f"{block}.fmu"


def build(directory: Path = DEFAULT_DIR, blocks=tuple(ALL_BLOCKS)) -> list[Path]:
    """Write ``directory/<block>.fmu`` for each block; returns the paths."""
    from pythonfmu.builder import FmuBuilder

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    built = []
    for block in blocks:
        script = FMU_SOURCES / block / ALL_BLOCKS[block]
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


def _stale(block: str, directory: Path) -> bool:
    path = fmu_path(block, directory)
    sources = [FMU_SOURCES / block / ALL_BLOCKS[block]] + SHARED
    return not path.exists() or path.stat().st_mtime < max(f.stat().st_mtime for f in sources)


def ensure_built(directory: Path = DEFAULT_DIR, blocks=tuple(BLOCKS)) -> dict[str, Path]:
    """Build the blocks that are missing or older than their sources; returns block -> path."""
    stale = [b for b in blocks if _stale(b, Path(directory))]
    if stale:
        build(directory, stale)
    return {b: fmu_path(b, directory) for b in blocks}
