"""Publishing and receiving the rig's JointState messages (stamps in integer nanoseconds).

Both directions go through :mod:`rig_common.cdr` with raw delivery: rclpy's conversion of a
JointState to Python objects costs ~15 µs a message, the fixed-layout path ~0.5 µs,
and a lockstep step moves seven of them; between nodes of one process, by the hand-off
(:mod:`rig_common.handoff`).
"""
from __future__ import annotations

import math
from typing import Callable

from . import handoff
from .cdr import JointStateLayout, decode_joint_state
from .topics import INTERNALS_TOPIC, Topic

WALL_CLOCK_NS = 10**17
"""Stamps from here on [ns] are wall-clock epoch time (1973 on), stamps below it simulated time
from 0: a lockstep run would need three years of simulated time to reach it."""


def layout(topic: Topic) -> JointStateLayout:
    """The fixed layout of a loop topic's messages (its names and field); for controller/internals,
    whose names are the hosted controller's, read :class:`ByName`."""
    return (ByName if topic.name == INTERNALS_TOPIC.name else JointStateLayout)(topic.names, topic.field)


class ByName(JointStateLayout):
    """The fixed layout's fast read, and else any JointState of its field whose names include the
    layout's last (y_d for the internals), its values put in the layout's order by name, NaN for
    the names it does not have: the internals of a controller other than the paper's
    (rig_controllers.controller_node) read as the paper's columns."""

    def __init__(self, names: tuple[str, ...], field: str) -> None:
        super().__init__(names, field)
        self._names, self._field = names, field

    def read(self, raw: bytes) -> tuple[int, tuple[float, ...]] | None:
        found = super().read(raw)
        if found is not None:
            return found
        try:
            message = decode_joint_state(raw)
        except ValueError:
            return None
        values = getattr(message, self._field)
        if len(values) != len(message.names) or self._names[-1] not in message.names:
            return None
        named = dict(zip(message.names, values, strict=True))
        return message.stamp_ns, tuple(named.get(name, math.nan) for name in self._names)


class JointStateWriter:
    """A publisher of the topic's JointState messages: its names and its one filled field (other
    ``names`` make malformed messages, for tests). A reader of the same layout in this process
    gets the (stamp, values) pair itself (rig_common.handoff), its values as floats in a tuple:
    what the bytes would give it, and immutable."""

    def __init__(self, node, topic: Topic, names: tuple[str, ...] | None = None) -> None:
        self._pub = node.create_publisher(topic.msg_type, topic.name, topic.qos)
        self._layout = JointStateLayout(topic.names if names is None else names, topic.field)
        self._out = handoff.HANDOFF.outlet(node, self._pub, self._layout.kind, self._layout.encode_value)
        self.topic = topic.name
        self.count = 0
        """Messages published so far."""

    def publish(self, ns: int, values) -> None:
        self._out.publish((ns, tuple(map(float, values))))
        self.count += 1

    def subscribers(self) -> int:
        """Matched subscriptions."""
        return self._out.subscribers()


def describe(raw: bytes, names: tuple[str, ...], field: str) -> str:
    """Why ``raw`` is not a JointState with exactly ``names`` and one ``field`` value each."""
    try:
        msg = decode_joint_state(raw)
    except ValueError as error:
        return str(error)
    return (f"expected names {list(names)} with {len(names)} {field} values, "
            f"got names {list(msg.names)} with {len(getattr(msg, field))}")


def subscribe(node, topic: Topic, callback: Callable[[int, tuple], None], rejected: Callable[[str], None],
              qos=None, lockstep: bool | None = None, mixed: Callable[[str, int], None] | None = None):
    """A raw subscription (with the topic's QoS unless ``qos``): ``callback(stamp_ns, values)``
    for each message with the topic's names and field, ``rejected(reason)`` for any other; with
    ``lockstep`` given, ``mixed(topic name, stamp)`` instead for a stamp of the other mode."""
    fixed = layout(topic)
    read = fixed.read
    checked = lockstep is not None

    def take(message: tuple[int, tuple]) -> None:
        if checked and (message[0] >= WALL_CLOCK_NS) == lockstep:
            mixed(topic.name, message[0])
        else:
            callback(*message)

    def receive(raw: bytes) -> None:
        message = read(raw)
        if message is None:
            rejected(f"{topic.name}: {describe(raw, topic.names, topic.field)}")
        else:
            take(message)
    return handoff.subscribe(node, topic.msg_type, topic.name, receive, topic.qos if qos is None else qos,
                             fixed.kind, take)
