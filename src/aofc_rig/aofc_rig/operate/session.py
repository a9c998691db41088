"""`rig topic` and `rig node`: a running graph seen from a terminal, as `ros2 topic` and `ros2 node`
show it (ros2cli is not on PyPI). Every command runs in a :func:`session`: one hidden node of
its own, ``--spin-time`` of discovery first, the node ended before the command returns."""
from __future__ import annotations

import os
import time
from collections import deque
from contextlib import contextmanager
from typing import Any, Callable, Iterator

import numpy as np
import rclpy
import yaml
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from rig_bag.player import message_class
from rig_common.param_client import full_name, visible_nodes
from rig_common.runtime import make_executor, spin_until

OBSERVER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
"""What a terminal subscribes with: best effort matches reliable and best-effort publishers
alike and never holds back a writer's history, so that watching the loop cannot slow it."""
HZ_PERIOD_S = 1.0
"""How often `rig topic hz` prints, as `ros2 topic hz` does."""
Print = Callable[[str], None]


class OperateError(RuntimeError):
    """What the terminal asked for is not there (a node, a topic, a parameter, a field)."""


class Session:
    """The terminal's node in the graph and its executor. With no ros2 daemon, what it knows of
    the graph comes from discovery, which took up to 2.8 s here for four nodes on a busy machine
    (Fast DDS re-announces a participant every few seconds once its first announcements are
    missed): a listing waits ``spin_time_s``; a command that names a node or a topic waits for
    it, up to ``timeout_s``."""

    def __init__(self, node: Node, executor, spin_time_s: float, timeout_s: float) -> None:
        self.node, self.executor = node, executor
        self.spin_time_s, self.timeout_s = spin_time_s, timeout_s

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        spin_until(self.executor, lambda: time.monotonic() >= deadline)

    def wait_for(self, condition: Callable[[], bool], timeout_s: float | None) -> bool:
        return spin_until(self.executor, condition, timeout_s)

    def discover(self) -> None:
        """Spin ``spin_time_s``, so that a listing sees the whole graph."""
        self.spin_for(self.spin_time_s)

    def nodes(self) -> list[str]:
        """The graph's nodes by full name, without hidden ones (a leading underscore)."""
        self.discover()
        return visible_nodes(self.node)

    def find_node(self, name: str) -> str:
        """The full name of a node given as `aofc_node` or `/aofc_node`, waiting for it to be
        discovered; OperateError if it is not there."""
        full = full_name(name)
        if not self.wait_for(lambda: full in visible_nodes(self.node), self.timeout_s):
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
def session(spin_time_s: float, timeout_s: float) -> Iterator[Session]:
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)  # Ctrl-C: KeyboardInterrupt
    node = rclpy.create_node(f"_rig_cli_{os.getpid()}", start_parameter_services=False)
    executor = make_executor()
    executor.add_node(node)
    try:
        yield Session(node, executor, spin_time_s, timeout_s)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()


# -- rig topic
def topic_list(terminal: Session, show_types: bool) -> list[str]:
    terminal.discover()
    return [f"{name} [{', '.join(types)}]" if show_types else name
            for name, types in sorted(terminal.node.get_topic_names_and_types())]


def hz_lines(arrivals: np.ndarray) -> list[str]:
    """`ros2 topic hz`'s two lines for a window of arrival times [s]."""
    intervals = np.diff(arrivals)
    mean = float(intervals.mean())
    return [f"average rate: {1.0 / mean:.3f}",
            f"\tmin: {intervals.min():.3f}s max: {intervals.max():.3f}s std dev: {intervals.std():.5f}s "
            f"window: {len(arrivals)}"]


def topic_hz(terminal: Session, topic: str, window: int, duration_s: float | None, out: Print) -> int:
    """Print the topic's rate every second over the last ``window`` messages, until Ctrl-C or for
    ``duration_s``; 0 if messages came, 1 if none did."""
    topic = full_name(topic)
    arrivals: deque[float] = deque(maxlen=window)
    terminal.node.create_subscription(message_class(terminal.topic_type(topic)), topic,
                                      lambda data: arrivals.append(time.monotonic()), OBSERVER_QOS, raw=True)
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
