"""What `rig topic`, `rig node`, `rig param`, `rig diag` and `rig daemon` do with their arguments
(the arguments: aofc_rig.cli.arguments; the work: aofc_rig.operate.session and operate_params, in
the daemon's session (aofc_rig.operate.daemon) unless --no-daemon or the command streams). Exit
status as ros2cli's: 0 done, 1 what was asked for is not there or was refused, 2 a usage mistake."""
from __future__ import annotations

import argparse
import sys
import time
from typing import Callable

from aofc_rig.cli.reach import reach
from aofc_rig.operate import daemon

REFRESH = "\033[H\033[2J"
"""What clears the terminal before each refreshed table of `rig diag`."""


def _once(args: argparse.Namespace) -> bool:
    return args.command != "diag" or args.once


def _streams(args: argparse.Namespace) -> bool:
    """Commands that print until Ctrl-C run in their own session, beside the daemon."""
    return args.command == "topic" and args.verb in ("hz", "echo")


def _by_daemon(args: argparse.Namespace) -> int:
    """The command answered by the daemon (started if none runs); a file to write, written here."""
    payload = {**vars(args), "output": None} if getattr(args, "output", None) is not None else vars(args)
    answer = daemon.request(payload, 10.0 + args.spin_time + 3 * args.timeout)  # its start, discovery, waits
    if getattr(args, "output", None) is not None and answer["status"] == 0:
        args.output.write_text(answer["stdout"])
        answer["stdout"], answer["stderr"] = "", f"wrote {args.output}\n"
    print(answer["stdout"], end="", flush=True)
    print(answer["stderr"], end="", file=sys.stderr, flush=True)
    return answer["status"]


def _refreshed(answer: Callable[[], int], pause: Callable[[float], None]) -> int:
    """`rig diag` without --once: the table again each second, until Ctrl-C."""
    try:
        while True:
            print(REFRESH + time.strftime("%H:%M:%S"), flush=True)
            answer()
            pause(1.0)
    except KeyboardInterrupt:
        return 0


def _daemon(args: argparse.Namespace) -> int:
    if args.verb == "start":
        daemon.start(args.idle)
    answer = daemon.request({"verb": "status" if args.verb == "start" else args.verb}, 10.0, start_if_absent=False)
    if answer is None:
        print("rig daemon: not running", file=sys.stderr if args.verb == "status" else sys.stdout)
        return 1 if args.verb == "status" else 0
    print(answer["stdout"], end="")
    return 0


def run(args: argparse.Namespace) -> int:
    reach(args)
    try:
        if args.command == "daemon":
            return _daemon(args)
        if not (args.no_daemon or _streams(args)):
            return _by_daemon(args) if _once(args) else _refreshed(lambda: _by_daemon(args), time.sleep)
    except daemon.DaemonError as error:
        print(f"rig {args.command}: {error}", file=sys.stderr)
        return 1
    from aofc_rig.operate.commands import execute
    from aofc_rig.operate.session import session

    with session(args.spin_time, args.timeout, message_info=args.command == "topic" and args.verb == "hz") as terminal:
        return execute(terminal, args) if _once(args) else _refreshed(lambda: execute(terminal, args),
                                                                      terminal.spin_for)
