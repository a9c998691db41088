"""The graph's topics as Foxglove channels, and what forwards one topic's messages to its channel.

A channel carries a topic's serialized messages as they travel in ROS (message encoding ``cdr``)
under the topic's full ROS name, with a ``ros2msg`` schema: the same definition text that
rig_bag writes into bags, so that the Foxglove app decodes live data and recorded data alike.
"""
from __future__ import annotations

import time
from typing import Callable

import foxglove

from rig_bag.definitions import message_definition
from rig_common.topics import Topic

MESSAGE_ENCODING = "cdr"
SCHEMA_ENCODING = "ros2msg"


def channel(topic: Topic, full_name: str) -> foxglove.Channel:
    """A channel for ``topic``, published under ``full_name`` (the topic's resolved ROS name)."""
    schema = foxglove.Schema(name=topic.type_name, encoding=SCHEMA_ENCODING,
                             data=message_definition(topic.type_name).encode())
    return foxglove.Channel(full_name, schema=schema, message_encoding=MESSAGE_ENCODING)


class Relay:
    """One topic's way to its channel: ``forward(raw)`` logs a message's bytes at most
    ``max_rate_hz`` messages a second of wall time (0: every one), with the log time
    ``log_time(raw)`` [ns] (None: its receipt, wall clock). The ROS subscription feeding it exists
    only while some client subscribes to the channel."""

    def __init__(self, topic: Topic, channel: foxglove.Channel, max_rate_hz: float = 0.0,
                 clock: Callable[[], int] = time.time_ns, log_time: Callable[[bytes], int] | None = None) -> None:
        self.topic, self.channel, self._clock, self._log_time = topic, channel, clock, log_time
        self.clients = 0
        """Client subscriptions to the channel (the SDK's subscribes less its unsubscribes)."""
        self.subscription = None
        self.forwarded = 0
        """Messages logged to the channel."""
        self.skipped = 0
        """Messages not logged: within ``max_rate_hz`` of the previous one."""
        self._next_ns = 0
        self.set_rate(max_rate_hz)

    def set_rate(self, max_rate_hz: float) -> None:
        self._period_ns = round(1e9 / max_rate_hz) if max_rate_hz > 0 else 0

    def forward(self, raw: bytes) -> None:
        now = self._clock()
        if self._period_ns:
            if now < self._next_ns:
                self.skipped += 1
                return
            # one period after this slot, so that jitter does not lower the rate; after a pause, from now
            late = now - self._next_ns >= self._period_ns
            self._next_ns = (now if late else self._next_ns) + self._period_ns
        self.channel.log(raw, log_time=now if self._log_time is None else self._log_time(raw))
        self.forwarded += 1
