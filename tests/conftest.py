"""Shared fixtures: the project's FMUs and the foreign test FMUs, built once per test session."""
from __future__ import annotations

import os
import pathlib
import shutil
import sys
import tempfile

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))


def pytest_configure(config):
    """fmpy's readings of model descriptions (orchestrator/description_cache.py) go to a folder
    of this session, not to the user's cache (the workers of -n inherit it)."""
    if "DRIFTERS_CACHE_DIR" not in os.environ:
        folder = tempfile.mkdtemp(prefix="drifters_cache_")
        os.environ["DRIFTERS_CACHE_DIR"] = folder
        config.add_cleanup(lambda: shutil.rmtree(folder, ignore_errors=True))


def pytest_collection_modifyitems(config, items):
    """Tests marked ``slow`` (whole long missions) run only when ``-m`` names them; otherwise
    they are deselected (reported as such, not as skipped: they are not run at all)."""
    if "slow" in (config.getoption("markexpr") or ""):
        return
    slow = [item for item in items if "slow" in item.keywords]
    if slow:
        config.hook.pytest_deselected(items=slow)
        items[:] = [item for item in items if "slow" not in item.keywords]


@pytest.fixture(scope="session")
def fmus(tmp_path_factory) -> dict:
    """block -> path of a freshly built FMU (the repository's sources, not a stale build/)."""
    from orchestrator import build

    directory = tmp_path_factory.mktemp("fmus")
    build.build(directory)
    return {block: build.fmu_path(block, directory) for block in build.BLOCKS}


@pytest.fixture(scope="session")
def wave_field_fmu(fmus):
    """The project's own pythonfmu wave_field.fmu."""
    return fmus["wave_field"]


# --- foreign test FMUs (tests/foreign, docs/foreign_fmus.md) -------------------------------------

@pytest.fixture(scope="session")
def foreign_fmus(tmp_path_factory) -> dict:
    """Every foreign test FMU, built once per session into a temporary folder.

    Keys: wave_probe, wave_probe_renamed, fault_discard, fault_error, fault_fatal, fault_nan,
    fault_inf, fault_stall, fault_getreal_error (C, gcc; fault_time starts at 1.0 s) and
    raising_probe (pythonfmu; do_step raises from fault_time = 1.0 s on).  Values: Path of the .fmu.
    """
    from tests.foreign import build_fmu

    return build_fmu.build_all(tmp_path_factory.mktemp("foreign_fmus"))
