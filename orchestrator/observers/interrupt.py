"""Ctrl-C, deferred to the next record.

Most of a run's time is spent in the FMUs' Python code, called through ctypes; a KeyboardInterrupt
raised there is swallowed by pythonfmu and comes back as fmi2Error, i.e. a fault.  So while a run
is going, SIGINT only sets a flag; the Recorder checks it after each record and raises
KeyboardInterrupt from the master's own code, and the run ends like any stopped run: every record
on disk, then one line and a non-zero exit.  A second Ctrl-C interrupts at once.
"""
from __future__ import annotations

import signal
import threading
from contextlib import contextmanager


@contextmanager
def deferred_sigint():
    """Yield ``requested() -> bool``; outside the main thread, SIGINT is left alone."""
    state = {"hit": False}
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return

    def handler(signum, frame):
        if state["hit"]:
            raise KeyboardInterrupt
        state["hit"] = True

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield lambda: state["hit"]
    finally:
        signal.signal(signal.SIGINT, previous)
