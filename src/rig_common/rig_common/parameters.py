"""ROS parameters declared from the core's frozen parameter dataclasses (rig_common.schema).

Each field becomes a parameter with a ParameterDescriptor (description with unit, range,
read_only) taken from its declaration; the dataclass's own validation is the single judge of
a value: at start-up a refused value raises :class:`ParameterError` (the node exits with one
line), at run time the change is refused with SetParametersResult(successful=False); an accepted
change is logged (INFO ``parameter NAME: OLD -> NEW``). An integer is taken for a float parameter
(``J1: 1`` in a params file, ``ros2 param set ... J1 1``): rclpy refuses INTEGER for a DOUBLE.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from . import schema


class ParameterError(ValueError):
    """A parameter value the node cannot start with."""


_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}
_INT_LIMIT = 2**62


def descriptor(name: str, default: Any, spec: schema.Param) -> ParameterDescriptor:
    kind = type(default)
    d = ParameterDescriptor(name=name, type=_TYPES[kind], description=spec.text(), read_only=spec.read_only)
    low, high = spec.low, spec.high
    if low is None and high is None:
        return d
    if kind is float:
        d.floating_point_range = [FloatingPointRange(from_value=-math.inf if low is None else float(low),
                                                     to_value=math.inf if high is None else float(high), step=0.0)]
    elif kind is int:
        d.integer_range = [IntegerRange(from_value=int(-_INT_LIMIT if low is None else low),
                                        to_value=int(_INT_LIMIT if high is None else high), step=1)]
    return d


def accept_integers_for_doubles(node: Node) -> None:
    """Run-time sets (set_parameters, the parameter services) of an integer to a DOUBLE parameter
    become that float before rclpy checks the type. One per node: rclpy concatenates what each
    pre-set callback returns."""
    def to_double(parameters: list[Parameter]) -> list[Parameter]:
        return [Parameter(p.name, Parameter.Type.DOUBLE, float(p.value)) if _double_given_integer(node, p) else p
                for p in parameters]
    node.add_pre_set_parameters_callback(to_double)


def _double_given_integer(node: Node, p: Parameter) -> bool:
    return (p.type_ == Parameter.Type.INTEGER and node.has_parameter(p.name)
            and node.describe_parameter(p.name).type == ParameterType.PARAMETER_DOUBLE)


def _declare(node: Node, name: str, default: Any, d: ParameterDescriptor) -> Any:
    """Declare one parameter with its override (params file, ``-p``, ``parameter_overrides``), an
    integer override of a float parameter as that float, and of a string parameter as its digits
    (``-p cpus:=1``, which YAML reads as an integer). rclpy reads the overrides from
    Node._parameter_overrides in declare_parameter and offers no public accessor of them."""
    override = node._parameter_overrides.get(name)
    if isinstance(default, (float, str)) and override is not None and override.type_ == Parameter.Type.INTEGER:
        return node.declare_parameter(name, type(default)(override.value), d, ignore_override=True).value
    return node.declare_parameter(name, default, d).value


class DataclassParameters:
    """The fields of one parameter dataclass, declared on a node under an optional prefix.

    ``value`` is the current dataclass instance; ``on_change(new)`` is called after an
    accepted run-time change; ``check(new)``, if given, may refuse a value with ValueError for
    reasons beyond the dataclass (a controller design that is not stable, say)."""

    def __init__(self, node: Node, default: Any, prefix: str = "",
                 on_change: Callable[[Any], None] | None = None,
                 check: Callable[[Any], object] | None = None) -> None:
        self._names = {prefix + name: name for name, _ in schema.fields(default)}
        self._logger = node.get_logger()
        self._on_change = on_change
        self._check = check
        self._pending: Any = None
        values = {}
        for full, name in self._names.items():
            value = getattr(default, name)
            try:
                values[name] = _declare(node, full, value, descriptor(full, value, schema.spec(default, name)))
            except ParameterException as error:
                raise ParameterError(str(error)) from None
        self.value = self._build(values, default)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    def _build(self, values: dict[str, Any], base: Any) -> Any:
        try:
            value = dataclasses.replace(base, **values)
            if self._check is not None:
                self._check(value)
            return value
        except (ValueError, TypeError) as error:
            raise ParameterError(str(error)) from None

    def _validate(self, parameters) -> SetParametersResult:
        changes = {self._names[p.name]: p.value for p in parameters if p.name in self._names}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            self._pending = self._build(changes, self.value)
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply(self, parameters) -> None:
        if self._pending is None or not any(p.name in self._names for p in parameters):
            return
        old, self.value, self._pending = self.value, self._pending, None
        for p in parameters:
            if p.name in self._names:
                name = self._names[p.name]
                self._logger.info(f"parameter {p.name}: {getattr(old, name)!r} -> {getattr(self.value, name)!r}")
        if self._on_change is not None:
            self._on_change(self.value)

