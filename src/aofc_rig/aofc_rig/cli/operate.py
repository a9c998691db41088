"""What `rig topic`, `rig node`, `rig param` and `rig diag` do with their arguments (the
arguments: aofc_rig.cli.arguments; the work: aofc_rig.operate.session and operate_params). Exit status as
ros2cli's: 0 done, 1 what was asked for is not there or was refused, 2 a usage mistake."""
from __future__ import annotations

import argparse
import sys

from aofc_rig.cli.reach import reach
from aofc_rig.operate import params as operate_params, session as operate
from rig_common.param_client import ParameterClientError


def _say(line: str) -> None:
    print(line, flush=True)


def _topic(terminal: operate.Session, args: argparse.Namespace) -> int:
    if args.verb == "list":
        print("\n".join(operate.topic_list(terminal, args.show_types)))  # never empty: /rosout at least
        return 0
    if args.verb == "hz":
        return operate.topic_hz(terminal, args.topic, args.window, args.duration, _say)
    return operate.topic_echo(terminal, args.topic, args.once, args.field, _say)


def _node(terminal: operate.Session, args: argparse.Namespace) -> int:
    lines = terminal.nodes() if args.verb == "list" else operate.node_info(terminal, args.node)
    if lines:
        print("\n".join(lines))
    return 0


def _param(terminal: operate.Session, args: argparse.Namespace) -> int:
    if args.verb == "list":
        print("\n".join(operate_params.param_list(terminal, args.node)))
    elif args.verb == "get":
        print(operate_params.param_get(terminal, args.node, args.name))
    elif args.verb == "set":
        ok, text = operate_params.param_set(terminal, args.node, args.name, args.value)
        print(text, file=sys.stdout if ok else sys.stderr)
        return 0 if ok else 1
    else:
        text = operate_params.param_dump(terminal, args.node)
        if args.output is None:
            print(text, end="")
        else:
            args.output.write_text(text)
            print(f"wrote {args.output}", file=sys.stderr)
    return 0


def _diag(terminal: operate.Session, args: argparse.Namespace) -> int:
    return operate_params.diag(terminal, args.once, _say)


COMMANDS = {"topic": _topic, "node": _node, "param": _param, "diag": _diag}


def run(args: argparse.Namespace) -> int:
    reach(args)
    try:
        with operate.session(args.spin_time, args.timeout) as terminal:
            return COMMANDS[args.command](terminal, args)
    except (operate.OperateError, ParameterClientError) as error:
        print(f"rig {args.command}: {error}", file=sys.stderr)
        return 1
