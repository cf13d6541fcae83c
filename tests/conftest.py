"""Shared pytest fixtures."""
from __future__ import annotations

import pytest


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


@pytest.fixture(scope="session")
def wave_field_fmu(tmp_path_factory):
    """The project's own pythonfmu wave_field.fmu, built once per session into a temporary folder."""
    from orchestrator import build

    (path,) = build.build(tmp_path_factory.mktemp("project_fmus"), blocks=("wave_field",))
    return path
