"""The lockstep protocol, without ROS (docs/architecture.md, "Two modes").

The plant sends sample k stamped k·dt and waits for the applied voltage that answers it
(:class:`Sender`: resend an unanswered sample, give up after a timeout). Every other node
answers a stamp once it has all its inputs for that stamp (:class:`Receiver`: pairing by
stamp), and answers a repeated sample (a resend) with the answer it stored, without stepping
twice. :class:`Pace` holds the plant's next sample back to a chosen share of real time. Times are
integers in nanoseconds passed in by the caller, so that the protocol is tested on simulated time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Generic, TypeVar

A = TypeVar("A")
PENDING_LIMIT = 10_000
"""Unpaired stamps held per input before the stale ones are dropped (a bag player may run
~2 s of reference ahead of the graph)."""


@dataclass(slots=True)
class Repeat(Generic[A]):
    """A resent sample: publish ``answer`` again. (Slotted, not frozen: made each step, and a frozen
    dataclass takes twice as long to make.)"""

    answer: A


@dataclass(slots=True)
class Ready:
    """Every input of a new stamp has arrived: step with ``values`` (one per input)."""

    values: tuple


class Receiver(Generic[A]):
    """The inputs of a node that answers each stamp once.

    ``inputs`` names them; the first is the one the plant resends, so a repeat of it is
    answered again, while a repeat of another input (the reference the reference node sends
    again on a resent /clock tick) is ignored."""

    def __init__(self, inputs: tuple[str, ...] = ("sample",)) -> None:
        self._inputs = inputs
        self._index = {name: i for i, name in enumerate(inputs)}
        self._pending: list[dict[int, object]] = [{} for _ in inputs]
        self._answered: tuple[int, A] | None = None
        self._last: float = -math.inf
        """The latest stamp answered."""

    def receive(self, stamp: int, value: object, input_name: str | None = None) -> Repeat[A] | Ready | None:
        """What to do with ``value`` for ``stamp`` on one input (the first by default)."""
        index = 0 if input_name is None else self._index[input_name]
        if stamp <= self._last:
            if index == 0 and stamp == self._last:
                return Repeat(self._answered[1])
            return None  # already answered
        pending = self._pending
        if len(pending) == 1:  # nothing to pair
            return Ready((value,))
        pending[index][stamp] = value
        for held in pending:
            if stamp not in held:
                return None
        values = tuple([held.pop(stamp) for held in pending])
        for held in pending:  # stamps come in order: only a stray publisher piles up old ones
            if len(held) > PENDING_LIMIT:
                for old in [s for s in held if s < stamp]:
                    del held[old]
        return Ready(values)

    @property
    def held(self) -> int:
        """Values held for stamps that wait for another input."""
        return sum(len(pending) for pending in self._pending)

    def answered(self, stamp: int, answer: A) -> None:
        """Store the answer to ``stamp``, for a repeat."""
        self._answered = (stamp, answer)
        self._last = stamp


class Due(Enum):
    NOTHING = "nothing"
    RESEND = "resend"
    TIMEOUT = "timeout"


@dataclass
class Sender:
    """The plant's side: one outstanding sample at a time.

    resend_after_ns: an unanswered sample is sent again this long after it last went out;
    timeout_ns: once the run has had its first answer, a sample unanswered this long after it
        first went out ends the run (before it, the graph may still be starting)."""

    resend_after_ns: int
    timeout_ns: int
    stamp: int | None = None
    """The outstanding sample's stamp (None: none outstanding)."""
    answers: int = 0
    resends: int = 0
    _first_sent: int = field(default=0, repr=False)
    _last_sent: int = field(default=0, repr=False)

    def sent(self, stamp: int, now: int) -> None:
        """Sample ``stamp`` went out for the first time at ``now``."""
        self.stamp, self._first_sent, self._last_sent = stamp, now, now

    def answer(self, stamp: int) -> bool:
        """An answer for ``stamp`` arrived: True if it answers the outstanding sample (which is
        then no longer outstanding), False for a repeat or a stray stamp."""
        if stamp != self.stamp:
            return False
        self.stamp = None
        self.answers += 1
        return True

    def due(self, now: int) -> Due:
        """What the outstanding sample needs at ``now``; a RESEND counts as sent again."""
        if self.stamp is None:
            return Due.NOTHING
        if self.answers > 0 and now - self._first_sent > self.timeout_ns:
            return Due.TIMEOUT
        if now - self._last_sent > self.resend_after_ns:
            self._last_sent = now
            self.resends += 1
            return Due.RESEND
        return Due.NOTHING


PACE_MAX = 1000.0
"""The largest real-time factor a run can be held to: a step a microsecond, beyond what any graph
here goes (a lockstep step takes ~45 µs in one executor)."""
PACE_LAG_NS = 20_000_000
"""[ns] A paced run this far behind its schedule starts a new one from now instead of catching up in
a burst: twice the plant's 10-ms lockstep timer, which is when a held sample is looked at again."""


@dataclass
class Pace:
    """At most ``factor`` simulated seconds per wall second (0: no limit): step k is due at the wall
    time of the schedule's anchor plus (k − the anchor's k)·period/factor. The schedule starts at
    the first step asked about, again after a change of factor, and again when the run has fallen
    PACE_LAG_NS behind it (a graph slower than the factor runs as fast as it can)."""

    period_ns: int
    factor: float = 0.0
    _anchor: tuple[int, int] | None = field(default=None, repr=False)
    """(step, wall time [ns]) the schedule counts from."""

    def set_factor(self, factor: float) -> None:
        if factor != self.factor:
            self.factor, self._anchor = factor, None

    def due(self, step: int, now: int) -> bool:
        """Whether step ``step`` may start at wall time ``now``."""
        if self.factor <= 0:
            return True
        if self._anchor is not None:
            k0, t0 = self._anchor
            late = now - (t0 + (step - k0) * self.period_ns / self.factor)
            if late < 0:
                return False
            if late <= PACE_LAG_NS:
                return True
        self._anchor = (step, now)
        return True
