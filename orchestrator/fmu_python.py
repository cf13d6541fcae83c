"""The Python an FMU carries: the modules its slave script can import, and nothing else.

A block's FMU is built with the whole model package and pythonfmu's whole package, but a block
imports part of them: the wave field none of the estimation, no FMU pythonfmu's builder (which
pythonfmu's ``__init__`` imports, with argparse and xml.dom behind it).  Every file a host
extracts costs it time (fmpy and ecos extract all of them at every run) and every module it
imports too, so ``prune`` leaves out every module no import statement reachable from the slave
script names (any import, at module level or inside a function: a module left out is one
nothing can import), and pythonfmu's ``__init__`` without its builder's import.  fmus/ imports
nothing by computed name (tests/test_architecture.py), so the import statements are all there is.

``pack`` then puts the packages the slave script imports (the block's ``drifters_<block>_core``
and pythonfmu's runtime) into one zip, ``resources/<script>.zip``, which the script puts on
``sys.path`` (zipimport): a host extracts ~10 files per FMU instead of ~60-100, and removes as
few.  Each module's checked-hash pyc lies next to its source in the zip (``fmu_bytecode``).
"""
from __future__ import annotations

import ast
import io
import zipfile
from pathlib import PurePosixPath

from . import fmu_archive, fmu_bytecode

#: pythonfmu's modules only a builder runs (its command line, the FMU and CSV builders)
BUILDER_ONLY = frozenset({"pythonfmu.builder", "pythonfmu.csvbuilder", "pythonfmu.deploy",
                          "pythonfmu.__main__"})


def _module_of(member: str) -> str | None:
    """resources/a/b.py -> a.b, resources/a/__init__.py -> a (None for anything else)."""
    path = PurePosixPath(member)
    if path.parts[:1] != ("resources",) or path.suffix != ".py" or "__pycache__" in path.parts:
        return None
    parts = list(path.with_suffix("").parts[1:])
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts) or None


def _imported(module: str, is_package: bool, source: bytes) -> set[str]:
    """Every module name an import statement of ``module`` may load (absolute names)."""
    package = module if is_package else module.rpartition(".")[0]
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                origin = ".".join(base + ([node.module] if node.module else []))
            else:
                origin = node.module or ""
            names.add(origin)
            names |= {f"{origin}.{alias.name}" for alias in node.names}
    return names


def without_builder(source: bytes) -> bytes:
    """pythonfmu's ``__init__`` without its imports from ``BUILDER_ONLY`` (their lines)."""
    lines = source.decode().splitlines(keepends=True)
    for node in reversed(ast.parse(source).body):
        if isinstance(node, ast.ImportFrom) and node.level == 1 and \
                f"pythonfmu.{node.module}" in BUILDER_ONLY:
            del lines[node.lineno - 1:node.end_lineno]
    return "".join(lines).encode()


def kept_modules(sources: dict[str, bytes], entry: str) -> set[str]:
    """The modules (of ``sources``: module name -> source) that ``entry`` can reach by imports,
    with every package above each; a module in ``BUILDER_ONLY`` is never followed."""
    packages = {name for name in sources if any(other.startswith(name + ".") for other in sources)}
    kept, todo = set(), [entry]
    while todo:
        name = todo.pop()
        if name in kept or name not in sources or name in BUILDER_ONLY:
            continue
        kept.add(name)
        parts = name.split(".")
        todo += [".".join(parts[:i]) for i in range(1, len(parts))]
        todo += _imported(name, name in packages, sources[name])
    return kept


def prune(fmu) -> int:
    """Rewrite ``fmu`` without the Python its slave script cannot import; returns how many
    modules were left out."""
    with fmu_archive.rewritten(fmu) as (src, dst):
        entry = src.read("resources/slavemodule.txt").decode().strip()
        sources, paths = {}, {}
        for info in src.infolist():
            module = _module_of(info.filename)
            if module is not None:
                data = src.read(info)
                if module == "pythonfmu":
                    data = without_builder(data)
                sources[module], paths[info.filename] = data, module
        kept = kept_modules(sources, entry)
        for info in src.infolist():
            module = paths.get(info.filename)
            if module is None:
                if not _cache_of_dropped(info.filename, paths, kept):
                    dst.writestr(info, src.read(info))
            elif module in kept:
                dst.writestr(info, sources[module])
    return len(set(paths.values()) - kept)


def _cache_of_dropped(member: str, paths: dict, kept: set) -> bool:
    """A ``__pycache__`` file of a module left out."""
    path = PurePosixPath(member)
    if "__pycache__" not in path.parts:
        return False
    source = str(path.parent.parent / (path.name.split(".")[0] + ".py"))
    return source in paths and paths[source] not in kept


def archive_name(script_module: str) -> str:
    """The zip of an FMU's packages, in resources/ next to the slave script."""
    return f"{script_module}.zip"


def pack(fmu) -> int:
    """Move every Python package under ``resources/`` (not the slave script beside them) into
    ``resources/<script>.zip`` with a checked-hash pyc next to each source; returns how many
    modules it holds."""
    with fmu_archive.rewritten(fmu) as (src, dst):
        script = src.read("resources/slavemodule.txt").decode().strip()
        packed, inner = io.BytesIO(), 0
        name = archive_name(script)
        with zipfile.ZipFile(packed, "w", zipfile.ZIP_STORED) as z:
            for info in src.infolist():
                path = PurePosixPath(info.filename)
                in_package = path.parts[:1] == ("resources",) and len(path.parts) > 2
                if not in_package:
                    dst.writestr(info, src.read(info))
                elif "__pycache__" in path.parts:
                    continue  # compiled again, into the zip
                else:
                    member = str(PurePosixPath(*path.parts[1:]))
                    data = src.read(info)
                    z.writestr(member, data)
                    if path.suffix == ".py":
                        z.writestr(member[:-3] + ".pyc",
                                   fmu_bytecode.checked_pyc(data, f"{name}/{member}"))
                        inner += 1
        dst.writestr(f"resources/{name}", packed.getvalue())
    return inner
