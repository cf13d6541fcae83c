"""A progress bar on a terminal, silence otherwise."""
from __future__ import annotations

import sys
from contextlib import contextmanager


@contextmanager
def progress_bar(total: int, description: str, enabled: bool | None = None):
    """Yield a callback ``update(done)``, or None when stderr is not a TTY (no per-step cost)."""
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        yield None
        return
    from tqdm import tqdm

    bar = tqdm(total=total, desc=description, unit="step", unit_scale=True, leave=False,
               mininterval=0.2)
    stride = max(1, total // 200)
    state = {"next": stride, "shown": 0}

    def update(done: int) -> None:
        if done >= state["next"] or done == total:
            bar.update(done - state["shown"])
            state["shown"], state["next"] = done, done + stride

    try:
        yield update
    finally:
        bar.close()
