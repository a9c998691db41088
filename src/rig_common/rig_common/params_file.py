"""The params files a node executable is given (``--ros-args --params-file FILE``), read the way
rcl reads them, so that what rcl would silently ignore is reported: a parameter the node does not
declare (a misspelt key), a node key that names no rig node (``pendulum:`` for ``pendulum_node:``).

rcl applies to a node the ``ros__parameters`` of every top-level key that matches its fully
qualified name: ``pendulum_node``, ``/rig2/pendulum_node``, or a wildcard (``/**`` every node,
``*`` one namespace level, ``**`` any number). No ROS here: executable.main reads the files before
rclpy.init, so that a missing file is one line, and checks them against the node once it is built.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Callable

import yaml

from .nodes import KNOWN_NODES
from .schema import param, parameter_set

ROS_ARGS, END_OF_ROS_ARGS, PARAMS_FILE = "--ros-args", "--", "--params-file"
PARAMETERS_KEY = "ros__parameters"


@dataclass(frozen=True)
@parameter_set
class ParamsFileOptions:
    """How a node executable treats its params files (rig_common.executable.main)."""

    strict: bool = param(False, "a params-file key that this node does not declare, or a node key that names no "
                         "rig node, is an error (exit 2) instead of a warning", read_only=True)


def full_name(name: str, namespace: str = "/") -> str:
    """A node's fully qualified name: ``aofc_node`` in ``/`` is ``/aofc_node``; a name that is
    already absolute is kept."""
    return name if name.startswith("/") else namespace.rstrip("/") + "/" + name


class ParamsFileError(ValueError):
    """A params file that cannot be read."""


def split_arguments(argv: list[str]) -> tuple[list[str], list[str]]:
    """(the user's arguments, the params files) of a command line: the files named by
    ``--params-file`` within ``--ros-args`` ... [``--``] sections, the rest outside them."""
    user: list[str] = []
    files: list[str] = []
    in_ros = False
    tokens = iter(argv)
    for token in tokens:
        if token == ROS_ARGS:
            in_ros = True
        elif in_ros and token == END_OF_ROS_ARGS:
            in_ros = False
        elif in_ros and token == PARAMS_FILE:
            files.append(next(tokens, ""))
        elif not in_ros:
            user.append(token)
    return user, files


def load(path: str) -> dict[str, Any]:
    """The top-level mapping of one params file; ParamsFileError (one line, naming it) otherwise."""
    try:
        with open(path, encoding="utf-8") as stream:
            data = yaml.safe_load(stream)
    except OSError as error:
        raise ParamsFileError(f"params file {path}: {error.strerror or error}") from None
    except yaml.YAMLError as error:
        where = getattr(error, "problem_mark", None)
        line = f" at line {where.line + 1}" if where is not None else ""
        problem = getattr(error, "problem", None) or error
        raise ParamsFileError(f"params file {path}: not YAML{line}: {problem}") from None
    if not isinstance(data, dict):
        raise ParamsFileError(f"params file {path}: expected node keys (pendulum_node: ...), "
                              f"got {type(data).__name__}")
    return data


def node_pattern(key: str) -> re.Pattern[str]:
    """The fully qualified node names a params-file node key applies to, as rcl matches them."""
    key = key if key.startswith("/") else "/" + key
    parts = []
    for token in re.split(r"(/\*\*|\*)", key):
        parts.append({"/**": "(/[^/]+)*", "*": "[^/]*"}.get(token, re.escape(token)))
    return re.compile("".join(parts))


def _flatten(values: Any, prefix: str = "") -> list[str]:
    """The parameter names of a ros__parameters mapping (nested mappings join with '.')."""
    if not isinstance(values, dict):
        return []
    names = []
    for key, value in values.items():
        name = f"{prefix}{key}"
        names += _flatten(value, name + ".") if isinstance(value, dict) else [name]
    return names


def problems(path: str, data: dict[str, Any], node_name: str, namespace: str,
             declares: Callable[[str], bool]) -> list[str]:
    """What rcl ignores in one params file for the node ``node_name`` in ``namespace``: the keys of
    its sections that the node does not declare (``declares(name)`` False), and node keys that
    match no rig node (in any namespace) and are no wildcard for every node."""
    fqn = full_name(node_name, namespace)
    found = []
    for key, section in data.items():
        pattern = node_pattern(str(key))
        if pattern.fullmatch(fqn):
            parameters = section.get(PARAMETERS_KEY) if isinstance(section, dict) else None
            found += [f"params file {path}: {name!r} under {key!r} is not a parameter of {node_name} (ignored)"
                      for name in _flatten(parameters) if not declares(name)]
        elif not any(node_pattern(f"/**/{str(key).rsplit('/', 1)[-1]}").fullmatch("/" + rig) for rig in KNOWN_NODES):
            found.append(f"params file {path}: node key {key!r} matches no rig node (ignored); the nodes are "
                         + ", ".join(KNOWN_NODES))
    return found


def report(node: Any, files: dict[str, dict[str, Any]]) -> None:
    """Warn (one line on the node's log each) of what ``files`` ({path: loaded}) give ``node`` (a
    rig_common.node.RigNode) that it ignores; with its ``strict`` parameter, ParamsFileError instead."""
    found = [line for path, data in files.items()
             for line in problems(path, data, node.get_name(), node.get_namespace(), node.has_parameter)]
    if found and node.params(ParamsFileOptions).strict:
        raise ParamsFileError("; ".join(found) + " (strict:=true)")
    for line in found:
        node.get_logger().warning(line)
