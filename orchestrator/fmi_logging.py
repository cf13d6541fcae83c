"""FMI logging (``drifters run --fmi-logging``): the FMUs' log messages into Python ``logging``.

FMI 2.0 hands a host logger to each instance in ``fmi2Instantiate``'s callbacks (with
``loggingOn``); fmpy's ``FMU2Slave.instantiate(callbacks=..., loggingOn=...)`` passes them on.
The messages arrive on the ``drifters.fmi`` logger, one record per message, named by instance and
category, at the level of their fmi2Status.  fmpy's native logger proxy formats the message's
printf arguments (a ctypes callback cannot take C varargs).  Only the FMUs call the logger, so the
master's stepping loop is the same whether logging is on or off.
"""
from __future__ import annotations

import logging

LOGGER = "drifters.fmi"
LEVELS = {0: logging.INFO, 1: logging.WARNING, 2: logging.WARNING, 3: logging.ERROR,
          4: logging.CRITICAL, 5: logging.INFO}  #: fmi2Status -> logging level
_ALIVE = []  #: every callbacks object made: a failed instance is never freed and may call later
STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}


def _text(raw) -> str:
    return raw.decode("utf-8", errors="replace") if raw else ""


def callbacks(logger: logging.Logger | None = None):
    """fmi2CallbackFunctions whose logger writes to ``logger`` (default ``drifters.fmi``).

    They stay alive for the process (an instance that failed is never freed, and may still
    call its logger at exit).
    """
    from ctypes import byref

    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy

    logger = logger or logging.getLogger(LOGGER)

    def log(env, instance, status, category, message):
        try:
            logger.log(LEVELS.get(status, logging.ERROR), "%s [%s, fmi2%s] %s", _text(instance),
                       _text(category), STATUS.get(status, status), _text(message).rstrip())
        except Exception:  # an exception must never cross back into the FMU's C code
            pass

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(log)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(cb))
    cb._keep = (log,)  # the Python function behind the ctypes pointer
    _ALIVE.append(cb)
    return cb


def to_stream_or_file(target: str) -> logging.Handler:
    """The handler ``--fmi-logging`` adds to ``drifters.fmi``: '-' is stderr, else a file."""
    import sys

    handler = (logging.StreamHandler(sys.stderr) if target == "-"
               else logging.FileHandler(target, mode="w", encoding="utf-8"))
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    return handler
