"""A faulty link between two nodes, for fault injection: it loses messages, and delays them
by a fixed time plus a random jitter, keeping their order (as a reliable DDS link would).

Times are integers in nanoseconds from the caller's clock; the random choices are a pure
function of the seed and of the order of the messages, so a run can be repeated.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

T = TypeVar("T")


@dataclass(frozen=True)
class LinkParams:
    """drop: probability that a message is lost, in [0, 1].
    delay_ms: fixed delay of every message [ms].
    jitter_ms: a further delay drawn uniformly in [0, jitter_ms] per message [ms].
    pass_first: messages let through untouched before the faults start (a fault mid-run).
    seed: seed of the random choices.
    """

    drop: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    pass_first: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.drop) and 0.0 <= self.drop <= 1.0):
            raise ValueError(f"drop must be a probability in [0, 1], got {self.drop!r}")
        for name in ("delay_ms", "jitter_ms"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {getattr(self, name)!r}")
        for name in ("pass_first", "seed"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 0):
                raise ValueError(f"{name} must be an integer >= 0, got {getattr(self, name)!r}")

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
