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


def test_nothing_in_fmus_imports_by_a_computed_name():
    """A built FMU carries only the modules its import statements reach
    (orchestrator/fmu_python.py): an import by a computed name would find its module left out."""
    for path in FMUS.rglob("*.py"):
        tree = ast.parse(path.read_text())
        names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
        attributes = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
        assert "__import__" not in names | attributes, path
        assert "import_module" not in attributes and "importlib" not in _imports(path), path


def test_the_model_needs_numpy_and_the_standard_library_only():
    allowed = {"numpy", "math", "array", "collections", "dataclasses", "__future__", "typing",
               "hashlib", "struct",  # the link's counter-based draws (fmus/model/link.py)
               "operator"}  # the superposition's term-by-term sums (fmus/model/ocean.py)
    for path in (FMUS / "model").rglob("*.py"):
        assert _imports(path) <= allowed, (path, _imports(path) - allowed)


def test_every_bundled_file_comes_from_fmus():
    for block in build.ALL_BLOCKS:
        for src in build._sources(block):
            assert FMUS in Path(src).resolve().parents, src


#: the one place a drifter model is chosen from its code or name (fmus/model/vehicle.py)
VEHICLE_CHOICE = FMUS / "model" / "vehicle.py"
_MODEL_CODES = {"DRAG", "LAGRANGIAN"}  # vehicle's encodings
_MODEL_NAMES = {"drag", "lagrangian", "quadratic_drag"}  # a mission's drifter.model values
#: where a code or name is held (a vehicle's own properties, such as ``order``, are not codes)
_MODEL_FIELDS = {"model", "model_id"}


def _mentions_model(node: ast.AST) -> bool:
    if isinstance(node, ast.Name):
        return node.id in _MODEL_CODES | {"model"}
    if isinstance(node, ast.Attribute):
        return node.attr in _MODEL_CODES | _MODEL_FIELDS
    return isinstance(node, ast.Constant) and node.value in _MODEL_NAMES


def model_branches(path: Path) -> list[str]:
    """Every comparison of a model code or name in ``path`` (``model == DRAG``, ``d.model ==
    "drag"``, ``self.model == vehicle.DRAG``, ``x if model else y``), as 'path:line'."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Compare):
            sides = [node.left, *node.comparators]
            # membership in a registry (name in MODELS) is validation, not a branch on the model;
            # ``is None`` asks whether there is one (a link's model object, say)
            if all(isinstance(op, (ast.In, ast.NotIn, ast.Is, ast.IsNot)) for op in node.ops):
                continue
            if any(_mentions_model(s) for s in sides):
                out.append(f"{path}:{node.lineno}")
        elif isinstance(node, (ast.IfExp, ast.If)) and _mentions_model(node.test):
            out.append(f"{path}:{node.lineno}")
    return out


def test_no_module_but_the_vehicle_registry_branches_on_a_drifter_model():
    roots = [FMUS, build.ROOT / "orchestrator", build.ROOT / "examples", build.ROOT / "benchmarks"]
    found = [hit for root in roots for path in sorted(root.rglob("*.py"))
             if path != VEHICLE_CHOICE for hit in model_branches(path)]
    assert found == []
    assert model_branches(VEHICLE_CHOICE)  # the check sees the branches that are there


def test_the_model_branch_check_sees_each_spelling(tmp_path):
    src = tmp_path / "branches.py"
    src.write_text('a = model == DRAG\nb = d.model == "drag"\nc = s.model_id != vehicle.LAGRANGIAN\n'
                   'e = v if model else fx\nok = name in MODELS\n')
    assert [h.rsplit(":", 1)[1] for h in model_branches(src)] == ["1", "2", "3", "4"]
