"""How a co-simulation stops: the errors the master raises, named so every layer above it (the run
driver, shards, the command line) can tell bad input (``InterfaceError``) from a fault while
running (``Fault``) without importing the master itself."""
from __future__ import annotations

STATUS_NAMES = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal",
                5: "fmi2Pending"}
STATUS_NAMES3 = {0: "fmi3OK", 1: "fmi3Warning", 2: "fmi3Discard", 3: "fmi3Error", 4: "fmi3Fatal"}


def status_name(status: int, fmi: int = 2) -> str:
    """A status as the FMU's own standard names it (FMI 2.0 or 3.0: the same numbers)."""
    return str((STATUS_NAMES3 if fmi == 3 else STATUS_NAMES).get(status, status))


class MasterError(RuntimeError):
    """A run that cannot go on; the message names the instance, the time and the cause."""


class InterfaceError(MasterError):
    """An FMU that does not fit the role it was given (checked before t = 0)."""


class Fault(MasterError):
    def __init__(self, message: str, instance: str | None = None, t: float | None = None,
                 where: tuple | None = None):
        super().__init__(message)
        self.instance, self.t = instance, t
        # where in the step: ("call", schedule index or None in the prologue), ("output",
        # (instance, variable)) or ("clock", None); shards order simultaneous faults by it
        self.where = where
