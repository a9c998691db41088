"""The parameters of the loop's nodes that can change while the rig runs, read from their
declarations (the nodes' parameter dataclasses, rig_common.schema), and for each a value near the
one in force that its declaration accepts and one it refuses: what `rig bench --tune` and the
tests that change every parameter during a run set."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from aofc_rig.graph.container import node_class
from rig_common import schema
from rig_common.nodes import LOOP_NODES

NEARBY = 0.1
"""A nearby value is 10% away from the one in force (or, from 0, NEARBY_FROM_ZERO away)."""
NEARBY_FROM_ZERO = 0.001
NOT_A_CHOICE = "not_a_choice"
"""A text that is no parameter's value: refused by a type (numbers, booleans) or by its choices."""


@dataclass(frozen=True)
class Settable:
    """One parameter that can change at run time: its node, its ROS name and its declaration."""

    node: str
    name: str
    spec: schema.Param
    default: Any
    """Its dataclass's default (a run may start from another value: see :func:`nearby`)."""


def settable(nodes: tuple[str, ...] = LOOP_NODES) -> list[Settable]:
    """Every parameter of ``nodes`` that is not read-only, in declaration order."""
    return [Settable(node, group.prefix + name, spec, getattr(group.cls(), name))
            for node in nodes for group in node_class(node).parameter_groups()
            for name, spec in schema.fields(group.cls) if not spec.read_only]


def nearby(value: Any, spec: schema.Param) -> Any:
    """A value near ``value`` within ``spec``'s rules: a boolean flipped, the next of the choices,
    a number NEARBY above it (below it where that is out of bounds)."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, str):
        return spec.choices[(spec.choices.index(value) + 1) % len(spec.choices)] if spec.choices else value
    step = abs(value) * NEARBY if value else NEARBY_FROM_ZERO
    for candidate in (value + step, value - step):
        candidate = type(value)(float(f"{candidate:.6g}"))
        if schema.within(candidate, spec):
            return candidate
    return value


def outside(value: Any, spec: schema.Param) -> Any:
    """A value ``spec`` refuses: below (or above) its bounds, else one that is not of its type or
    not one of its choices."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if spec.low is not None:
            return type(value)(spec.low - max(1, abs(spec.low)))
        if spec.high is not None:
            return type(value)(spec.high + max(1, abs(spec.high)))
    return NOT_A_CHOICE


def as_text(value: Any) -> str:
    """A value as `rig param set` reads it (YAML)."""
    return ("true" if value else "false") if isinstance(value, bool) else str(value)
