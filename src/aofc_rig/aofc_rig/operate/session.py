"""`rig topic` and `rig node`: a running graph seen from a terminal, as `ros2 topic` and `ros2 node`
show it (ros2cli is not on PyPI). Every command runs in a :class:`Session`: one hidden node and
what it has seen of the graph (:class:`GraphMemory`). `rig`'s daemon (aofc_rig.operate.daemon)
keeps one session across commands, as `ros2 daemon` keeps one participant; `--no-daemon` makes
one for the command."""
from __future__ import annotations

import os
import time
from collections import deque
from contextlib import contextmanager
from typing import Any, Callable, Iterator

import numpy as np
import rclpy
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from rig_bag.player import message_class
from rig_common.nodes import KNOWN_NODES, LOOP_NODES
from rig_common.param_client import base_name, full_name, visible_nodes
from rig_common.runtime import configure_dds, make_executor, spin_until

OBSERVER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
"""What a terminal subscribes with: best effort matches reliable and best-effort publishers
alike and never holds back a writer's history, so that watching the loop cannot slow it."""
HZ_PERIOD_S = 1.0
"""How often `rig topic hz` prints, as `ros2 topic hz` does."""
HZ_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=ReliabilityPolicy.BEST_EFFORT)
"""OBSERVER_QOS with 10 s of a 1-kHz topic queued: while `rig topic hz` waits for the CPU, no
message it should count is dropped from the queue."""
FORGET_S = 60.0
"""How long a node that left the graph is still named (gone) before a session forgets it."""
Print = Callable[[str], None]


class OperateError(RuntimeError):
    """What the terminal asked for is not there (a node, a topic, a parameter, a field)."""


class GraphMemory:
    """Every node a session has seen, so that a listing can name the nodes that should be there
    and are not: one that left the graph (gone, for FORGET_S), and the rig's loop nodes in every
    namespace where one of the project's nodes runs (missing until discovered)."""

    def __init__(self) -> None:
        self.last_seen: dict[str, float] = {}

    def update(self, visible: list[str], now: float) -> None:
        for name in visible:
            self.last_seen[name] = now
        for name, seen in list(self.last_seen.items()):
            if now - seen > FORGET_S:
                del self.last_seen[name]

    def expected(self) -> set[str]:
        namespaces = {name.rpartition("/")[0] for name in self.last_seen if base_name(name) in KNOWN_NODES}
        return set(self.last_seen) | {f"{namespace}/{loop}" for namespace in namespaces for loop in LOOP_NODES}

    def absent(self, visible: list[str], now: float, waited_s: float) -> list[str]:
        """A line for each expected node that is not in ``visible``: gone (and when) or missing."""
        return [f"gone: {name} (left the graph {now - self.last_seen[name]:.0f} s ago)" if name in self.last_seen
                else f"missing: {name} (a loop node of the rig, not discovered in {waited_s:g} s)"
                for name in sorted(self.expected() - set(visible))]


class Session:
    """The terminal's node in the graph, its executor and its memory of the graph. What it knows
    comes from discovery, which took up to 2.8 s here for four nodes on a busy machine (Fast DDS
    re-announces a participant every few seconds once its first announcements are missed): a
    listing waits until the session is ``spin_time_s`` old, and then until every node it expects
    is there or it is ``timeout_s`` old; a command that names a node or a topic waits for it, up
    to ``timeout_s``. A daemon's session is old: it answers at once."""

    def __init__(self, node: Node, executor, spin_time_s: float, timeout_s: float) -> None:
        self.node, self.executor = node, executor
        self.spin_time_s, self.timeout_s = spin_time_s, timeout_s
        self.started = time.monotonic()
        self.memory = GraphMemory()
        self.statuses: dict | None = None
        """The latest /diagnostics status by name, once `rig diag` has subscribed (operate.params.watch)."""
        self.parameter_clients: dict = {}
        """operate.params's client of each node's parameter services, by full name."""

    def age(self) -> float:
        return time.monotonic() - self.started

    def refresh(self) -> list[str]:
        """The nodes in the graph now (full names, hidden ones left out), remembered."""
        visible = visible_nodes(self.node)
        self.memory.update(visible, time.monotonic())
        return visible

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        spin_until(self.executor, lambda: time.monotonic() >= deadline)

    def wait_for(self, condition: Callable[[], bool], timeout_s: float | None) -> bool:
        return spin_until(self.executor, condition, timeout_s)

    def discover(self) -> tuple[list[str], list[str]]:
        """The graph's nodes once the session knows the graph (see the class), and a line for
        each node it expected and did not find."""
        def known() -> bool:
            visible = self.refresh()
            return self.age() >= self.spin_time_s and (
                self.age() >= self.timeout_s or self.memory.expected() <= set(visible))

        self.wait_for(known, None)
        visible = self.refresh()
        return visible, self.memory.absent(visible, time.monotonic(), self.timeout_s)

    def find_node(self, name: str) -> str:
        """The full name of a node given as `aofc_node` or `/aofc_node`, waiting for it to be
        discovered; OperateError if it is not there."""
        full = full_name(name)
        if not self.wait_for(lambda: full in self.refresh(), self.timeout_s):
            raise OperateError(f"Unable to find node '{full}' (waited {self.timeout_s:g} s)")
        return full

    def topic_type(self, topic: str) -> str:
        """The type of ``topic``, waiting for a publisher of it to be discovered."""
        found: dict[str, str] = {}

        def discovered() -> bool:
            for name, types in self.node.get_topic_names_and_types():
                if name == topic and self.node.count_publishers(topic):
                    found["type"] = types[0]
            return bool(found)

        if not self.wait_for(discovered, self.timeout_s):
            raise OperateError(f"no publisher on {topic} (waited {self.timeout_s:g} s)")
        return found["type"]


@contextmanager
def session(spin_time_s: float, timeout_s: float, message_info: bool = False) -> Iterator[Session]:
    """A session of this process; ``message_info``: its callbacks may take a message's info (when
    DDS received it), which this rclpy's EventsExecutor cannot give (a SystemError), so it runs a
    SingleThreadedExecutor."""
    configure_dds(late_joiner=True)
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)  # Ctrl-C: KeyboardInterrupt
    node = rclpy.create_node(f"_rig_cli_{os.getpid()}", start_parameter_services=False)
    executor = SingleThreadedExecutor() if message_info else make_executor()
    executor.add_node(node)
    try:
        yield Session(node, executor, spin_time_s, timeout_s)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()


# -- rig topic
def topic_list(terminal: Session, show_types: bool) -> tuple[list[str], list[str]]:
    """Every topic of the graph, once discovered, and the nodes expected and not found."""
    _, absent = terminal.discover()
    return [f"{name} [{', '.join(types)}]" if show_types else name
            for name, types in sorted(terminal.node.get_topic_names_and_types())], absent


def hz_lines(arrivals: np.ndarray) -> list[str]:
    """`ros2 topic hz`'s two lines for a window of arrival times [s]."""
    intervals = np.diff(arrivals)
    mean = float(intervals.mean())
    return [f"average rate: {1.0 / mean:.3f}",
            f"\tmin: {intervals.min():.3f}s max: {intervals.max():.3f}s std dev: {intervals.std():.5f}s "
            f"window: {len(arrivals)}"]


def topic_hz(terminal: Session, topic: str, window: int, duration_s: float | None, out: Print) -> int:
    """Print the topic's rate every second over the last ``window`` messages, until Ctrl-C or for
    ``duration_s``; 0 if messages came, 1 if none did; in a session with ``message_info``. Each
    message counts when DDS received it (its received_timestamp), not when this process took it:
    a terminal beside a loop at SCHED_FIFO waits for the CPU, and timing its callbacks had
    measured its own start-up (one 0.34-s gap)."""
    topic = full_name(topic)
    arrivals: deque[float] = deque(maxlen=window)
    terminal.node.create_subscription(message_class(terminal.topic_type(topic)), topic,
                                      lambda data, info: arrivals.append(info["received_timestamp"] * 1e-9),
                                      HZ_QOS, raw=True)
    end = None if duration_s is None else time.monotonic() + duration_s
    printed_up_to = None
    try:
        while end is None or time.monotonic() < end:
            terminal.spin_for(HZ_PERIOD_S if end is None else min(HZ_PERIOD_S, max(0.0, end - time.monotonic())))
            if len(arrivals) >= 2 and arrivals[-1] != printed_up_to:
                printed_up_to = arrivals[-1]
                for line in hz_lines(np.asarray(arrivals)):
                    out(line)
            else:
                out("no new messages")
    except KeyboardInterrupt:
        pass
    return 0 if printed_up_to is not None else 1


def plain(value: Any) -> Any:
    """A message as plain data (dicts, lists, numbers, strings), as `ros2 topic echo` prints it."""
    if hasattr(value, "get_fields_and_field_types"):
        return {name: plain(getattr(value, name)) for name in value.get_fields_and_field_types()}
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def field_of(message: Any, path: str) -> Any:
    """The field ``path`` (dotted, e.g. header.stamp) of a message; OperateError naming it if absent."""
    value = message
    for part in path.split("."):
        if not hasattr(value, "get_fields_and_field_types") or part not in value.get_fields_and_field_types():
            raise OperateError(f"invalid field {path!r}: {type(value).__name__} has no field {part!r}")
        value = getattr(value, part)
    return value


def topic_echo(terminal: Session, topic: str, once: bool, field: str | None, out: Print) -> int:
    """Print each message as YAML followed by `---`, until Ctrl-C (or after one with ``once``)."""
    topic = full_name(topic)
    cls = message_class(terminal.topic_type(topic))
    if field is not None:
        field_of(cls(), field)
    received: deque = deque()
    terminal.node.create_subscription(cls, topic, lambda message: received.append(message), OBSERVER_QOS)
    try:
        while True:
            terminal.wait_for(lambda: bool(received), None)
            while received:
                message = received.popleft()
                value = plain(message if field is None else field_of(message, field))
                out(yaml.safe_dump(value, sort_keys=False).rstrip("\n").removesuffix("\n...") + "\n---")
                if once:
                    return 0
            if not rclpy.ok():
                return 0
    except KeyboardInterrupt:
        return 0


# -- rig node
def node_info(terminal: Session, name: str) -> list[str]:
    """`ros2 node info`'s sections for one node."""
    full = terminal.find_node(name)
    namespace, _, base = full.rpartition("/")
    namespace = namespace or "/"
    graph = terminal.node
    sections = (("Subscribers", graph.get_subscriber_names_and_types_by_node),
                ("Publishers", graph.get_publisher_names_and_types_by_node),
                ("Service Servers", graph.get_service_names_and_types_by_node),
                ("Service Clients", graph.get_client_names_and_types_by_node))
    lines = [full]
    for title, query in sections:
        lines.append(f"  {title}:")
        lines.extend(f"    {topic}: {', '.join(types)}" for topic, types in sorted(query(base, namespace)))
    return lines
