"""A faulty link between two nodes, for fault injection: it loses messages, and delays them
by a fixed time plus a random jitter, keeping their order (as a reliable DDS link would).

Times are integers in nanoseconds from the caller's clock; the random choices are a pure
function of the seed and of the order of the messages, so a run can be repeated.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from rig_common.schema import param, parameter_set

T = TypeVar("T")


@dataclass(frozen=True)
@parameter_set
class LinkParams:
    """A faulty link: losses, and a fixed delay plus a random jitter per message."""

    drop: float = param(0.0, "probability that a message is lost", ge=0.0, le=1.0, read_only=True)
    delay_ms: float = param(0.0, "fixed delay of every message", "ms", ge=0.0, le=10000.0, read_only=True)
    jitter_ms: float = param(0.0, "further delay, uniform in [0, jitter_ms] per message", "ms", ge=0.0,
                             le=10000.0, read_only=True)
    pass_first: int = param(0, "messages relayed untouched before the faults start (a fault mid-run)", ge=0,
                            read_only=True)
    seed: int = param(0, "seed of the random losses and jitter", ge=0, read_only=True)

    @property
    def delays(self) -> bool:
        return self.delay_ms > 0.0 or self.jitter_ms > 0.0


class Link(Generic[T]):
    """send() what arrives; due() gives what is to be delivered by then, in order."""

    def __init__(self, params: LinkParams) -> None:
        self.params = params
        self._rng = np.random.default_rng(params.seed)
        self._queue: deque[tuple[int, T]] = deque()
        self.sent = self.dropped = 0

    def send(self, now: int, item: T) -> None:
        p = self.params
        self.sent += 1
        if self.sent <= p.pass_first:
            self._queue.append((now, item))
            return
        lost, jitter = self._rng.random(2)
        if lost < p.drop:
            self.dropped += 1
            return
        due = now + round((p.delay_ms + jitter * p.jitter_ms) * 1e6)
        if self._queue:
            due = max(due, self._queue[-1][0])  # in order: never before the one sent earlier
        self._queue.append((due, item))

    def due(self, now: int) -> list[T]:
        out = []
        while self._queue and self._queue[0][0] <= now:
            out.append(self._queue.popleft()[1])
        return out

    def __len__(self) -> int:
        return len(self._queue)
