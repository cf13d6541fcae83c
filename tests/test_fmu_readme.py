"""Every FMU's README lists the variables the built FMU declares (regenerate: make readmes)."""
import pathlib

import pytest

from orchestrator import build, fmu_readme


@pytest.mark.parametrize("block", build.ALL_BLOCKS)
def test_fmu_readme_matches_the_fmu(fmus, block):
    directory = pathlib.Path(fmus["wave_field"]).parent
    readme = build.FMU_SOURCES / block / "README.md"
    assert readme.read_text() == fmu_readme.render(block, build.fmu_path(block, directory)), \
        f"{readme} is stale: run make readmes"
