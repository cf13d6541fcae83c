"""drifters-cosim: FMI 2.0 co-simulation of underwater drifters in an ocean internal wave.

The Python API (``orchestrator/api.py``), imported on first use so ``import orchestrator`` stays
cheap: ``load``, ``run``, ``reference``, ``export``, ``sweep``.  ``orchestrator.run``,
``orchestrator.reference`` and ``orchestrator.sweep`` are also the modules of those names (the run
driver, the reference, sweeps), made callable.
"""
from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("drifters-cosim")
except _metadata.PackageNotFoundError:  # run from a source tree (PYTHONPATH=.)
    __version__ = "0.1.0+source"

__all__ = ["load", "run", "reference", "export", "sweep", "__version__"]


def __getattr__(name: str):
    if name in ("load", "export", "Run", "SweepRun"):
        from . import api

        return getattr(api, name)
    if name in ("run", "reference", "sweep"):  # callable modules (api.make_callable)
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
