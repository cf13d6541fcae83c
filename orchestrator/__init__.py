"""drifters-cosim: FMI 2.0 co-simulation of underwater drifters in an ocean internal wave."""
from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("drifters-cosim")
except _metadata.PackageNotFoundError:  # run from a source tree (PYTHONPATH=.)
    __version__ = "0.1.0+source"
