"""Whether a loop node's loop has closed, and what it still waits for (docs/architecture.md, "Two modes").

A loop node declares the topics it needs a peer on (a publisher of what it reads, a subscriber
of what it writes, by their resolved, remapped names), says once when its loop closed (its
first sample handled), and until then names what is missing: in its log (throttled), as WARN
on /diagnostics, and, after ``startup_timeout_s``, in the one line it fails with. It also
tells the two modes apart by the stamps it reads: lockstep stamps are simulated time from 0,
realtime stamps wall-clock epoch time.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Callable

from .health import ERROR, OK, WARN
from .runtime import steady_clock
from .schema import param, parameter_set
from .topics import SAMPLES, Topic

PUBLISHER, SUBSCRIBER = "publisher", "subscriber"
WATCH_PERIOD_S = 0.5
"""Wall time between two looks at the graph while the loop is open."""
QUIET_S = 2.0
"""A loop open this long is worth a log line: discovery alone takes up to a second here."""
LOG_PERIOD_S = 5.0
"""Wall time between two "waiting for peers" lines."""
SAMPLE_TYPES = {t.type_name for t in SAMPLES}
"""The loop's message types: what a node upstream reads its samples as."""


@dataclass(frozen=True)
@parameter_set
class StartupOptions:
    """How a loop node starts. startup_timeout_s: how long it waits for its loop to close; 60 s:
    time to start the four nodes by hand, in four terminals, and short enough that a mistake (a
    topic remapped on one node only, a node left out) ends in a line naming the missing topic
    within a minute instead of never. start_subscribers: the node publishes nothing on its loop
    topics until each has this many readers (one fewer on what only observers read: the ground
    truth, the controller's internals), so that no reader misses its first message: 1, the loop's
    own reader; 2 with a recorder (`ros2 bag record`) that must hold the run from its start.
    start_readers: the nodes among those readers that must be there, by name: a count alone is
    met by any reader (a Foxglove bridge, `rig topic echo`) that subscribed before the recorder
    did, and the recorder's bag then misses the run's first samples."""

    startup_timeout_s: float = param(60.0, "wall time for the loop to close (the first sample handled) before "
                                     "the node fails naming the missing peer (0: wait for ever)", "s", ge=0.0)
    start_subscribers: int = param(1, "readers each of the node's loop topics must have before it publishes on "
                                   "them (one fewer for ground truth and internals)", ge=0, le=1000, read_only=True)
    start_readers: str = param("", "nodes whose readers each of the node's loop topics must have matched before it "
                               "publishes on them, comma-separated, e.g. recorder_node (empty: any readers)",
                               read_only=True)

    @property
    def start_reader_names(self) -> tuple[str, ...]:
        return tuple(name.strip() for name in self.start_readers.split(",") if name.strip())


class PeerWatch:
    """The start-up of one loop node: what it needs, whether its loop closed, mixed modes seen.
    ``node`` is a rig_common.node.RigNode (its mode and its StartupOptions, read as they are now);
    ``fail(line)`` ends the node's run when the start-up timed out."""

    def __init__(self, node, fail: Callable[[str], None]) -> None:
        self._node, self._fail = node, fail
        self.closed = False
        self.mixed: dict[str, str] = {}
        """Topic → why its stamps are of the other mode."""
        self._closed_by: str | None = None
        """What closed the loop, until it is logged."""
        self._needs: list[tuple[str, str, str]] = []
        """(declared name, resolved name, the peer it needs) of each topic."""
        self._since = time.monotonic()
        self._flushing = threading.Lock()
        self._timer = node.create_timer(WATCH_PERIOD_S, self._look, clock=steady_clock())

    def expect(self, topic: Topic, peer: str) -> None:
        """``topic`` needs a ``peer`` (PUBLISHER or SUBSCRIBER) for the loop to close."""
        self._needs.append((topic.name, self._node.resolve_topic_name(topic.name), peer))

    def missing(self) -> list[str]:
        """Each needed topic without its peer in the graph, e.g. "no subscriber on /lab/enc (encoders)"."""
        count = {PUBLISHER: self._node.count_publishers, SUBSCRIBER: self._node.count_subscribers}
        return [f"no {peer} on {resolved}" + ("" if resolved.lstrip("/") == name.lstrip("/") else f" ({name})")
                for name, resolved, peer in self._needs if count[peer](resolved) == 0]

    def close(self, what: str) -> None:
        """The loop closed (``what`` happened): said once, on the next look at the graph, off the
        path of the sample (an rclpy log line costs 1-30 ms here, the first one the most)."""
        if not self.closed:
            self.closed, self._closed_by = True, what

    @property
    def announced(self) -> bool:
        """The loop closed and the node has said so."""
        return self.closed and self._closed_by is None

    def flush(self, logger=None) -> None:
        """Say now that the loop closed, if that is still to be said (with ``logger``: through it)."""
        with self._flushing:  # the side thread's (from _look), or the node's own at its end
            if self._closed_by is not None:
                (logger or self._node.get_logger()).info(f"loop closed: {self._closed_by}")
                self._closed_by = None

    def waiting(self) -> str:
        """What the node waits for, in words."""
        missing = self.missing()
        if missing:
            return "; ".join(missing)
        readers = self._node.start_readers_missing()
        if readers:
            return "no start reader " + "; ".join(readers) + " (start_readers)"
        unmatched = self._node.outputs_unmatched()
        if unmatched:
            return "; ".join(unmatched)
        return "every topic has its peers, but nothing came to answer yet (is every node in the same mode?)"

    def _look(self) -> None:
        if self.closed:
            self._timer.cancel()
            return self._node.side.call_soon(self.flush)
        waited = time.monotonic() - self._since
        timeout_s = self._node.params(StartupOptions).startup_timeout_s
        if 0 < timeout_s < waited:
            self._timer.cancel()
            self._fail(f"start-up did not complete within {timeout_s:g} s: {self.waiting()}")
        elif waited > QUIET_S:
            self._node.get_logger().warning(f"waiting for peers: {self.waiting()}", throttle_duration_sec=LOG_PERIOD_S)

    def mixed_stamp(self, name: str, ns: int) -> None:
        """A sample on ``name`` stamped in the other mode (messages.subscribe): reported once per
        topic and dropped, since it can never pair with this node's."""
        if name in self.mixed:
            return
        lockstep = self._node.lockstep
        mine, theirs = ("lockstep", "realtime") if lockstep else ("realtime", "lockstep")
        kind = "wall-clock" if lockstep else "simulated"
        self.mixed[name] = (f"mixed modes: {self._node.resolve_topic_name(name)} carries {kind} stamps "
                            f"({ns / 1e9:.3f} s), so its publisher runs in {theirs}, this node in {mine}: "
                            f"start every node with mode:={mine}")
        self._node.get_logger().error(self.mixed[name])

    def status(self) -> tuple[int, list[str]]:
        """ERROR for mixed modes, WARN while peers are missing."""
        if self.mixed:
            return ERROR, list(self.mixed.values())
        if not self.closed:
            missing = self.missing()
            if missing:
                return WARN, ["waiting for peers: " + "; ".join(missing)]
        return OK, []


def ended_upstream(node, topic: str, depth: int = 4) -> str | None:
    """The sample topic upstream of ``topic`` (its publishers' JointState inputs, and theirs, up
    to ``depth`` nodes away) that has no publisher left, if there is one: that stream ended
    cleanly, since a node that stops leaves the graph at once (a killed one stays in it until its
    DDS lease expires, seconds later). None while every node upstream is in the graph."""
    me = (node.get_name(), node.get_namespace())
    topics_seen, nodes_seen, frontier = set(), {me}, [topic]
    for _ in range(depth):
        upstream = []
        for name in frontier:
            if name in topics_seen:
                continue
            topics_seen.add(name)
            publishers = node.get_publishers_info_by_topic(name)
            if not publishers:
                return name
            for info in publishers:
                peer = (info.node_name, info.node_namespace)
                if peer in nodes_seen:
                    continue
                nodes_seen.add(peer)
                try:
                    inputs = node.get_subscriber_names_and_types_by_node(*peer)
                except Exception:  # left the graph just now: judged on the next look
                    continue
                upstream += [t for t, types in inputs if SAMPLE_TYPES.intersection(types)]
        frontier = upstream
    return None
