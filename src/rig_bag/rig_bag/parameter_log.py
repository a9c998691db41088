"""Every node's parameters in the bag, as rosbag2 records them: the /parameter_events topic
(rcl_interfaces/msg/ParameterEvent). A node declaring its parameters publishes them there as
``new_parameters``, and every accepted change as ``changed_parameters``. The recorder hears a
node's declarations only from the moment its reader matched the node's writer, which can be
after them all (a node already running) or after some of them (a node declaring as discovery
completes: a bag lacked aofc_node's first 16 declarations, gamma_m among them, beside two CPU
hogs). So every node is asked for its parameters once, through its parameter services, and
those of the answer it was not heard declaring are written as one such declaration event:
every bag starts with every parameter of every node it saw, and so does every file of a split
bag (:meth:`ParameterSnapshots.current`), so that a file read alone knows them. Hidden nodes (a leading underscore:
the terminal tools' own, `_rig_cli_<pid>`) are left out of both, as `ros2 node list` leaves them
out: they are not the rig's. :func:`parameters_in` reads them back."""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

from rcl_interfaces.msg import Parameter, ParameterEvent
from rclpy.node import Node
from rclpy.parameter_client import AsyncParameterClient
from rclpy.serialization import deserialize_message

from rig_common import topics
from rig_common.cdr import encode_parameter_event
from rig_common.param_client import hidden, python_value, visible_nodes

from .reader import BagInfo, iter_messages

Write = Callable[[bytes], None]
"""Writes one serialized ParameterEvent into the bag."""


class ParameterSnapshots:
    """Records the /parameter_events of visible nodes, and asks every visible node once, without
    blocking the recorder's executor, for the parameters it was not heard declaring."""

    def __init__(self, node: Node, write: Write) -> None:
        self._node, self._write = node, write
        self._heard: dict[str, set[str]] = {}
        """Each node's parameters the recorder heard declared, by the node's full name."""
        self._clients: dict[str, AsyncParameterClient] = {}
        self._asked: set[str] = set()
        self._complete: set[str] = set()
        self.left_out = 0
        """Events of hidden nodes not written."""
        self._values: dict[str, dict[str, Parameter]] = {}
        """Each node's parameters as the bag holds them now, by the node's full name."""

    def record_event(self, data: bytes) -> None:
        """An event as it arrived: written unless its node is hidden."""
        event = deserialize_message(data, ParameterEvent)
        if hidden(event.node):
            self.left_out += 1
            return
        self._write(data)
        self._heard.setdefault(event.node, set()).update(p.name for p in event.new_parameters)
        values = self._values.setdefault(event.node, {})
        values.update({p.name: p for p in (*event.new_parameters, *event.changed_parameters)})
        for gone in event.deleted_parameters:
            values.pop(gone.name, None)

    def current(self) -> list[bytes]:
        """Every node's parameters as the bag holds them now, one declaration event a node, stamped
        now: what a new file of a split bag starts with."""
        stamp = self._node.get_clock().now().to_msg()
        return [encode_parameter_event(ParameterEvent(stamp=stamp, node=node, new_parameters=list(values.values())))
                for node, values in self._values.items() if values]

    def recorded(self, full_name: str) -> bool:
        """Whether the bag holds every parameter ``full_name`` had when it answered."""
        return full_name in self._complete

    def poll(self) -> None:
        """Ask the visible nodes now in the graph that have not been asked."""
        own = self._node.get_fully_qualified_name()
        for full in visible_nodes(self._node):
            if full == own or full in self._asked:
                continue
            if full not in self._clients:
                self._clients[full] = AsyncParameterClient(self._node, full)
            client = self._clients[full]
            if client.services_are_ready():
                self._asked.add(full)
                client.list_parameters(callback=lambda future, c=client, n=full: self._got_names(c, n, future))

    def _unheard(self, full: str, names: list[str]) -> list[str]:
        return [n for n in names if n not in self._heard.get(full, set())]

    def _got_names(self, client: AsyncParameterClient, full: str, future) -> None:
        names = self._unheard(full, list(future.result().result.names) if future.result() is not None else [])
        if names:
            client.get_parameters(names, callback=lambda f: self._got_values(full, names, f))
        elif future.result() is not None:
            self._complete.add(full)

    def _got_values(self, full: str, names: list[str], future) -> None:
        if future.result() is None:
            return
        unheard = set(self._unheard(full, names))  # declarations may have arrived meanwhile
        event = ParameterEvent(node=full, new_parameters=[Parameter(name=n, value=v)
                                                          for n, v in zip(names, future.result().values, strict=False)
                                                          if n in unheard])
        event.stamp = self._node.get_clock().now().to_msg()
        self._complete.add(full)
        if event.new_parameters:
            self._heard.setdefault(full, set()).update(p.name for p in event.new_parameters)
            self._values.setdefault(full, {}).update({p.name: p for p in event.new_parameters})
            self._write(encode_parameter_event(event))


@dataclass
class NodeParameters:
    """One node's parameters in a bag: the values it declared (or was found with), each accepted
    change after that, with its log time [ns], and each restart: the node declaring again a
    parameter it had declared, which only a new process of it does, with its log time and the
    values it declared then."""

    initial: dict[str, object] = field(default_factory=dict)
    changes: list[tuple[int, str, object]] = field(default_factory=list)
    restarts: list[tuple[int, dict[str, object]]] = field(default_factory=list)

    def declare(self, log_time_ns: int, declared: dict[str, object]) -> None:
        """A declaration event of the node: its first values, or, naming a parameter its process
        had declared already, a restart."""
        life = self.restarts[-1][1] if self.restarts else self.initial  # what this process declared
        if life.keys().isdisjoint(declared):
            life.update(declared)
        else:
            self.restarts.append((log_time_ns, declared))

    def restate(self, log_time_ns: int, declared: dict[str, object]) -> None:
        """The recorder's restatement of the node's parameters at the start of a split bag's next
        file: a value that differs from the one in force is a change (whose event the bag lacks)."""
        in_force = self.at(log_time_ns)
        self.declare(log_time_ns, {name: value for name, value in declared.items() if name not in in_force})
        self.changes += [(log_time_ns, name, value) for name, value in declared.items()
                         if name in in_force and in_force[name] != value]

    def at(self, log_time_ns: int) -> dict[str, object]:
        """The values in force at ``log_time_ns``: those of the node's latest start by then (the
        first, or a restart) and its changes since."""
        since, values = None, dict(self.initial)
        for t, declared in self.restarts:
            if t <= log_time_ns:
                since, values = t, {**self.initial, **declared}
        values.update({name: value for t, name, value in self.changes
                       if t <= log_time_ns and (since is None or t >= since)})
        return values


def parameters_in(info: BagInfo) -> dict[str, NodeParameters]:
    """Every node's parameters recorded in the bag, by the node's full name (empty if the bag has
    no /parameter_events)."""
    name = topics.PARAMETER_EVENTS.name
    if name not in {t.name for t in info.topics}:
        return {}
    nodes: dict[str, NodeParameters] = {}
    for index, mcap in enumerate(info.files):
        restating = set(nodes) if index else set()  # a later file starts with the recorder's restatement
        for _, _, message in iter_messages(replace(info, files=(mcap,)), topics=[name]):
            event = deserialize_message(message.data, ParameterEvent)
            record = nodes.setdefault(event.node, NodeParameters())
            declared = {p.name: python_value(p.value) for p in event.new_parameters}
            if event.node in restating:
                restating.discard(event.node)
                record.restate(message.log_time, declared)
            elif declared:
                record.declare(message.log_time, declared)
            record.changes += [(message.log_time, p.name, python_value(p.value)) for p in event.changed_parameters]
    return nodes
