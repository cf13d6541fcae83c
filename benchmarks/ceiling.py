"""The machine's own 2-process ceilings, the bounds any sharding can reach here.

    python benchmarks/ceiling.py [--repeats 3]

* free: the same pure-Python loop twice in 1 process, then once in each of 2 processes at once;
* lockstep: the same, cut into steps of ~20 ms of work (one 256-drifter shard's step), the two
  processes swapping 16 bytes over a socket pair after every step, as shards do.  On a machine
  whose two vCPUs change speed independently (shared hosts, steal time), the lockstep pays the
  slower one at every step: ``shard_speedup.py`` runs it interleaved with its own repeats.

Both alternate 1-process and 2-process pieces (10 blocks of 15 steps): the vCPUs' speed moves
over seconds, and one long piece of each would measure the moment as much as the machine.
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


def _swap(sock, buf) -> None:
    sock.sendall(buf)
    view = memoryview(buf)
    while view:
        view = view[sock.recv_into(view):]


def _lockstep(sock, steps: int) -> None:
    """One side's piece of a lockstep: a swap after every step."""
    buf = bytearray(16)
    for _ in range(steps):
        _chunk()
        _swap(sock, buf)


def _free(sock, steps: int) -> None:
    """One side's piece running free: the same work, one swap at its end."""
    _chunk(WORK * steps)
    _swap(sock, bytearray(1))


def _child(piece, sock, blocks: int, steps: int) -> None:
    go = bytearray(1)
    for _ in range(blocks):
        sock.recv_into(go)  # the parent's serial block is over: our half of a 2-process one
        piece(sock, steps)


def _ratio(piece, steps: int, blocks: int) -> float:
    """``2 * steps`` steps of work in 1 process / ``steps`` in each of 2 doing ``piece``, in
    ``blocks`` alternating pieces (the vCPUs' speed moves over seconds: both sides see it)."""
    a, b = socket.socketpair()
    per = steps // blocks
    child = mp.get_context("fork").Process(target=_child, args=(piece, b, blocks, per))
    child.start()
    one = two = 0.0
    for _ in range(blocks):
        t = time.perf_counter()
        for _ in range(2 * per):
            _chunk()
        one += time.perf_counter() - t
        t = time.perf_counter()
        a.sendall(b"g")
        piece(a, per)
        two += time.perf_counter() - t
    child.join()
    a.close(), b.close()
    return one / two


def free(steps: int = STEPS, blocks: int = 10) -> float:
    """Two loops in 1 process / in 2 processes at once (wall ratio)."""
    return _ratio(_free, steps, blocks)


def lockstep(steps: int = STEPS, blocks: int = 10) -> float:
    """The same, the two processes swapping 16 bytes after every step."""
    return _ratio(_lockstep, steps, blocks)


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
