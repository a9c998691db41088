"""The in-process hand-off: a message between two nodes of one process goes from the writer's
publish straight to the reader's callback, and DDS carries it only to readers in other processes
(rclcpp's intra-process communication in a component container, for the rig's rclpy nodes).

A reader of a topic that a writer of this process also writes is handed off: its subscription stays
in the graph (``ros2 topic info`` lists it, the writer counts it as matched), but leaves the
executor, so DDS never wakes it; the writer's publish queues the message for it instead. A writer
sends through DDS only while it has matched readers beyond this process's handed-off ones.

Values, not bytes: a writer publishes a message's value (a JointState's stamp and values, a
/clock's time) with its ``kind`` (what the value is, e.g. a JointState layout's names and field)
and how to serialize it. A reader of that kind here takes the value itself; any other reader here
(a recorder, which writes bytes; a reader of other names, which refuses them) gets the bytes,
serialized once a message, only then; DDS gets them only for readers elsewhere. A value is
immutable (ints, floats, tuples of them), so no reader can change what another takes.

Order: the queued messages are delivered first in, first out, once the callback that published
them has returned (the executor's order: a node's callback never runs inside another's), in
slices of SLICE, after which the executor runs before the rest (timers, services,
a stop). QoS: a handed-off reader gets every message, at once: its depth never drops one, as no
backlog forms; reliability is moot in one process. A publisher of the same topic in another
process is not heard by a handed-off reader (each loop topic has one writer: docs/architecture.md,
"The in-process hand-off"). The loop's topics are written from the loop's thread only.

``RIG_HANDOFF=off`` sends every message through DDS, as before (tests run both ways).
"""
from __future__ import annotations

import os
import threading
from collections import deque
from functools import partial
from typing import Callable

from rclpy.exceptions import InvalidHandle

from .runtime import steady_clock

HANDOFF_ENV = "RIG_HANDOFF"
SLICE = 256
"""Deliveries before the executor runs again (a lockstep step is 11 of them with a probe, more with
a recorder here): a count, not a time, so that what DDS brings this process's other readers between
two slices (the statuses a recorder here logs by its /clock) is the same on any machine. The
executor's turn costs ~15 µs here: at 64 it took ~1.6 µs of a ~50-µs lockstep step more than at 1024
(rclpy's C++ time, cProfile, 2026-12-24); at 256 a turn comes every ~23 steps, a few milliseconds."""
MATCHED_REFRESH = 50
"""Every how many messages a writer asks DDS how many readers it has matched (a 1.4-µs call here):
a reader in another process that comes later gets the writer's messages from then on, within
50 ms at 1 kHz (as a late DDS reader misses what came before it matched)."""

DISCARD_EVERY = 1000
"""Every how many messages a writer that also sends through DDS empties its handed-off readers'
DDS histories of the copies: a reader's history holds at most Fast DDS's default 5,000 samples
(resource limits), and a full one neither takes nor acknowledges more, so that its writer's wait
for acknowledgments at the run's end (runtime.wait_for_readers) would last its whole timeout."""

Receive = Callable[[bytes], None]
Take = Callable[[object], None]


def enabled() -> bool:
    """The hand-off is on (RIG_HANDOFF unset or ``on``; ``off``: through DDS); ValueError otherwise."""
    choice = os.environ.get(HANDOFF_ENV, "on")
    if choice not in ("on", "off"):
        raise ValueError(f"{HANDOFF_ENV} must be on or off, got {choice!r}")
    return choice == "on"


def _identity(raw: bytes) -> bytes:
    return raw


class _Reader:
    __slots__ = ("node", "subscription", "receive", "kind", "take", "detached")

    def __init__(self, node, subscription, receive: Receive, kind: object = None, take: Take | None = None) -> None:
        self.node, self.subscription, self.receive = node, subscription, receive
        self.kind, self.take = kind, take
        """What a writer's values must be for ``take`` to get them (None: bytes only)."""
        self.detached = False

    def detach(self) -> None:
        """Out of the executor: DDS no longer wakes it (its history fills, unread, to its depth).
        The executors gather a node's subscriptions from this list (rclpy 7.1, pinned)."""
        if not self.detached:
            self.node._subscriptions.remove(self.subscription)
            self.node._wake_executor()
            self.detached = True

    def discard_copies(self) -> None:
        """Empty its DDS history: what it holds came by the hand-off too."""
        with self.subscription.handle:
            while self.subscription.handle.take_message(self.subscription.msg_type, True) is not None:
                pass

    def attach(self) -> None:
        """Back in the executor (its writer here has gone), without the copies of handed-off messages
        its history holds."""
        if self.detached:
            self.discard_copies()
            self.node._subscriptions.append(self.subscription)
            self.node._wake_executor()
            self.detached = False


class Outlet:
    """One writer's side of the hand-off: publish a message's value to this process's readers and,
    while it has matched others, its bytes to DDS."""

    def __init__(self, handoff: "Handoff", node, publisher, kind: object = None,
                 encode: Callable[[object], bytes] = _identity) -> None:
        self._handoff, self.node, self._publisher = handoff, node, publisher
        self.topic: str = publisher.topic_name
        self.kind, self.encode = kind, encode
        """What its values are, and their bytes (kind None: its values are the bytes)."""
        self.readers: list[_Reader] = []
        self.deliveries: tuple[tuple[bool, Callable], ...] = ()
        """Per reader here, in order: (by value, its callback): the value to a reader of the
        outlet's kind, the bytes to any other."""
        self._matched = 0
        self._outside = False
        """It has matched readers beyond the handed-off ones (as of its latest count)."""
        self._until_refresh = 0
        self._until_discard = DISCARD_EVERY

    def link(self, readers: list["_Reader"]) -> None:
        self.readers = readers
        self.deliveries = tuple((True, reader.take) if self.kind is not None and reader.kind == self.kind
                                else (False, reader.receive) for reader in readers)
        self._outside = self._matched > len(readers)

    def publish(self, value) -> None:
        raw = None
        self._until_refresh -= 1
        if self._until_refresh <= 0:
            self.subscribers()
        if self._outside:
            raw = self.encode(value)
            self._publisher.publish(raw)
            self._until_discard -= 1
            if self._until_discard <= 0:
                self._until_discard = DISCARD_EVERY
                for reader in self.readers:
                    reader.discard_copies()
        if self.deliveries:
            if self._handoff.running:  # in a callback here, as a loop's message is: delivered as it returns
                self._handoff.pending.append((self, value, raw))
            else:
                self._handoff.deliver(self, value, raw)

    def subscribers(self) -> int:
        """Matched subscriptions, in this process and outside."""
        self._matched = self._publisher.get_subscription_count()
        self._outside = self._matched > len(self.readers)
        self._until_refresh = MATCHED_REFRESH
        return self._matched


class _Direct:
    """A writer with the hand-off off: every message through DDS."""

    def __init__(self, publisher, encode: Callable[[object], bytes]) -> None:
        self._publisher, self._encode = publisher, encode
        self.subscribers = publisher.get_subscription_count

    def publish(self, value) -> None:
        self._publisher.publish(self._encode(value))


class Handoff:
    """The writers and readers of this process's rig nodes, by resolved topic name, and the queue
    of messages to deliver."""

    def __init__(self) -> None:
        self._outlets: dict[str, list[Outlet]] = {}
        self._readers: dict[str, list[_Reader]] = {}
        self.pending: deque[tuple[Outlet, object, bytes | None]] = deque()
        """The messages published and not delivered yet, with their writers."""
        self.running = 0
        """Callbacks of this process's rig nodes running now (nested: one inside the executor's)."""
        self._resumers: dict[object, object] = {}
        """Per node with writers: a stopped zero-period timer that continues the deliveries after the
        executor's turn."""
        self._armed = None
        """The node whose timer is to continue the deliveries: a slice has ended."""
        self._loop_thread: int | None = None
        """The thread that makes the writers, and spins them: the hand-off runs there only."""

    def outlet(self, node, publisher, kind: object = None,
               encode: Callable[[object], bytes] = _identity) -> Outlet | _Direct:
        """The writer ``publisher`` of ``node``, handing off to the readers of its topic here: its
        values, of ``kind``, to readers of that kind, their bytes (``encode``) to the others; kind
        None: it publishes bytes."""
        if not enabled():
            return _Direct(publisher, encode)
        self._loop_thread = threading.get_ident()
        outlet = Outlet(self, node, publisher, kind, encode)
        self._outlets.setdefault(outlet.topic, []).append(outlet)
        self._link(outlet.topic)
        if node not in self._resumers:
            self._resumers[node] = node.create_timer(0.0, partial(self._continue, node), clock=steady_clock(),
                                                     autostart=False)
        return outlet

    def inlet(self, node, subscription, receive: Receive, kind: object = None, take: Take | None = None) -> None:
        """Hand off to ``receive`` (the raw subscription's own callback) what writers of this process
        publish on its topic, and to ``take`` instead the values of a writer of ``kind``."""
        if enabled():
            self._readers.setdefault(subscription.topic_name, []).append(
                _Reader(node, subscription, receive, kind, take))
            self._link(subscription.topic_name)

    def detached(self, subscription) -> bool:
        """``subscription`` is handed off: what its DDS history holds came by the hand-off too."""
        return any(reader.subscription is subscription and reader.detached
                   for readers in self._readers.values() for reader in readers)

    def forget(self, node) -> None:
        """``node`` is going: its writers and readers leave the hand-off (its detached subscriptions
        are destroyed here: they are no longer the node's to destroy)."""
        for topic, readers in self._readers.items():
            for reader in [r for r in readers if r.node is node]:
                readers.remove(reader)
                if reader.detached:
                    reader.subscription.destroy()
            self._link(topic)
        for topic, outlets in self._outlets.items():
            outlets[:] = [outlet for outlet in outlets if outlet.node is not node]
            self._link(topic)
        self._resumers.pop(node, None)
        if self._armed is node:
            self._armed = None  # the rest goes at the end of the next callback

    def _link(self, topic: str) -> None:
        outlets, readers = self._outlets.get(topic, []), self._readers.get(topic, [])
        outlets[:] = [outlet for outlet in outlets if _alive(outlet.node)]  # a node destroyed without forget()
        readers[:] = [reader for reader in readers if _alive(reader.node)]
        for reader in readers:
            (reader.detach if outlets else reader.attach)()
        for outlet in outlets:
            outlet.link(readers)

    # -- delivery
    def deliver(self, outlet: Outlet, value, raw: bytes | None) -> None:
        """Queue ``value`` (and its bytes, if made already) for the outlet's readers: delivered at the
        end of the callback running now, or, published from outside any (a node's callback that is
        not :meth:`scoped`, a script), once the executor runs again."""
        self.pending.append((outlet, value, raw))
        if not (self.running or self._armed) and threading.get_ident() == self._loop_thread:
            self._arm(outlet.node)

    def _arm(self, node) -> None:
        """The executor continues the deliveries through ``node``'s timer; at once if it has none."""
        if node in self._resumers:
            self._armed = node
            self._resumers[node].reset()
        else:
            self._drain()

    def scoped(self, callback: Callable) -> Callable:
        """``callback``, after which the messages it published are delivered (run by the loop's
        thread; on another, such as a node's side thread, as it is)."""
        def run(*args) -> None:
            if threading.get_ident() != self._loop_thread:
                return callback(*args)
            self.running += 1
            try:
                callback(*args)
            finally:
                self.running -= 1
            if not (self.running or self._armed) and self.pending:
                self._drain()
        return run

    def _continue(self, node) -> None:
        self._resumers[node].cancel()
        if self._armed is node:
            self._armed = None
            self._drain()

    def _drain(self) -> None:
        pending, left = self.pending, SLICE
        self.running += 1
        try:
            while pending:
                outlet, value, raw = pending.popleft()
                for by_value, call in outlet.deliveries:
                    if by_value:
                        call(value)
                    else:
                        if raw is None:
                            raw = outlet.encode(value)
                        call(raw)
                left -= 1
                if left <= 0 and pending and pending[0][0].node in self._resumers:
                    self._arm(pending[0][0].node)  # it has just published: its executor spins it
                    return
        finally:
            self.running -= 1


class ScopedTimers:
    """A node whose timers' callbacks are :meth:`Handoff.scoped` (mixed in before rclpy's Node)."""

    def create_timer(self, timer_period_sec, callback, *args, **kwargs):
        return super().create_timer(timer_period_sec, HANDOFF.scoped(callback), *args, **kwargs)


def _alive(node) -> bool:
    try:
        with node.handle:
            return True
    except InvalidHandle:
        return False


def subscribe(node, msg_type, topic_name: str, callback: Receive, qos, kind: object = None,
              take: Take | None = None, **kwargs):
    """A raw subscription whose messages from writers of this process come by the hand-off: to
    ``take``, the values of a writer of ``kind``; to ``callback``, the bytes of any other."""
    subscription = node.create_subscription(msg_type, topic_name, HANDOFF.scoped(callback), qos, raw=True, **kwargs)
    HANDOFF.inlet(node, subscription, callback, kind, take)
    return subscription


HANDOFF = Handoff()
"""This process's hand-off (the nodes of a process spin in one executor: rig_common.executable)."""
