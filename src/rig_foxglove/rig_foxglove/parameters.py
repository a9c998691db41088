"""The Foxglove protocol's parameters capability on the graph's ROS parameters.

A parameter is named as foxglove_bridge names it, ``<node's full name>.<parameter>``
(``/aofc_node.use_nn``); the calls go through each node's parameter services
(rig_common.param_client). The SDK calls in from its own threads: the calls run there, one at a
time, on a hidden node of the bridge's process with an executor of its own, so that the bridge's
forwarding never waits on a parameter service.
"""
from __future__ import annotations

import threading
from typing import Any, Callable

import foxglove
import rclpy
from rcl_interfaces.msg import ParameterType, ParameterValue
from rclpy.executors import SingleThreadedExecutor

from rig_common.param_client import ParameterClient, ParameterClientError, python_value, visible_nodes

SEPARATOR = "."
"""Between the node's full name and the parameter's (node names hold no dot; parameter names may)."""
TIMEOUT_S = 2.0
"""How long a node has to offer its parameter services or answer a call: a node without them
stalls a listing of every node's parameters for this long, once."""
HINTS = {ParameterType.PARAMETER_DOUBLE: foxglove.ParameterType.Float64,
         ParameterType.PARAMETER_DOUBLE_ARRAY: foxglove.ParameterType.Float64Array,
         ParameterType.PARAMETER_BYTE_ARRAY: foxglove.ParameterType.ByteArray}
"""The types whose values JSON alone would not keep (1.0 would come back an integer)."""


def split(name: str) -> tuple[str, str]:
    """(node, parameter) of ``/aofc_node.use_nn``; ValueError for a name without both."""
    node, sep, parameter = name.partition(SEPARATOR)
    if not sep or not node.startswith("/") or not parameter:
        raise ValueError(f"{name!r} is not <node>{SEPARATOR}<parameter> (e.g. /aofc_node.use_nn)")
    return node, parameter


def to_foxglove(node: str, name: str, value: ParameterValue) -> foxglove.Parameter | None:
    """One ROS parameter as the protocol shows it; None for one that is not set."""
    if value.type == ParameterType.PARAMETER_NOT_SET:
        return None
    python = python_value(value)
    if value.type == ParameterType.PARAMETER_BYTE_ARRAY:
        python = bytes(python)
    return foxglove.Parameter(node + SEPARATOR + name, value=python, type=HINTS.get(value.type))


class ParameterBridge:
    """get and set of the graph's parameters for the SDK's listener. ``refused(text)`` hears each
    change a node refused (with the node's reason) and each named node that could not be reached;
    ``logger`` each node a listing of every node's parameters passed over (no parameter services,
    or no answer: a node whose executor is busy elsewhere)."""

    def __init__(self, context, refused: Callable[[str], None], logger) -> None:
        self._node = rclpy.create_node("_foxglove_node_parameters", context=context, use_global_arguments=False,
                                       start_parameter_services=False, enable_rosout=False)
        self._executor = SingleThreadedExecutor(context=context)
        self._executor.add_node(self._node)
        self._clients: dict[str, ParameterClient] = {}
        self._lock = threading.Lock()
        self._refused, self._logger = refused, logger

    def _client(self, node: str) -> ParameterClient:
        if node not in self._clients:
            client = ParameterClient(self._node, self._executor, node, TIMEOUT_S)
            client.wait()
            self._clients[node] = client
        return self._clients[node]

    def get(self, names: list[str]) -> list[foxglove.Parameter]:
        """The named parameters (every node's, when ``names`` is empty) as the protocol shows them."""
        with self._lock:
            if not names:
                return [p for node in visible_nodes(self._node) for p in self._values(node, [], self._passed_over)]
            return [p for node, wanted in self._by_node(dict.fromkeys(names)).items()
                    for p in self._values(node, list(wanted))]

    def set(self, parameters: list[foxglove.Parameter]) -> list[foxglove.Parameter]:
        """Ask each node to take its new values; returns the values the nodes hold afterwards (a
        refused change keeps the node's old value, and is reported through ``refused``)."""
        with self._lock:
            after = []
            for node, values in self._by_node({p.name: p.get_value() for p in parameters}).items():
                try:
                    results = self._client(node).set_values(values)
                except TypeError as error:  # a value that is no ROS parameter value
                    self._refused(f"{node}: {error}")
                    results = []
                except ParameterClientError as error:
                    self._refused(str(error))
                    continue
                for result in results:
                    if not result.successful:
                        self._refused(f"{node}{SEPARATOR}{result.name}: refused: {result.reason or 'no reason given'}")
                after += self._values(node, list(values))
            return after

    def _by_node(self, named: dict[str, Any]) -> dict[str, dict[str, Any]]:
        """``{"/node.param": value}`` as ``{"/node": {"param": value}}``; a name that is not one is refused."""
        grouped: dict[str, dict[str, Any]] = {}
        for name, value in named.items():
            try:
                node, parameter = split(name)
            except ValueError as error:
                self._refused(str(error))
                continue
            grouped.setdefault(node, {})[parameter] = value
        return grouped

    def _passed_over(self, text: str) -> None:
        self._logger.info(f"parameters listed without {text}")

    def _values(self, node: str, names: list[str], unreachable: Callable[[str], None] | None = None
                ) -> list[foxglove.Parameter]:
        """The node's values of ``names`` (all of its parameters if empty); none if it cannot be
        reached, which ``unreachable`` hears (default: ``refused``)."""
        try:
            client = self._client(node)
            values: dict[str, Any] = client.get(names or client.names())
        except ParameterClientError as error:
            (unreachable or self._refused)(str(error))
            return []
        return [p for name, value in values.items() if (p := to_foxglove(node, name, value)) is not None]

    def close(self) -> None:
        self._executor.remove_node(self._node)
        self._node.destroy_node()
        self._executor.shutdown()
