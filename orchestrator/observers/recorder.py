"""The recorder: the master's ``on_record`` callback, in memory that does not grow with the run.

Records fill a small chunk (``CHUNK_ROWS`` rows, the CSV's column order: t, then x z v u w e of
each drifter); a full chunk goes to the sinks (files, appended) and is reused.  For the summary it
keeps two floats per record (time, spread) and hands every chunk to the phase tracker
(``results.PhaseTracker``), so ``t_rendezvous_s`` and the phase times are exact however long the
run.
The records themselves stay in memory all (``keep="all"``: library use and tests), decimated to a
byte budget (``keep=<bytes>``: every 2^k-th record and the last, for a streamed run's plots), or
not at all (``keep=None``: sweeps).  ``close`` writes the last partial chunk, so a run stopped by
a fault or by Ctrl-C leaves every record it made on disk.  A chunk also goes out once
``FLUSH_S`` of wall time has passed since the last one, so a run killed outright (SIGKILL)
loses at most that much of its records.
"""
from __future__ import annotations

import time

import numpy as np

from ..mission import Mission
from ..results import ENERGY, ESTIMATES, SIGNALS, PhaseTracker, Results

CHUNK_ROWS = 1024
PLOT_BUDGET_BYTES = 32 * 2**20  #: in-memory copy for a streamed run's plots
FLUSH_S = 0.2  #: at most this much wall time between two flushes (the promise is 0.25 s)


class Recorder:
    """``on_record(t, {signal: values})`` that streams to ``sinks`` (``write(block)``, ``close``)."""

    def __init__(self, mission: Mission, source: str, sinks=(), keep="all",
                 chunk_rows: int = CHUNK_ROWS, should_stop=None, on_start=None,
                 on_flush=None, flush_s: float = FLUSH_S):
        self.mission, self.source, self.sinks = mission, source, list(sinks)
        n = len(mission.drifters)
        self.width = 1 + len(SIGNALS) * n
        self._chunk = np.empty((chunk_rows, self.width))
        self._columns = [slice(1 + j, None, len(SIGNALS)) for j in range(len(SIGNALS))]
        self._fill = 0
        self.flushed = 0  #: records handed to the sinks
        self._t, self._spread, self._kept = [], [], []
        self._kept_rows, self.stride = 0, 1
        if keep == "all":
            self._max_kept = None
        elif keep is None:
            self._max_kept = 0
        else:
            self._max_kept = max(2, int(keep) // (8 * self.width))
        self._last = None
        self._last_estimates = {}  #: the last record's estimates (summary only, not in the files)
        self.track = PhaseTracker(n, mission.simulation.tolerance)
        self.should_stop = should_stop  #: () -> bool, checked after each record (deferred Ctrl-C)
        self.closed = False
        #: () called once, before the first records reach the sinks (the run has started)
        self.on_start = on_start
        #: (recorder) called after each flush (e.g. to update summary.json as the run goes)
        self.on_flush = on_flush
        self.flush_s = flush_s
        self._flushed_at = time.monotonic()

    @property
    def rows(self) -> int:
        """Records made so far."""
        return self.flushed + self._fill

    @property
    def last_t(self) -> float | None:
        if self._fill:
            return float(self._chunk[self._fill - 1, 0])
        return None if self._last is None else float(self._last[0])

    def __call__(self, t: float, values: dict) -> None:
        row = self._chunk[self._fill]
        row[0] = t
        for column, signal in zip(self._columns, SIGNALS):
            row[column] = values[signal]
        for signal in (*ESTIMATES, *ENERGY):
            if signal in values:
                self._last_estimates[signal] = np.array(values[signal], dtype=float)
        self._fill += 1
        if self._fill == len(self._chunk) or \
                time.monotonic() - self._flushed_at >= self.flush_s:
            self.flush()
        if self.should_stop is not None and self.should_stop():
            raise KeyboardInterrupt

    def flush(self) -> None:
        """Hand the filled part of the chunk to the sinks and keep what the summary needs."""
        m = self._fill
        self._flushed_at = time.monotonic()
        if not m:
            return
        if self.on_start is not None:
            start, self.on_start = self.on_start, None
            start()
        block = self._chunk[:m]
        self._fill = 0  # even if a sink fails: never write the same rows twice
        x = block[:, self._columns[0]]
        self.track.update(block[:, 0], x, block[:, self._columns[1]],
                          block[:, self._columns[SIGNALS.index("phase")]])
        self._t.append(block[:, 0].copy())
        self._spread.append(x.max(axis=1) - x.min(axis=1))
        self._last = block[-1].copy()
        self._keep(block)
        self.flushed += m
        for sink in self.sinks:
            sink.write(block)
        if self.on_flush is not None:
            self.on_flush(self)

    def _keep(self, block: np.ndarray) -> None:
        if self._max_kept is None:
            self._kept.append(block.copy())
        elif self._max_kept:
            index = np.arange(self.flushed, self.flushed + len(block))
            self._kept.append(block[index % self.stride == 0])
            self._kept_rows += len(self._kept[-1])
            while self._kept_rows > self._max_kept:  # kept = records 0, s, 2s, ...: halve them
                offset = 0  # piece by piece, so halving never needs a second copy of them all
                for i, piece in enumerate(self._kept):
                    self._kept[i] = piece[offset % 2::2].copy()
                    offset += len(piece)
                self._kept_rows = sum(len(p) for p in self._kept)
                self.stride *= 2

    def close(self, error: str | None = None, interrupted: bool = False) -> None:
        """Write what is left and close the sinks (once); ``error`` is recorded in the files."""
        if self.closed:
            return
        self.closed = True
        try:
            self.flush()
        finally:
            status = {"records": self.rows, "t_end": self.last_t, "error": error,
                      "interrupted": interrupted}
            for sink in self.sinks:
                sink.close(status)

    def discard(self) -> None:
        """The run never started (an FMU refused before t = 0): close and remove the files."""
        self.closed = True
        for sink in self.sinks:
            if hasattr(sink, "discard"):
                sink.discard()  # removes the file only if this run made it
            else:
                sink.close({"records": 0, "t_end": None, "error": "not started",
                            "interrupted": False})

    def results(self, wall_s: float = 0.0, fmu_steps: int = 0, error: str | None = None,
                interrupted: bool = False) -> Results:
        """The run as a Results (call after ``close``)."""
        self.flush()
        n = len(self.mission.drifters)
        kept = list(self._kept)
        if self._max_kept and self.rows and (self.rows - 1) % self.stride:
            kept.append(self._last[None, :])  # plots end where the run ended
        table = np.concatenate(kept) if kept else np.zeros((0, self.width))
        cat = lambda parts: np.concatenate(parts) if parts else np.zeros(0)  # noqa: E731
        final = ({**{s: self._last[c].copy() for c, s in zip(self._columns, SIGNALS)},
                  **self._last_estimates} if self._last is not None else None)
        results = Results(self.mission, self.source, table[:, 0],
                          {s: table[:, c].reshape(-1, n) for c, s in zip(self._columns, SIGNALS)},
                          cat(self._t), cat(self._spread), final=final, stride=self.stride,
                          track=self.track)
        results.finish(wall_s, fmu_steps, error, interrupted)
        return results
