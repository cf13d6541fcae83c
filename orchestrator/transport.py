"""How the shards of one mission talk: one small interface, two carriers.

A shard needs three things of its transport (``orchestrator/shards.py``): each step, swap a few
numbers with its line neighbours (``exchange``: fixed-size float64 arrays, the hot path); at each
record, send its records and status to rank 0 (``gather``) and hear the verdict (``bcast``).
Every wait has a deadline: a peer that does not answer in ``timeout`` seconds raises
``PeerTimeout``, one whose process ended raises ``PeerLost`` - never a hang.

* ``SocketTransport``: processes on this machine (``drifters run --processes N``), one Unix
  socket pair per pair of shards that talk (neighbours, and rank 0 with each).  Measured on the
  2-core development machine: a pipe or socket round trip costs ~20-40 us, a
  ``multiprocessing.Barrier`` wait ~100 us and a ``multiprocessing.Connection`` round trip ~110
  us (its framing and ``poll``), so the hot path reads raw bytes into the numpy arrays and only
  calls ``poll`` when nothing has arrived yet (benchmarks/shard_cost.py).
* ``MPITransport``: ranks of ``mpirun -n K drifters run MISSION --mpi``, on one machine or many
  (mpi4py; nonblocking calls polled against the deadline, since MPI's blocking ones cannot time
  out).
"""
from __future__ import annotations

import pickle
import select
import socket
import struct
import sys
import time

import numpy as np

DEFAULT_TIMEOUT = 60.0  #: seconds a shard waits for another before giving up on it
_LENGTH = struct.Struct("<q")


class TransportError(RuntimeError):
    """The run cannot go on: a shard is gone or does not answer (the message says which)."""

    def __init__(self, message: str, peer: int):
        super().__init__(message)
        self.peer = peer


class PeerLost(TransportError):
    pass


class PeerTimeout(TransportError):
    pass


class Transport:
    """``rank`` of ``size`` shards; rank 0 records and decides."""

    rank: int
    size: int
    timeout: float

    def exchange(self, sends, recvs) -> None:
        """Send each ``(peer, array)`` of sends, fill each ``(peer, array)`` of recvs."""
        raise NotImplementedError

    def gather(self, obj) -> list | None:
        """Rank 0 gets every rank's obj (its own first); the others get None."""
        raise NotImplementedError

    def bcast(self, obj=None):
        """Rank 0's obj, on every rank."""
        raise NotImplementedError

    def close(self) -> None:
        pass

    def finish(self, code: int) -> int:
        """At the end of the process: the exit code (MPI: end every rank if the run broke)."""
        return code


class SocketTransport(Transport):
    """Shards as local processes, joined by Unix socket pairs (see ``socket_links``)."""

    def __init__(self, rank: int, size: int, links: dict, timeout: float = DEFAULT_TIMEOUT):
        self.rank, self.size, self.timeout = rank, size, timeout
        self.links = links  # peer rank -> socket
        self._poll = {}
        for peer, sock in links.items():
            sock.setblocking(False)
            poller = select.poll()
            poller.register(sock, select.POLLIN)
            self._poll[peer] = poller

    # -- bytes -----------------------------------------------------------------------------------
    def _wait(self, peer: int, deadline: float, events=select.POLLIN) -> None:
        if events == select.POLLIN:
            poller = self._poll[peer]
        else:
            poller = select.poll()
            poller.register(self.links[peer], events)
        left = deadline - time.monotonic()
        if left <= 0 or not poller.poll(1000 * left):
            raise PeerTimeout(f"shard {peer} did not answer within {self.timeout:g} s", peer)

    def _send(self, peer: int, data, deadline: float) -> None:
        view = memoryview(data).cast("B")
        sock = self.links[peer]
        while view:
            try:
                view = view[sock.send(view):]
            except BlockingIOError:
                self._wait(peer, deadline, select.POLLOUT)
            except OSError:  # EPIPE, ECONNRESET: its process ended
                raise PeerLost(f"shard {peer} is gone (its process ended)", peer) from None

    def _recv_into(self, peer: int, data, deadline: float) -> None:
        view = memoryview(data).cast("B")
        sock = self.links[peer]
        while view:
            try:
                got = sock.recv_into(view)
            except BlockingIOError:
                self._wait(peer, deadline)
                continue
            except OSError:
                got = 0
            if not got:
                raise PeerLost(f"shard {peer} is gone (its process ended)", peer)
            view = view[got:]

    def _send_obj(self, peer: int, obj, deadline: float) -> None:
        payload = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
        self._send(peer, _LENGTH.pack(len(payload)) + payload, deadline)

    def _recv_obj(self, peer: int, deadline: float):
        head = bytearray(_LENGTH.size)
        self._recv_into(peer, head, deadline)
        payload = bytearray(_LENGTH.unpack(head)[0])
        self._recv_into(peer, payload, deadline)
        return pickle.loads(payload)

    # -- the interface ---------------------------------------------------------------------------
    def exchange(self, sends, recvs) -> None:
        deadline = time.monotonic() + self.timeout
        for peer, array in sends:  # a few hundred bytes: never blocks on the socket buffer
            self._send(peer, array, deadline)
        for peer, array in recvs:
            self._recv_into(peer, array, deadline)

    def gather(self, obj):
        deadline = time.monotonic() + self.timeout
        if self.rank:
            self._send_obj(0, obj, deadline)
            return None
        return [obj] + [self._recv_obj(peer, deadline) for peer in range(1, self.size)]

    def bcast(self, obj=None):
        deadline = time.monotonic() + self.timeout
        if self.rank:
            return self._recv_obj(0, deadline)
        for peer in range(1, self.size):
            self._send_obj(peer, obj, deadline)
        return obj

    def close(self) -> None:
        for sock in self.links.values():
            sock.close()
        self.links.clear()


def socket_links(size: int) -> dict[int, dict[int, socket.socket]]:
    """rank -> {peer: socket} for ``size`` local shards: each shard with its line neighbours and
    rank 0 with every shard (shard 1 is both, over one pair: the message order is fixed)."""
    pairs = {(r, r + 1) for r in range(size - 1)} | {(0, r) for r in range(1, size)}
    ends: dict[int, dict[int, socket.socket]] = {r: {} for r in range(size)}
    for a, b in sorted(pairs):
        ends[a][b], ends[b][a] = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    return ends


class MPITransport(Transport):
    """Shards as MPI ranks (``COMM_WORLD`` by default)."""

    EXCHANGE, GATHER, BCAST = 11, 12, 13

    def __init__(self, comm=None, timeout: float = DEFAULT_TIMEOUT):
        from mpi4py import MPI

        self.MPI = MPI
        self.comm = comm if comm is not None else MPI.COMM_WORLD
        self.rank, self.size, self.timeout = self.comm.Get_rank(), self.comm.Get_size(), timeout
        self._pending = []  # sends not known to be complete yet (completed at the next wait)
        self.started = False  # a message was sent or awaited: the ranks depend on each other
        self.clean = False  # the shards' protocol ended as agreed (set by orchestrator/shards)
        self.committed = False  # every rank accepted the input: the others wait for this one

    def _wait(self, requests, peers) -> None:
        """Poll until all requests complete: spin briefly, then back off (MPI's own blocking
        calls would spin just as hard, and could never time out)."""
        test_all = self.MPI.Request.Testall
        if test_all(requests):
            return
        deadline = time.monotonic() + self.timeout
        pause = 0.0
        while not test_all(requests):
            if time.monotonic() > deadline:
                late = [p for p, r in zip(peers, requests) if not r.Test()]
                peer = late[0] if late else peers[0]
                raise PeerTimeout(f"shard {peer} did not answer within {self.timeout:g} s", peer)
            if pause:
                time.sleep(pause)
            pause = min(1e-3, pause * 2 or 1e-6)

    def exchange(self, sends, recvs) -> None:
        comm = self.comm
        self.started = True
        requests = [comm.Irecv(array, source=peer, tag=self.EXCHANGE) for peer, array in recvs]
        requests += [comm.Isend(array, dest=peer, tag=self.EXCHANGE) for peer, array in sends]
        self._wait(requests, [p for p, _ in recvs] + [p for p, _ in sends])

    def _recv_obj(self, peer: int, tag: int):
        self.started = True
        comm, status = self.comm, self.MPI.Status()
        deadline = time.monotonic() + self.timeout
        pause = 0.0
        while not comm.Iprobe(source=peer, tag=tag, status=status):
            if time.monotonic() > deadline:
                raise PeerTimeout(f"shard {peer} did not answer within {self.timeout:g} s", peer)
            if pause:
                time.sleep(pause)
            pause = min(1e-3, pause * 2 or 1e-6)
        return comm.recv(source=peer, tag=tag)

    def _send_obj(self, peer: int, obj, tag: int) -> None:
        self.started = True
        self._pending = [r for r in self._pending if not r.Test()]
        self._pending.append(self.comm.isend(obj, dest=peer, tag=tag))

    def gather(self, obj):
        if self.rank:
            self._send_obj(0, obj, self.GATHER)
            return None
        return [obj] + [self._recv_obj(peer, self.GATHER) for peer in range(1, self.size)]

    def bcast(self, obj=None):
        if self.rank:
            return self._recv_obj(0, self.BCAST)
        for peer in range(1, self.size):
            self._send_obj(peer, obj, self.BCAST)
        return obj

    def close(self) -> None:
        if self._pending:  # let the last messages leave before MPI is finalised
            try:
                self._wait(self._pending, [0] * len(self._pending))
            except PeerTimeout:
                pass
            self._pending = []

    def finish(self, code: int) -> int:
        """A run that broke off (a rank lost, a timeout, a second Ctrl-C) leaves ranks waiting
        in MPI: end them all with MPI_Abort, after this rank has written and said everything."""
        self.close()
        if (self.started or self.committed) and not self.clean:
            sys.stdout.flush()
            sys.stderr.flush()
            self.comm.Abort(code or 1)
        return code
