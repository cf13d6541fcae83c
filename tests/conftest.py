"""Shared fixtures: the project's FMUs, built once per test session into a temporary folder."""
from __future__ import annotations

import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


@pytest.fixture(scope="session")
def fmus(tmp_path_factory) -> dict:
    """block -> path of a freshly built FMU (the repository's sources, not a stale build/)."""
    from orchestrator import build

    directory = tmp_path_factory.mktemp("fmus")
    build.build(directory)
    return {block: build.fmu_path(block, directory) for block in build.BLOCKS}
