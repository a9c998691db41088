"""The graph's topics as Foxglove channels, and what forwards one topic's messages to its channel.

A channel carries a topic's serialized messages as they travel in ROS (message encoding ``cdr``)
under the topic's full ROS name, with a ``ros2msg`` schema: the same definition text that
rig_bag writes into bags, so that the Foxglove app decodes live data and recorded data alike.
The rig's own topics are channels from the start; any other topic once the bridge discovers a
publisher of it (:func:`reader_qos`), as foxglove_bridge offers every topic of a robot.
"""
from __future__ import annotations

import time
from collections import deque
from typing import Callable

import foxglove
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_endpoint_info import TopicEndpointInfo

from rig_bag.definitions import message_class, message_definition

MESSAGE_ENCODING = "cdr"
SCHEMA_ENCODING = "ros2msg"
DISCOVERED_DEPTH = 1000
"""The history the bridge reads a discovered topic with, and keeps of a transient-local one for
each client that subscribes later: what rcl's /rosout publishers keep."""


def channel(full_name: str, type_name: str) -> foxglove.Channel:
    """A channel for the topic ``full_name`` (its resolved ROS name) of the type ``type_name``
    ("pkg/msg/Type"); rig_bag.definitions.UnknownType where no definition is installed."""
    schema = foxglove.Schema(name=type_name, encoding=SCHEMA_ENCODING, data=message_definition(type_name).encode())
    return foxglove.Channel(full_name, schema=schema, message_encoding=MESSAGE_ENCODING)


def reader_qos(publishers: list[TopicEndpointInfo]) -> QoSProfile:
    """A reader every publisher of a discovered topic matches, as foxglove_bridge and rosbag2
    adapt theirs: reliable only if all of them are, transient local only if all of them are."""
    def every(policy) -> bool:
        return all(policy(p.qos_profile) for p in publishers)
    reliable = every(lambda q: q.reliability == ReliabilityPolicy.RELIABLE)
    transient = every(lambda q: q.durability == DurabilityPolicy.TRANSIENT_LOCAL)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DISCOVERED_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE)


def transient_local(qos: QoSProfile) -> bool:
    return qos.durability == DurabilityPolicy.TRANSIENT_LOCAL


class Relay:
    """One topic's way to its channel: ``forward(raw)`` logs a message's bytes at most
    ``max_rate_hz`` messages a second of wall time (0: every one; a relay that does not
    ``decimate`` forwards every one whatever the rate), with the log time ``log_time(raw)`` [ns]
    (None: its receipt, wall clock). The ROS subscription feeding it (to ``name``, a ``msg_type``
    read with ``qos``) exists only while some client subscribes to the channel, or for as long as
    the relay keeps a ``history`` (the last that many messages, each replayed to a client that
    subscribes later, as a transient-local reader joining late gets them)."""

    def __init__(self, channel: foxglove.Channel, name: str, msg_type: type, qos: QoSProfile,
                 max_rate_hz: float = 0.0, clock: Callable[[], int] = time.time_ns,
                 log_time: Callable[[bytes], int] | None = None, decimate: bool = True, history: int = 0) -> None:
        self.channel, self.name, self.msg_type, self.qos = channel, name, msg_type, qos
        self._clock, self._log_time, self._decimate = clock, log_time, decimate
        self.history: deque[tuple[bytes, int]] | None = deque(maxlen=history) if history else None
        """The last messages and their log times (None: the relay keeps none)."""
        self.clients = 0
        """Client subscriptions to the channel (the SDK's subscribes less its unsubscribes)."""
        self.subscription = None
        self.forwarded = 0
        """Messages logged to the channel."""
        self.skipped = 0
        """Messages not logged: within ``max_rate_hz`` of the previous one."""
        self._next_ns = 0
        self.set_rate(max_rate_hz)

    @classmethod
    def discovered(cls, full_name: str, type_name: str, publishers: list[TopicEndpointInfo],
                   **kwargs) -> Relay:
        """The relay of a topic outside the rig; UnknownType where its type is not installed. A
        transient-local topic (/rosout) keeps a history and forwards every message."""
        msg_type = message_class(type_name)  # before the channel, which would be left open otherwise
        qos = reader_qos(publishers)
        latched = transient_local(qos)
        return cls(channel(full_name, type_name), full_name, msg_type, qos, decimate=not latched,
                   history=DISCOVERED_DEPTH if latched else 0, **kwargs)

    def set_rate(self, max_rate_hz: float) -> None:
        self._period_ns = round(1e9 / max_rate_hz) if max_rate_hz > 0 and self._decimate else 0

    def replay(self, sink_id: int) -> None:
        """The history, in order, to one sink (a client of the server) only."""
        for raw, log_time in self.history or ():
            self.channel.log(raw, log_time=log_time, sink_id=sink_id)

    def forward(self, raw: bytes) -> None:
        now = self._clock()
        if self._period_ns:
            if now < self._next_ns:
                self.skipped += 1
                return
            # one period after this slot, so that jitter does not lower the rate; after a pause, from now
            late = now - self._next_ns >= self._period_ns
            self._next_ns = (now if late else self._next_ns) + self._period_ns
        log_time = now if self._log_time is None else self._log_time(raw)
        self.channel.log(raw, log_time=log_time)
        if self.history is not None:
            self.history.append((raw, log_time))
        self.forwarded += 1
