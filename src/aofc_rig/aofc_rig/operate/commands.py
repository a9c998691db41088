"""What each operator command does in a session (aofc_rig.operate.session): the daemon's, or the
command's own (aofc_rig.cli.operate decides which). Exit status as ros2cli's: 0 done, 1 what was
asked for is not there or was refused."""
from __future__ import annotations

import argparse
import sys

from aofc_rig.operate import params as operate_params, session as operate
from aofc_rig.operate.session import OperateError
from rig_common.param_client import ParameterClientError


def _say(line: str) -> None:
    print(line, flush=True)


def _absent(command: str, lines: list[str]) -> int:
    """Name on stderr each node the session expected and did not find; 1 if there is one."""
    for line in lines:
        print(f"rig {command}: {line}", file=sys.stderr)
    return 1 if lines else 0


def _topic(terminal: operate.Session, args: argparse.Namespace) -> int:
    if args.verb == "list":
        topics, absent = operate.topic_list(terminal, args.show_types)
        print("\n".join(topics))  # never empty: /rosout at least
        return _absent("topic", absent)
    if args.verb == "hz":
        return operate.topic_hz(terminal, args.topic, args.window, args.duration, _say)
    return operate.topic_echo(terminal, args.topic, args.once, args.field, _say)


def _node(terminal: operate.Session, args: argparse.Namespace) -> int:
    if args.verb == "info":
        print("\n".join(operate.node_info(terminal, args.node)))
        return 0
    nodes, absent = terminal.discover()
    if nodes:
        print("\n".join(nodes))
    return _absent("node", absent)


def _param(terminal: operate.Session, args: argparse.Namespace) -> int:
    if args.verb == "list":
        lines, absent = operate_params.param_list(terminal, args.node)
        print("\n".join(lines))
        return _absent("param", absent)
    if args.verb == "get":
        print(operate_params.param_get(terminal, args.node, args.name))
    elif args.verb == "set":
        verdicts = operate_params.param_set(terminal, args.node, args.pairs)
        for ok, text in verdicts:
            print(text, file=sys.stdout if ok else sys.stderr)
        return 0 if all(ok for ok, _ in verdicts) else 1
    else:
        text = operate_params.param_dump(terminal, args.node)
        if args.output is None:
            print(text, end="")
        else:
            args.output.write_text(text)
            print(f"wrote {args.output}", file=sys.stderr)
    return 0


def _diag(terminal: operate.Session, args: argparse.Namespace) -> int:
    return operate_params.diag(terminal, _say)


COMMANDS = {"topic": _topic, "node": _node, "param": _param, "diag": _diag}


def execute(terminal: operate.Session, args: argparse.Namespace) -> int:
    """One command in ``terminal``'s session (the daemon's or the command's own)."""
    try:
        return COMMANDS[args.command](terminal, args)
    except (OperateError, ParameterClientError) as error:
        print(f"rig {args.command}: {error}", file=sys.stderr)
        return 1
