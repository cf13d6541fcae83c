"""Ctrl-C, SIGTERM and SIGHUP, deferred to the next record.

Most of a run's time is spent in the FMUs' Python code, called through ctypes; a KeyboardInterrupt
raised there is swallowed by pythonfmu and comes back as fmi2Error, i.e. a fault.  So while a run
is going, these signals only set a flag; the Recorder checks it after each record and raises
KeyboardInterrupt from the master's own code, and the run ends like any stopped run: every record
on disk, then one line and exit code 128 + the signal (130, 143, 129).  A second signal
interrupts at once.

Outside a run (``handle_signals``, installed by the command line first thing), SIGTERM and SIGHUP
raise ``Interrupted`` (a KeyboardInterrupt) as Ctrl-C does, so they end the command through the
same one-line path.
"""
from __future__ import annotations

import signal
import threading
from contextlib import contextmanager

SIGNALS = tuple(s for s in (getattr(signal, n, None) for n in ("SIGINT", "SIGTERM", "SIGHUP"))
                if s is not None)
state = {"signum": None}  #: the last signal that stopped (or is stopping) the command


class Interrupted(KeyboardInterrupt):
    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def signal_name(signum: int | None) -> str:
    return signal.Signals(signum or signal.SIGINT).name


def exit_code(signum: int | None = None) -> int:
    """128 + the signal, as shells report it (Ctrl-C: 130)."""
    return 128 + int(signum or state["signum"] or signal.SIGINT)


def handle_signals() -> None:
    """SIGINT, SIGTERM, SIGHUP -> Interrupted (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        return

    def handler(signum, frame):
        state["signum"] = signum
        raise Interrupted(signum)

    for s in SIGNALS:
        try:
            signal.signal(s, handler)
        except (OSError, ValueError):
            pass


@contextmanager
def deferred_sigint():
    """Yield ``requested() -> bool``; outside the main thread, the signals are left alone."""
    hit = {"signum": None}
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return

    def handler(signum, frame):
        state["signum"] = signum
        if hit["signum"] is not None:
            raise Interrupted(signum)
        hit["signum"] = signum

    previous = {s: signal.signal(s, handler) for s in SIGNALS}
    try:
        yield lambda: hit["signum"] is not None
    finally:
        for s, h in previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
