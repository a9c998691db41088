"""Another node's ROS parameters through its parameter services, synchronously: list, describe,
get and set, as `ros2 param` does (rclpy.parameter_client.AsyncParameterClient underneath).

Used by `rig param`, by the recorder (every node's parameters at the start of a bag), by the
Foxglove bridge's Parameters capability and by anything else that reads or tunes a running graph."""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable

from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterDescriptor, ParameterType, ParameterValue
from rclpy.node import Node
from rclpy.parameter import Parameter, get_parameter_value, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

from .parameters import number
from .params_file import full_name
from .runtime import spin_until

RESEND_S = 2.0
"""[s] A read (list, describe, get) not answered within this is sent again, until the call's timeout: an
answer the server sends before it has matched the client's reply reader is lost, and rclpy never sends a
request again (seen at a quarter speed: `rig param dump` beside a layout-4 loop, no answer to
list_parameters in 60 s, the node's side thread running). A set is sent once (not idempotent)."""
TYPE_NAMES = {ParameterType.PARAMETER_BOOL: "Boolean", ParameterType.PARAMETER_INTEGER: "Integer",
              ParameterType.PARAMETER_DOUBLE: "Double", ParameterType.PARAMETER_STRING: "String",
              ParameterType.PARAMETER_BYTE_ARRAY: "Byte array", ParameterType.PARAMETER_BOOL_ARRAY: "Boolean array",
              ParameterType.PARAMETER_INTEGER_ARRAY: "Integer array",
              ParameterType.PARAMETER_DOUBLE_ARRAY: "Double array",
              ParameterType.PARAMETER_STRING_ARRAY: "String array", ParameterType.PARAMETER_NOT_SET: "Not set"}
"""How `ros2 param get` names a value's type ("Double value is: 0.5")."""


def base_name(full: str) -> str:
    """A node's name without its namespace."""
    return full.rpartition("/")[2]


def hidden(full: str) -> bool:
    """Whether the node of full name ``full`` is hidden: its name has a leading underscore, as
    `ros2 node list` leaves such nodes out (the terminal tools' own, `_rig_cli_<pid>`)."""
    return base_name(full).startswith("_")


def visible_nodes(node: Node) -> list[str]:
    """The graph's nodes as ``node`` sees them, by full name, without hidden ones."""
    names = {full_name(name, namespace) for name, namespace in node.get_node_names_and_namespaces()}
    return sorted(full for full in names if not hidden(full))


class ParameterClientError(RuntimeError):
    """The node has no parameter services, or did not answer in time."""


@dataclass(frozen=True)
class SetResult:
    name: str
    successful: bool
    reason: str


def parse_value(text: str, descriptor: ParameterDescriptor | None = None) -> ParameterValue:
    """A command-line value as `ros2 param set` reads it (YAML: 1 is an integer, 1.0 a double,
    true a bool); an integer, or a string that is a finite number (``1e9``, which YAML 1.1 reads
    as a string), for a double parameter is taken as that double, as the rig's nodes take it."""
    return _as_declared(get_parameter_value(text), descriptor)


def to_value(python: Any, descriptor: ParameterDescriptor | None = None) -> ParameterValue:
    """A Python value (bool, int, float, str, or a list of one of them) as a ParameterValue; an
    integer or a numeric string for a double parameter is taken as that double. TypeError for any
    other value (None too: setting a parameter to NOT_SET would undeclare it)."""
    if python is None:
        raise TypeError("an unset value: a parameter can be changed, not undeclared")
    try:
        value = Parameter("value", value=python).get_parameter_value()
    except (TypeError, ValueError):
        raise TypeError(f"{python!r} is not a ROS parameter value") from None
    return _as_declared(value, descriptor)


def _as_declared(value: ParameterValue, descriptor: ParameterDescriptor | None) -> ParameterValue:
    """An integer, or a string that is a finite number, for a double parameter as that double
    (as the rig's nodes take them: rig_common.parameters.accept_numbers_for_doubles)."""
    if descriptor is None or descriptor.type != ParameterType.PARAMETER_DOUBLE:
        return value
    if value.type == ParameterType.PARAMETER_INTEGER:
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value.integer_value))
    if value.type == ParameterType.PARAMETER_STRING and (found := number(value.string_value)) is not None:
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=found)
    return value


def python_value(value: ParameterValue) -> Any:
    """The Python value of a ParameterValue (lists for arrays)."""
    result = parameter_value_to_python(value)
    return list(result) if isinstance(result, (tuple, bytes)) or hasattr(result, "tolist") else result


class ParameterClient:
    """The parameters of the node ``target`` (its fully qualified name, e.g. /aofc_node), seen
    from ``node``, whose ``executor`` is spun while a call is under way."""

    def __init__(self, node: Node, executor, target: str, timeout_s: float = 5.0) -> None:
        self.target = full_name(target)
        self._executor, self.timeout_s = executor, timeout_s
        """How long each call waits for the node's answer [s]."""
        self._client = AsyncParameterClient(node, self.target)

    def _call(self, request: Callable[[], Any], what: str, resend: bool = True):
        """The answer to ``request()`` (it sends one and returns its future); a read is sent again
        every RESEND_S until answered (``resend``), within ``timeout_s`` in all."""
        deadline, wait_s = time.monotonic() + self.timeout_s, RESEND_S if resend else self.timeout_s
        futures = [request()]

        def answered():
            return next((f.result() for f in futures if f.done() and f.result() is not None), None)
        while (answer := answered()) is None:
            left = deadline - time.monotonic()
            if left <= 0:
                raise ParameterClientError(f"{self.target} did not answer {what} within {self.timeout_s:g} s")
            if not spin_until(self._executor, lambda: answered() is not None, min(left, wait_s)) and resend:
                futures.append(request())
        return answer

    def wait(self) -> None:
        """Wait for the node's parameter services; ParameterClientError naming the node if none."""
        if not spin_until(self._executor, self._client.services_are_ready, self.timeout_s):
            raise ParameterClientError(f"no node {self.target} with parameter services "
                                       f"(found within {self.timeout_s:g} s)")

    def names(self) -> list[str]:
        return sorted(self._call(self._client.list_parameters, "list_parameters").result.names)

    def describe(self, names: list[str]) -> dict[str, ParameterDescriptor]:
        found = self._call(lambda: self._client.describe_parameters(names), "describe_parameters").descriptors
        return dict(zip(names, found, strict=False))  # a name the node lacks empties the answer

    def get(self, names: list[str]) -> dict[str, ParameterValue]:
        """Each name's value; the node answers nothing at all when one of them is not declared."""
        values = self._call(lambda: self._client.get_parameters(names), "get_parameters").values
        return dict(zip(names, values, strict=False))

    def values(self) -> dict[str, Any]:
        """Every parameter of the node, as Python values, by name."""
        return {name: python_value(value) for name, value in self.get(self.names()).items()}

    def set(self, values: dict[str, str]) -> list[SetResult]:
        """Set parameters from command-line texts (parse_value); the node's verdict on each."""
        return self._set(values, parse_value)

    def set_values(self, values: dict[str, Any]) -> list[SetResult]:
        """Set parameters to Python values (to_value); the node's verdict on each."""
        return self._set(values, to_value)

    def _set(self, values: dict[str, Any], convert: Callable[[Any, ParameterDescriptor | None], ParameterValue]
             ) -> list[SetResult]:
        descriptors = self.describe(list(values))
        declared = set(descriptors) if len(descriptors) == len(values) else set(self.names())
        messages = [ParameterMsg(name=name, value=convert(value, descriptors.get(name)))
                    for name, value in values.items() if name in declared]
        results = self._call(lambda: self._client.set_parameters(messages), "set_parameters",
                             resend=False).results if messages else []
        verdicts = {m.name: SetResult(m.name, r.successful, r.reason) for m, r in zip(messages, results, strict=True)}
        return [verdicts.get(name, SetResult(name, False, f"{self.target} declares no parameter {name!r}"))
                for name in values]
