"""`rig`'s daemon: one process that keeps a session in the graph (aofc_rig.operate.session) between
operator commands, as `ros2 daemon` keeps one participant, so that a command finds the graph
already discovered and answers at once, and a node that left is named (gone) instead of missing
from a table.

The first command that needs it starts it; it ends after ``idle_s`` without a request, on
`rig daemon stop`, or on SIGTERM. It listens on an abstract Unix socket (no file to leave behind)
named by the user and by everything that decides which graph a participant sees (the DDS
environment, the Python that runs rig); it answers only its own user. A request is one JSON line
of a command's arguments; the answer one JSON line: exit status, stdout, stderr."""
from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import select
import signal
import socket
import struct
import subprocess
import sys
import time
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path
from typing import Any, Callable

IDLE_S = 600.0
"""How long the daemon waits for a request before it ends (`ros2 daemon` never ends; ours is
started on demand, so it need not outlive its use)."""
START_TIMEOUT_S = 10.0
"""How long a command waits for a daemon it started to listen (it binds before it imports rclpy)."""
POLL_S = 0.05
"""How often the daemon looks for a request between spins of its executor."""
REQUEST_TIMEOUT_S = 5.0
"""How long the daemon waits for a client's request line, or to send its answer."""
GRAPH_ENVIRONMENT = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY",
                     "RMW_IMPLEMENTATION", "ROS_DISCOVERY_SERVER", "FASTRTPS_DEFAULT_PROFILES_FILE",
                     "FASTDDS_DEFAULT_PROFILES_FILE", "ROS_SECURITY_ENABLE", "ROS_SECURITY_KEYSTORE")
"""The environment that decides which graph a participant sees: a daemon per combination."""


class DaemonError(RuntimeError):
    """The daemon could not be started or reached."""


def address() -> bytes:
    """The abstract socket name of the daemon for this user, this graph and this code (the newest
    change to the operator commands' modules: a daemon runs the code it started with, so a command
    after an upgrade starts a new one, and the old one ends when idle)."""
    code = max(path.stat().st_mtime_ns for path in Path(__file__).parent.glob("*.py"))
    key = json.dumps([sys.executable, code] + [os.environ.get(name) for name in GRAPH_ENVIRONMENT])
    return f"\0rig-daemon-{os.getuid()}-{hashlib.sha1(key.encode()).hexdigest()[:16]}".encode()


def _receive_line(connection: socket.socket) -> bytes:
    data = b""
    while not data.endswith(b"\n"):
        chunk = connection.recv(65536)
        if not chunk:
            raise ConnectionError("the connection closed before a whole line")
        data += chunk
    return data


def _connect() -> socket.socket | None:
    connection = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        connection.connect(address())
    except (ConnectionRefusedError, FileNotFoundError):
        connection.close()
        return None
    return connection


def start(idle_s: float = IDLE_S) -> None:
    """Start a daemon for this graph unless one runs; return once it listens."""
    try:
        done = subprocess.run([sys.executable, "-m", __name__, "--idle", repr(idle_s)], stdin=subprocess.DEVNULL,
                              capture_output=True, text=True, timeout=START_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise DaemonError(f"the rig daemon did not start within {START_TIMEOUT_S:g} s") from None
    if done.returncode != 0:
        raise DaemonError(f"the rig daemon did not start: {done.stderr.strip() or done.returncode}")


def request(payload: dict[str, Any], answer_within_s: float, start_if_absent: bool = True) -> dict[str, Any] | None:
    """The daemon's answer to ``payload`` (starting a daemon first if none runs and
    ``start_if_absent``; None if none runs and it may not)."""
    connection = _connect()
    if connection is None:
        if not start_if_absent:
            return None
        start()
        connection = _connect()
        if connection is None:
            raise DaemonError("the rig daemon started but does not listen")
    with connection:
        connection.settimeout(answer_within_s)
        try:
            connection.sendall(json.dumps(payload).encode() + b"\n")
            return json.loads(_receive_line(connection))
        except (TimeoutError, ConnectionError) as error:
            raise DaemonError(f"the rig daemon did not answer within {answer_within_s:g} s ({error})") from None


def _same_user(connection: socket.socket) -> bool:
    credentials = connection.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, struct.calcsize("3i"))
    return struct.unpack("3i", credentials)[1] == os.getuid()


Execute = Callable[[Any, argparse.Namespace], int]


def _answer(terminal, execute: Execute, payload: dict[str, Any], started: float) -> dict[str, Any]:
    if payload.get("verb") == "status":
        return {"status": 0, "stdout": f"rig daemon: pid {os.getpid()}, up {time.monotonic() - started:.0f} s, "
                                       f"{len(terminal.refresh())} nodes in the graph\n", "stderr": ""}
    args = argparse.Namespace(**payload)
    terminal.spin_time_s, terminal.timeout_s = args.spin_time, args.timeout
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            status = execute(terminal, args)
        except Exception as error:  # noqa: BLE001 - the daemon outlives a command it could not answer
            print(f"rig {args.command}: the daemon failed on this command: {error!r}", file=sys.stderr)
            status = 1
    return {"status": status, "stdout": out.getvalue(), "stderr": err.getvalue()}


def _serve_one(connection: socket.socket, terminal, execute: Execute, started: float, stopping: list[int]) -> None:
    payload = json.loads(_receive_line(connection))
    if payload.get("verb") == "stop":
        stopping.append(0)
        answer = {"status": 0, "stdout": f"rig daemon: pid {os.getpid()} stopped\n", "stderr": ""}
    else:
        answer = _answer(terminal, execute, payload, started)
    connection.sendall(json.dumps(answer).encode() + b"\n")


def serve(listener: socket.socket, idle_s: float) -> None:
    """Answer requests until ``idle_s`` passes without one, a stop request, or SIGTERM."""
    from aofc_rig.operate import params, session
    from aofc_rig.operate.commands import execute

    stopping: list[int] = []
    for signum in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signum, lambda number, frame: stopping.append(number))
    started = last_request = time.monotonic()
    with session.session(3.0, 5.0) as terminal:  # each request sets its own --spin-time and --timeout
        params.watch(terminal)
        while not stopping and time.monotonic() - last_request < idle_s:
            terminal.spin_for(POLL_S)
            terminal.refresh()
            if not select.select([listener], [], [], 0)[0]:
                continue
            connection, _ = listener.accept()
            last_request = time.monotonic()
            with connection:
                connection.settimeout(REQUEST_TIMEOUT_S)
                try:
                    if _same_user(connection):
                        _serve_one(connection, terminal, execute, started, stopping)
                except (OSError, ValueError):  # a client that went away or sent no request: the next one
                    continue
    listener.close()


def main(argv: list[str] | None = None) -> int:
    """Bind, then fork: the parent says the daemon listens and ends (so the command that started it
    need not wait for a child), the child leaves the command's session and serves."""
    parser = argparse.ArgumentParser(prog="python -m aofc_rig.operate.daemon")
    parser.add_argument("--idle", type=float, default=IDLE_S)
    args = parser.parse_args(argv)
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        listener.bind(address())
    except OSError:  # one runs already (another command started it first)
        return 0
    listener.listen(16)
    left, joined = os.pipe()
    if os.fork():  # the parent: once the child has its own session, out of reach of its starter's group
        os.close(joined)
        os.read(left, 1)
        return 0
    os.close(left)
    os.setsid()
    os.write(joined, b"1")
    os.close(joined)
    devnull = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):
        os.dup2(devnull, fd)
    serve(listener, args.idle)
    return 0


if __name__ == "__main__":
    sys.exit(main())
