"""FMI logging (``drifters run --fmi-logging``): the FMUs' log messages into Python ``logging``.

FMI 2.0 hands a host logger to each instance in ``fmi2Instantiate``'s callbacks (with
``loggingOn``); the master passes ``callbacks(logger)`` (built by ``fmi.logging_callbacks``) to
every instance when it is given a logger.  The messages arrive one record each, named by
instance and category, at the level of their fmi2Status.  Only the FMUs call the logger, so the
master's stepping loop is the same whether logging is on or off.
"""
from __future__ import annotations

import logging

LOGGER = "drifters.fmi"
LEVELS = {0: logging.INFO, 1: logging.WARNING, 2: logging.WARNING, 3: logging.ERROR,
          4: logging.CRITICAL, 5: logging.INFO}  #: fmi2Status -> logging level
STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}


def callbacks(logger: logging.Logger | None = None):
    """Host callbacks whose logger writes to ``logger`` (default ``drifters.fmi``)."""
    from . import fmi

    logger = logger or logging.getLogger(LOGGER)

    def log_message(instance: str, status: int, category: str, message: str) -> None:
        logger.log(LEVELS.get(status, logging.ERROR), "%s [%s, fmi2%s] %s", instance, category,
                   STATUS.get(status, status), message.rstrip())

    return fmi.logging_callbacks(log_message)


def to_stream_or_file(target: str) -> logging.Handler:
    """The handler ``--fmi-logging`` adds to ``drifters.fmi``: '-' is stderr, else a file."""
    import sys

    handler = (logging.StreamHandler(sys.stderr) if target == "-"
               else logging.FileHandler(target, mode="w", encoding="utf-8"))
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    return handler
