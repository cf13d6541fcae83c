"""The machine's own 2-process ceilings, the bounds any sharding can reach here.

    python benchmarks/ceiling.py [--repeats 3]

* free: the same pure-Python loop twice in 1 process, then once in each of 2 processes at once;
* lockstep: the same, cut into steps of ~20 ms of work (one 256-drifter shard's step), the two
  processes swapping 16 bytes over a socket pair after every step, as shards do.  On a machine
  whose two vCPUs change speed independently (shared hosts, steal time), the lockstep pays the
  slower one at every step: ``shard_speedup.py`` runs it interleaved with its own repeats.
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import socket
import statistics
import time

WORK = 60_000  #: loop iterations per step: ~20 ms of pure Python on this machine
STEPS = 150


def _chunk(n: int = WORK) -> int:
    s = 0
    for i in range(n):
        s += i * i % 7
    return s


def _lockstep(sock, steps: int) -> None:
    buf = bytearray(16)
    for _ in range(steps):
        _chunk()
        sock.sendall(buf)
        view = memoryview(buf)
        while view:
            view = view[sock.recv_into(view):]


def _free(_) -> int:
    return _chunk(WORK * STEPS)


def free(steps: int = STEPS) -> float:
    """Two loops in 1 process / in 2 processes at once (wall ratio)."""
    t = time.perf_counter()
    _chunk(WORK * steps)
    _chunk(WORK * steps)
    one = time.perf_counter() - t
    with mp.get_context("fork").Pool(2) as pool:
        t = time.perf_counter()
        pool.map(_free, [0, 1])
        two = time.perf_counter() - t
    return one / two


def lockstep(steps: int = STEPS) -> float:
    """``2 * steps`` steps of work in 1 process / ``steps`` in each of 2 swapping every step."""
    t = time.perf_counter()
    for _ in range(2 * steps):
        _chunk()
    one = time.perf_counter() - t
    a, b = socket.socketpair()
    child = mp.get_context("fork").Process(target=_lockstep, args=(b, steps))
    t = time.perf_counter()
    child.start()
    _lockstep(a, steps)
    child.join()
    two = time.perf_counter() - t
    a.close(), b.close()
    return one / two


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--repeats", type=int, default=3)
    a = p.parse_args()
    rows = []
    for rep in range(a.repeats):
        rows.append((free(), lockstep()))
        print(f"repeat {rep + 1}/{a.repeats}: free {rows[-1][0]:.2f}x, lockstep "
              f"{rows[-1][1]:.2f}x", flush=True)
    print(f"median: free {statistics.median(r[0] for r in rows):.2f}x, lockstep "
          f"{statistics.median(r[1] for r in rows):.2f}x")


if __name__ == "__main__":
    main()
