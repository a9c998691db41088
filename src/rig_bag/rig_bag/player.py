"""`rig bag play`: republish a bag's raw messages with their recorded timing and QoS."""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import rclpy
from rclpy.duration import Duration
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from rig_common.cdr import encode_clock
from rig_common.runtime import configure_dds, wait_for_readers

from . import definitions
from .bag import BagError
from .reader import BagInfo, iter_messages, read_info, select

WAIT_TIMEOUT_S = 30.0
"""How long --wait-subscribers waits before giving up."""
HELD_BACK_S = 30.0
"""How long a reliable reader that acknowledges nothing may hold the replay back before it fails."""


def message_class(type_name: str) -> type:
    try:
        return definitions.message_class(type_name)
    except definitions.UnknownType as error:
        raise BagError(str(error)) from None


def qos_from(profiles: list) -> QoSProfile:
    """The recorded offered QoS (first profile), as a publisher QoS; rosbag2's default
    (reliable, volatile, keep_last 10) where it says nothing usable. A reliable topic is replayed
    KEEP_ALL: its writer then keeps what a reliable reader has not acknowledged instead of dropping
    it, so that a reader that stalls (stopped for 1 s at --rate 4, it lost 88 of 2,000 messages
    to the recorded KEEP_LAST 1000) holds the replay back (:func:`_publish`) and loses nothing."""
    p = profiles[0] if profiles else {}
    depth = max(p.get("depth") or 0, 1000)  # a deep history absorbs bursts of the sleep-paced loop
    reliability = {"best_effort": ReliabilityPolicy.BEST_EFFORT}.get(p.get("reliability"), ReliabilityPolicy.RELIABLE)
    durability = {"transient_local": DurabilityPolicy.TRANSIENT_LOCAL}.get(p.get("durability"),
                                                                           DurabilityPolicy.VOLATILE)
    reliable = reliability == ReliabilityPolicy.RELIABLE
    history = HistoryPolicy.KEEP_ALL if reliable or p.get("history") == "keep_all" else HistoryPolicy.KEEP_LAST
    return QoSProfile(history=history, depth=depth, reliability=reliability, durability=durability)


def parse_remaps(remaps: list[str]) -> dict[str, str]:
    out = {}
    for remap in remaps:
        source, sep, target = remap.partition(":=")
        if not sep or not source or not target:
            raise BagError(f"--remap {remap!r}: expected FROM:=TO")
        out[source if source.startswith("/") else "/" + source] = target
    return out


@dataclass(frozen=True)
class PlayOptions:
    rate: float = 1.0
    topics: tuple[str, ...] = ()
    clock: float = 0.0
    """/clock's rate [Hz] (0: none)."""
    loop: bool = False
    remaps: tuple[str, ...] = ()
    wait_subscribers: int = 0

    def __post_init__(self) -> None:
        if not (self.rate > 0.0 and self.rate < float("inf")):
            raise BagError(f"--rate must be a finite number > 0, got {self.rate!r}")
        if not (self.clock >= 0.0 and self.clock < float("inf")):
            raise BagError(f"--clock must be a finite rate > 0 [Hz], got {self.clock!r}")
        if self.wait_subscribers < 0:
            raise BagError(f"--wait-subscribers must be >= 0, got {self.wait_subscribers!r}")


def play(bag: Path, options: PlayOptions, on_start: Callable[[], None] = lambda: None) -> int:
    """Play the bag once (or until interrupted with --loop); returns the messages published.
    With ``clock`` [Hz], /clock is published at that rate with the playback's time (the log times;
    a recorded /clock is not played), and once more at the end of each pass with the last log time.
    ``on_start`` runs once the bag and the options are found good, before ROS starts."""
    info = read_info(bag)
    wanted = [t for t in select(info, options.topics) if not (options.clock and t.name == "/clock")]
    remaps = parse_remaps(list(options.remaps))
    on_start()
    configure_dds()
    rclpy.init(args=[])
    node = Node("rig_bag_player")
    try:
        publishers = {t.name: node.create_publisher(message_class(t.type_name), remaps.get(t.name, t.name),
                                                    qos_from(t.qos_profiles)) for t in wanted}
        clock = node.create_publisher(Clock, "/clock", QoSProfile(depth=1)) if options.clock else None
        _wait_for({**publishers, "/clock": clock} if clock else publishers, options.wait_subscribers)
        published = 0
        while True:
            published += _play_once(info, publishers, clock, options)
            if not options.loop:
                wait_for_readers(publishers.values())  # the last messages reach their readers before we go
                return published
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _wait_for(publishers: dict, count: int) -> None:
    deadline = time.monotonic() + WAIT_TIMEOUT_S
    while count and any(p.get_subscription_count() < count for p in publishers.values()):
        if time.monotonic() > deadline:
            raise BagError(f"--wait-subscribers {count}: not every topic had {count} subscribers "
                           f"within {WAIT_TIMEOUT_S:.0f} s")
        time.sleep(0.01)


class Ticks:
    """/clock at ``hz`` of wall time during a pass: tick k carries the playback's time at it, the
    first log time plus k·rate/hz, but never past the message the playback waits to publish (a
    replay held back by a reader runs late); a tick found late is published late, those it
    overtook skipped; a tick that would repeat the time last sent is not sent (a replay held back
    stands still: its readers see time rise, never repeat)."""

    def __init__(self, publisher, hz: float, rate: float, start_wall: float, first_ns: int) -> None:
        self._publisher, self._period, self._rate = publisher, 1.0 / hz, rate
        self._start, self._first, self._k = start_wall, first_ns, 0
        self._sent: int | None = None

    def next_at(self) -> float:
        """The wall time [s, monotonic] of the next tick."""
        return self._start + self._k * self._period

    def publish_due(self, now: float, upcoming_ns: int) -> None:
        """The tick due at ``now`` [s, monotonic], if one is, the next message's log time ``upcoming_ns``."""
        if now >= self.next_at():
            self._k = max(self._k, int((now - self._start) / self._period))  # its own tick at the least
            playback = self._first + round(self._k * self._period * self._rate * 1e9)
            self._send(min(playback, upcoming_ns))
            self._k += 1

    def end(self, last_ns: int) -> None:
        """The pass's end: the time of its last message."""
        self._send(last_ns)

    def _send(self, ns: int) -> None:
        if ns != self._sent:
            self._publisher.publish(encode_clock(ns))
            self._sent = ns


def _play_once(info: BagInfo, publishers: dict, clock, options: PlayOptions) -> int:
    start_wall = time.monotonic()
    first = last = None
    ticks = None
    published = 0
    for channel, _, message in iter_messages(info, topics=list(publishers)):
        if first is None:
            first = message.log_time
            ticks = Ticks(clock, options.clock, options.rate, start_wall, first) if clock is not None else None
        due = start_wall + (message.log_time - first) / 1e9 / options.rate
        while (now := time.monotonic()) < due or ticks is not None and now >= ticks.next_at():
            if ticks is not None:
                ticks.publish_due(now, message.log_time)
            wake = due if ticks is None else min(due, ticks.next_at())
            if wake > now:
                time.sleep(wake - now)
        _publish(publishers[channel.topic], channel.topic, message.data)
        last = message.log_time
        published += 1
    if ticks is not None:
        ticks.end(last)
    return published


def _publish(publisher, topic: str, data: bytes) -> None:
    """Publish; when a KEEP_ALL writer's history is full (rmw gives up after its blocking time),
    wait until its readers have acknowledged what it holds, then publish. The replay then runs
    late, and catches up with the recorded timing once the reader does. (A reader whose process
    has stopped is dropped by DDS when its participant's lease lapses, and the replay goes on.)"""
    try:
        publisher.publish(data)
    except rclpy_implementation.RCLError:  # the history is full: a reader lags
        if not publisher.wait_for_all_acked(Duration(seconds=HELD_BACK_S)):
            raise BagError(f"{topic}: a reliable reader acknowledged nothing for {HELD_BACK_S:.0f} s; "
                           "the replay stops") from None
        publisher.publish(data)

