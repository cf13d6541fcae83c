"""An acoustic link from one drifter (the sender) to one neighbour (the receiver), as a pure model.

The sender transmits one message per ``period``: a snapshot of every signal it sends, taken at
the first communication point at or after each slot ``k * period``.  Each message is lost with
probability ``loss``; a message that is not lost arrives ``delay`` seconds after it was sent
(at the first communication point at or after that).  The receiver holds the last message that
arrived (hold-last) with its send time ``t_sent``; before the first one it holds the start values
and ``t_sent = NOT_SENT``.  With every message that arrives the receiver also measures the range
(acoustic two-way travel time): the signed along-wave offset ``x_sender - x_receiver`` at the send
time, plus a zero-mean normal error of standard deviation ``range_sigma``.

The draws are counter-based: whether message ``k`` of link ``stream`` is lost, and its range
error, depend only on ``(seed, stream, k)`` (``draws``: a hash, no generator state), so the link FMU and
the monolithic reference, which call this same model, lose the same messages and measure the
same ranges, whatever else either of them draws.  With a constant delay messages arrive in the
order they were sent: what is held never gets older (docs/links.md).
"""
from __future__ import annotations

import hashlib
import math
import struct
from dataclasses import dataclass

NOT_SENT = -1e300  #: ``t_sent`` before the first message arrived (no message held yet)
EPS = _EPS = 1e-9  #: relative tolerance on times (slots and arrivals on the communication grid)
_TO_UNIT = 2.0 ** -53


def _late(t: float, due: float) -> bool:
    """``t`` has reached ``due`` (to rounding of the communication grid)."""
    return t >= due - _EPS * max(1.0, abs(due))


@dataclass(frozen=True)
class Message:
    t_arrive: float  #: when it reaches the receiver [s]
    t_sent: float  #: when the sender's signals were taken [s]
    values: tuple  #: the sender's signals at t_sent, in the link's input order
    range: float  #: measured x_sender - x_receiver at t_sent [m]


def draws(seed: int, stream: int, k: int) -> tuple[float, float]:
    """(uniform in [0, 1), standard normal) of message ``k`` on link ``stream``: a BLAKE2b hash
    of the three numbers gives three independent 53-bit uniforms: one for the loss, two for the
    normal (Box-Muller).  ~10 us, where seeding a numpy Generator per message costs ~120 us;
    the same numbers on every platform and numpy version."""
    digest = hashlib.blake2b(struct.pack("<qqq", int(seed), int(stream), int(k)),
                             digest_size=24).digest()
    a, b, c = struct.unpack("<QQQ", digest)
    u = (a >> 11) * _TO_UNIT  # loss
    u1, u2 = 1.0 - (b >> 11) * _TO_UNIT, (c >> 11) * _TO_UNIT  # u1 in (0, 1]
    return u, math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


class Link:
    """One directed link; ``outputs(t, ...)`` is what the receiver holds at t (pure), ``advance``
    commits the communication point t (send what is due, deliver what has arrived)."""

    def __init__(self, delay: float, period: float, loss: float, range_sigma: float = 0.0,
                 seed: int = 0, stream: int = 0):
        if not (delay >= 0.0 and period > 0.0 and 0.0 <= loss < 1.0 and range_sigma >= 0.0):
            raise ValueError(f"link: delay {delay!r} >= 0, period {period!r} > 0, loss {loss!r} "
                             f"in [0, 1) and range_sigma {range_sigma!r} >= 0 expected")
        self.delay, self.period, self.loss, self.range_sigma = delay, period, loss, range_sigma
        self.seed, self.stream = int(seed), int(stream)
        self.next_slot = 0  #: number of the next message slot
        self.queue: list[Message] = []  #: sent, not lost, not yet arrived (in sending order)
        self.held: Message | None = None  #: the last message that arrived
        self.sent = self.lost = 0  #: messages sent and lost so far
        self._draws: tuple[int, tuple[float, float]] | None = None  # the last slot's draws

    def slot(self, t: float) -> int | None:
        """The message slot due at t (the latest one reached), or None if none is due."""
        if not _late(t, self.next_slot * self.period):
            return None
        k = int(math.floor(t / self.period + _EPS))
        while k > self.next_slot and not _late(t, k * self.period):
            k -= 1
        return max(k, self.next_slot)

    def _draw(self, k: int) -> tuple[float, float]:
        if self._draws is None or self._draws[0] != k:
            self._draws = (k, draws(self.seed, self.stream, k))
        return self._draws[1]

    def message(self, t: float, values: tuple, x_sender: float, x_receiver: float):
        """(slot, the message sent at t or None if it is lost), or None if no slot is due."""
        k = self.slot(t)
        if k is None:
            return None
        u, noise = self._draw(k)
        if u < self.loss:
            return k, None
        return k, Message(t + self.delay, t, tuple(values),
                          x_sender - x_receiver + self.range_sigma * noise)

    def outputs(self, t: float, values: tuple, x_sender: float, x_receiver: float):
        """The message the receiver holds at t, given the sender's signals at t (None: nothing
        arrived yet); pure: call it as often as needed between two ``advance``."""
        held = self.held
        for m in self.queue:
            if not _late(t, m.t_arrive):
                break
            held = m
        sent = self.message(t, values, x_sender, x_receiver)
        if sent is not None and sent[1] is not None and _late(t, sent[1].t_arrive):
            held = sent[1]  # no delay: it arrives at once
        return held

    def advance(self, t: float, values: tuple, x_sender: float, x_receiver: float) -> None:
        """Commit the communication point t: send what is due, take in what has arrived."""
        sent = self.message(t, values, x_sender, x_receiver)
        if sent is not None:
            k, m = sent
            self.next_slot = k + 1
            self.sent += 1
            if m is None:
                self.lost += 1
            else:
                self.queue.append(m)
        while self.queue and _late(t, self.queue[0].t_arrive):
            self.held = self.queue.pop(0)


def hop_time(delay: float, period: float, loss: float, miss: float = 1e-3) -> float:
    """A budget for one hop of news along the line [s]: the delay plus as many periods as it
    takes for ``miss`` to bound the chance that every one of those messages was lost
    (loss ** n <= miss), so a surfacing time flooded with this budget per hop reaches every
    drifter before it is due in all but a ``miss``-small fraction of hops (docs/links.md)."""
    tries = 1 if loss <= 0.0 else max(1, math.ceil(math.log(miss) / math.log(loss)))
    return delay + tries * period
