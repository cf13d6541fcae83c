"""The FMU boundary as a rule: fmus/ never imports the master, and what build bundles comes from
fmus/ alone (docs/architecture.md)."""
from __future__ import annotations

import ast
from pathlib import Path

from orchestrator import build

FMUS = Path(build.FMU_SOURCES)


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


def test_nothing_in_fmus_imports_the_master_or_leaves_the_package_absolutely():
    for path in FMUS.rglob("*.py"):
        # inside a built FMU the package is renamed: only relative imports of it resolve
        assert not _imports(path) & {"orchestrator", "fmus"}, path


def test_the_model_needs_numpy_and_the_standard_library_only():
    allowed = {"numpy", "math", "array", "collections", "dataclasses", "__future__", "typing"}
    for path in (FMUS / "model").rglob("*.py"):
        assert _imports(path) <= allowed, (path, _imports(path) - allowed)


def test_every_bundled_file_comes_from_fmus():
    for block in build.ALL_BLOCKS:
        for src in build._sources(block):
            assert FMUS in Path(src).resolve().parents, src
