"""A master run into its fault, as the fault tests compare it: (message, place, FMU steps made,
the failed instances).  Shared by the C loop's and the FMI 3.0 fault tests."""
from __future__ import annotations

import pytest

from orchestrator.faults import Fault


def fault_outcome(master, check=None, stop: float = 2.0, step: float = 0.1) -> tuple:
    """Set ``master`` up, ``check(master)`` after the set-up, run until it faults (it must),
    close it; the fault's outcome."""
    try:
        master.setup(0.0, stop)
        if check is not None:
            check(master)
        with pytest.raises(Fault) as err:
            master.run(step, int(round(stop / step)), 5, lambda t, values: None)
    finally:
        master.close()
    return (str(err.value), err.value.where, master.steps_done,
            sorted(n for n, live in master.instances.items() if live.failed))
