"""drifters-cosim: FMI 2.0 co-simulation of underwater drifters in an ocean internal wave."""


def __getattr__(name: str):
    """``__version__`` is looked up when asked for: importing the package does no work, so the
    command line has its signal handlers in place before anything slow runs."""
    if name != "__version__":
        raise AttributeError(name)
    from importlib import metadata

    try:
        return metadata.version("drifters-cosim")
    except metadata.PackageNotFoundError:  # run from a source tree (PYTHONPATH=.)
        return "0.1.0+source"
