"""The params files a node executable is given (``--ros-args --params-file FILE``), and its
command line's parameters (``-p [node:]name:=value``), read the way rcl reads them, so that what
rcl would silently ignore is reported: a parameter the node does not declare (a misspelt key, a
typo in ``-p``), a node key that names no rig node (``pendulum:`` for ``pendulum_node:``).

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
PARAM_FLAGS = ("-p", "--param")
IGNORED, REFUSED = "ignored", "strict:=true"
"""What a problem's line ends with: a warning's (rcl goes on without it), strict's error's."""
PARAMETERS_KEY = "ros__parameters"


@dataclass(frozen=True)
@parameter_set
class ParamsFileOptions:
    """How a node executable treats its params files (rig_common.executable.main)."""

    strict: bool = param(False, "a params-file key or a command-line -p that this node does not declare, or a "
                         "params-file node key that names no rig node, is an error (exit 2) instead of a "
                         "warning", read_only=True)


def full_name(name: str, namespace: str = "/") -> str:
    """A node's fully qualified name: ``aofc_node`` in ``/`` is ``/aofc_node``; a name that is
    already absolute is kept."""
    return name if name.startswith("/") else namespace.rstrip("/") + "/" + name


class ParamsFileError(ValueError):
    """A params file that cannot be read."""


def split_arguments(argv: list[str]) -> tuple[list[str], list[str]]:
    """(the user's arguments, the params files) of a command line: the files named by
    ``--params-file`` within ``--ros-args`` ... [``--``] sections, the rest outside them."""
    user, files, _ = _scan(argv)
    return user, files


def command_line_parameters(argv: list[str]) -> list[tuple[str, str]]:
    """(node, name) of each ``-p``/``--param [node:]name:=value`` within the command line's
    ``--ros-args`` sections (node: "" when the parameter is for every node of the process)."""
    return _scan(argv)[2]


def _scan(argv: list[str]) -> tuple[list[str], list[str], list[tuple[str, str]]]:
    """(the user's arguments, the params files, the parameters) of a command line."""
    user: list[str] = []
    files: list[str] = []
    parameters: list[tuple[str, str]] = []
    in_ros = False
    tokens = iter(argv)
    for token in tokens:
        if token == ROS_ARGS:
            in_ros = True
        elif in_ros and token == END_OF_ROS_ARGS:
            in_ros = False
        elif in_ros and token == PARAMS_FILE:
            files.append(next(tokens, ""))
        elif in_ros and token in PARAM_FLAGS:
            node, _, name = next(tokens, "").partition(":=")[0].rpartition(":")
            parameters.append((node, name))
        elif not in_ros:
            user.append(token)
    return user, files, parameters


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
             declares: Callable[[str], bool], verdict: str = IGNORED) -> list[str]:
    """What rcl ignores in one params file for the node ``node_name`` in ``namespace``: the keys of
    its sections that the node does not declare (``declares(name)`` False), and node keys that
    match no rig node (in any namespace) and are no wildcard for every node; each line ends with
    ``verdict`` (IGNORED, REFUSED)."""
    fqn = full_name(node_name, namespace)
    found = []
    for key, section in data.items():
        pattern = node_pattern(str(key))
        if pattern.fullmatch(fqn):
            parameters = section.get(PARAMETERS_KEY) if isinstance(section, dict) else None
            found += [f"params file {path}: {name!r} under {key!r} is not a parameter of {node_name} ({verdict})"
                      for name in _flatten(parameters) if not declares(name)]
        elif not any(node_pattern(f"/**/{str(key).rsplit('/', 1)[-1]}").fullmatch("/" + rig) for rig in KNOWN_NODES):
            found.append(f"params file {path}: node key {key!r} matches no rig node ({verdict}); the nodes are "
                         + ", ".join(KNOWN_NODES))
    return found


def command_line_problems(overrides: list[tuple[str, str]], nodes: list[tuple[str, str, Callable[[str], bool]]],
                          verdict: str = IGNORED) -> list[str]:
    """What rcl ignores of the command line's ``-p`` (``overrides``: command_line_parameters) for
    the ``nodes`` of one process ((name, namespace, declares) each): a parameter for every node
    that none of them declares, one for a node that it does not declare, or one for a node that
    is not in the process."""
    found = []
    for target, name in overrides:
        meant = [(node, declares) for node, namespace, declares in nodes
                 if target in ("", node, full_name(node, namespace))]
        given = f"-p {f'{target}:' if target else ''}{name}:=..."
        if not meant:
            found.append(f"command line: {given} names no node of this process ({verdict}); its nodes are "
                         + ", ".join(node for node, _, _ in nodes))
        elif not any(declares(name) for _, declares in meant):
            found.append(f"command line: {given} is not a parameter of {' or '.join(n for n, _ in meant)} ({verdict})")
    return found


def report(nodes: list[Any], files: dict[str, dict[str, Any]], argv: list[str]) -> None:
    """Warn (one line on the node's log each) of what ``files`` ({path: loaded}) and the command
    line ``argv`` give the ``nodes`` of one process (rig_common.node.RigNode) that they ignore;
    when one of them has its ``strict`` parameter, ParamsFileError instead."""
    strict = any(node.params(ParamsFileOptions).strict for node in nodes)
    verdict = REFUSED if strict else IGNORED
    found = [(node, line) for node in nodes for path, data in files.items()
             for line in problems(path, data, node.get_name(), node.get_namespace(), node.has_parameter, verdict)]
    named = [(node.get_name(), node.get_namespace(), node.has_parameter) for node in nodes]
    found += [(nodes[0], line) for line in command_line_problems(command_line_parameters(argv), named, verdict)]
    if found and strict:
        raise ParamsFileError("; ".join(line for _, line in found))
    for node, line in found:
        node.get_logger().warning(line)
