"""The link block's pythonfmu slave (its README.md is generated from the built FMU)."""
