"""ROS parameters declared from the core's frozen parameter dataclasses (rig_common.schema).

Each field becomes a parameter with a ParameterDescriptor (description with unit, range,
read_only) taken from its declaration; the dataclass's own validation is the single judge of
a value: at start-up a refused value raises :class:`ParameterError` (the node exits with one
line), at run time the change is refused with SetParametersResult(successful=False). A node
judges a run-time change, and prepares what it needs, away from its loop's thread, and the loop
takes it between two samples (:class:`Handover`; rig_common.node.RigNode). An integer is taken for a float parameter
(``J1: 1`` in a params file, ``ros2 param set ... J1 1``): rclpy refuses INTEGER for a DOUBLE.
"""
from __future__ import annotations

import dataclasses
import math
import threading
from typing import Any, Callable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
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


def accept_numbers_for_doubles(node: Node) -> None:
    """Run-time sets (set_parameters, the parameter services) of an integer, or of a string that
    is a finite number (``1e9``, which `ros2 param set` sends as a string: its YAML 1.1 reads a
    float only with a dot, ``1.0e+9``), to a DOUBLE parameter become that float before rclpy
    checks the type. One per node: rclpy concatenates what each pre-set callback returns."""
    def to_double(parameters: list[Parameter]) -> list[Parameter]:
        return [p if (number := _number_for_double(node, p)) is None else Parameter(p.name, Parameter.Type.DOUBLE,
                                                                                    number)
                for p in parameters]
    node.add_pre_set_parameters_callback(to_double)


def number(text: str) -> float | None:
    """The finite float a string spells (``1e9``, ``-2.5E-3``), else None (``nan``, ``inf``, words)."""
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def _number_for_double(node: Node, p: Parameter) -> float | None:
    if p.type_ not in (Parameter.Type.INTEGER, Parameter.Type.STRING) or not node.has_parameter(p.name) \
            or node.describe_parameter(p.name).type != ParameterType.PARAMETER_DOUBLE:
        return None
    return float(p.value) if p.type_ == Parameter.Type.INTEGER else number(p.value)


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

    ``value`` is the current dataclass instance and ``prepared`` what ``prepare(value)`` built
    for it (a controller's design, say; None without ``prepare``), which may also refuse a value
    with ValueError for reasons beyond the dataclass (a design that is not stable). A run-time
    change is judged by :meth:`judge`, away from the loop, and takes effect by :meth:`commit`."""

    def __init__(self, node: Node, default: Any, prefix: str = "",
                 prepare: Callable[[Any], object] | None = None) -> None:
        self.names = {prefix + name: name for name, _ in schema.fields(default)}
        """Each parameter's full name -> its field."""
        self.prefix = prefix
        self._prepare = prepare
        values = {}
        for full, name in self.names.items():
            value = getattr(default, name)
            try:
                values[name] = _declare(node, full, value, descriptor(full, value, schema.spec(default, name)))
            except ParameterException as error:
                raise ParameterError(str(error)) from None
        self.value, self.prepared = self._build(values, default)

    def _build(self, values: dict[str, Any], base: Any) -> tuple[Any, object]:
        try:
            value = dataclasses.replace(base, **values)
            return value, None if self._prepare is None else self._prepare(value)
        except (ValueError, TypeError) as error:
            raise ParameterError(str(error)) from None

    def judge(self, parameters: list[Parameter]) -> tuple[Any, object] | None:
        """The value these parameters would make and what it needs, or None when they are not
        this group's; ParameterError with the reason when the value is refused."""
        changes = {self.names[p.name]: p.value for p in parameters if p.name in self.names}
        return self._build(changes, self.value) if changes else None

    def commit(self, value: Any, prepared: object) -> None:
        self.value, self.prepared = value, prepared


def judge_groups(groups, parameters: list[Parameter]) -> list[tuple[DataclassParameters, Any, object]]:
    """Each group these parameters change, with its new value and what that needs; ParameterError
    with the reason when one group refuses (then nothing changes)."""
    return [(group, *change) for group in groups if (change := group.judge(parameters)) is not None]


class Handover:
    """A change prepared away from the loop, taken by the loop's thread between two samples, the
    way ros2_control's RealtimeBuffer hands a new command to its update loop: the sample after
    :meth:`take` uses it whole. :meth:`offer` (the side thread) waits until it is taken, and
    withdraws it when it is not taken in time: a change either takes effect whole or not at all."""

    def __init__(self) -> None:
        self.pending: list[tuple[int, Callable[[], None]]] = []
        """What the loop's thread applies at its next sample boundary, in order (empty: nothing)."""
        self._lock = threading.Lock()
        self._taken = threading.Condition(self._lock)
        self._offered = self._applied = 0
        self.moment = ""
        """When the latest change took effect, in words (the sample it took effect at)."""

    def offer(self, apply: Callable[[], None], timeout_s: float) -> bool:
        """Queue ``apply`` after what is pending; whether the loop took it within ``timeout_s``
        (if not, it is withdrawn: it will never be applied)."""
        with self._lock:
            self._offered += 1
            mine = self._offered
            self.pending = [*self.pending, (mine, apply)]
            if self._taken.wait_for(lambda: self._applied >= mine, timeout_s):
                return True
            self.pending = [entry for entry in self.pending if entry[0] != mine]
            return False

    def take(self, moment: str) -> None:
        """The loop's thread, between two samples (``moment``: which, in words)."""
        if not self.pending:
            return
        with self._lock:
            pending, self.pending = self.pending, []
            if not pending:
                return
            try:
                for _, apply in pending:
                    apply()
            finally:
                self.moment, self._applied = moment, pending[-1][0]
                self._taken.notify_all()
