"""drifters-cosim: FMI 2.0 co-simulation of underwater drifters in an ocean internal wave.

The Python API (``orchestrator/api.py``), imported on first use so ``import orchestrator`` does no
work (the command line has its signal handlers in place before anything slow runs): ``load``,
``run``, ``reference``, ``export``, ``sweep``.  ``orchestrator.run``, ``orchestrator.reference``
and ``orchestrator.sweep`` are also the modules of those names (the run driver, the reference,
sweeps), made callable.
"""

__all__ = ["load", "run", "reference", "export", "sweep", "__version__"]


def __getattr__(name: str):
    if name == "__version__":  # looked up when asked for
        from importlib import metadata

        try:
            return metadata.version("drifters-cosim")
        except metadata.PackageNotFoundError:  # run from a source tree (PYTHONPATH=.)
            return "0.1.0+source"
    if name in ("load", "export", "Run", "SweepRun"):
        from . import api

        return getattr(api, name)
    if name in ("run", "reference", "sweep"):  # callable modules (api.make_callable)
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
