"""`<node executable> --help`: the node's parameters from their declarations (rig_common.schema),
printed without starting ROS."""
from __future__ import annotations

import sys
from typing import Any

import yaml

from . import schema

HELP_FLAGS = ("-h", "--help")
ROS_TYPE = {bool: "bool", int: "integer", float: "double", str: "string"}
"""The ROS parameter type of each field type (rig_common.parameters declares them so)."""


def wants_help(user_arguments: list[str]) -> bool:
    return any(a in HELP_FLAGS for a in user_arguments)


def yaml_scalar(value: Any) -> str:
    """A value as YAML writes it: after ``-p NAME:=``, and in a params file."""
    return yaml.safe_dump(value, default_flow_style=True).removesuffix("\n...\n").strip()


def parameter_lines(cls: type, prefix: str = "") -> list[str]:
    """Two lines per field: name, type, default, unit, range, read-only; then its description."""
    default = cls()
    lines = []
    for name, spec in schema.fields(cls):
        value = getattr(default, name)
        unit = f" [{spec.unit}]" if spec.unit else ""
        rules = ", ".join(r for r in (" | ".join(spec.choices), spec.rules_text()) if r)
        rules = f"; {rules}" if rules else ""
        lines.append(f"  {prefix}{name} ({ROS_TYPE[type(value)]}) = {yaml_scalar(value)}{unit}{rules}")
        lines.append(f"      {spec.description}")
    return lines


def help_text(name: str, node_class: Any) -> str:
    """The --help of node executable ``name``: the first paragraph of its module's docstring and
    the parameters of every group it declares (``node_class.parameter_groups()``, rig_common.node)."""
    summary = (sys.modules[node_class.__module__].__doc__ or "").split("\n\n")[0].strip()
    lines = [f"usage: {name} [-h] [--ros-args [-p NAME:=VALUE ...] [--params-file FILE ...] [-r FROM:=TO ...]]",
             "", summary, "",
             "parameters (NAME (TYPE) = DEFAULT [UNIT]; RANGE, read-only: fixed once the node runs):"]
    for group in node_class.parameter_groups():
        lines += ["", f" {group.cls.__module__}.{group.cls.__name__}:", *parameter_lines(group.cls, group.prefix)]
    return "\n".join(lines) + "\n"
