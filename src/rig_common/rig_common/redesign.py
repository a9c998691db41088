"""A realtime loop node's redesign (what a parameter set needs built: the controller's
discretizations and its Lyapunov equation (28)) computed in a process of its own.

The side thread that judges a set shares the interpreter's lock with the loop's thread, and scipy's
matrix functions hold it through their calls, so a redesign there kept the loop waiting: under load a
1-kHz thread of the same process went up to 286 ms without a tick (docs/performance.md, "Parameter changes").
A worker process has an interpreter of its own: the side thread waits on a pipe, the lock released,
and takes back the design pickled (2.3 KB for the paper's controller, 0.1 ms to read).

The worker starts at the node's first run-time set (that set, and any while the worker starts, is
built in the node's process, as before), at normal scheduling on any CPU, and ends with the node
(or with its process, killed: its pipe closes). A value the design refuses is refused with the same
reason. A design that cannot go through a pipe (a hosted controller's class defined in a script, a
design holding a lock), or a worker that fails, is built in the node's process from then on.
"""
from __future__ import annotations

import os
import pickle
import socket
import subprocess
import sys
from multiprocessing.connection import Connection
from typing import Any, Callable

REPLY_TIMEOUT_S = 30.0
"""[s] How long a set waits for the worker's design before it is built in the node's process
instead (and the worker is given up): a worker that hangs must not hang the parameter service."""
REFUSALS = (ValueError, TypeError)
"""What a design raises to refuse its value (rig_controllers' hosted controllers)."""
UNSENDABLE = (pickle.PicklingError, TypeError, AttributeError, ImportError)
"""What pickling a build function, its value or its design raises when it cannot go through the pipe."""


def serve(fd: int) -> None:
    """The worker (``python -m rig_common.redesign FD``): normal scheduling on every CPU (a real-time
    process started it), one BLAS thread (the matrices are 2-4 states), then one reply per request
    until the node's end of the pipe closes. The first request is the node's ``sys.path``."""
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    try:
        os.sched_setaffinity(0, range(os.cpu_count() or 1))
    except OSError:  # a CPU set narrower than the machine: the inherited CPUs then
        pass
    import threadpoolctl

    connection = Connection(fd)
    sys.path[:] = pickle.loads(connection.recv_bytes())
    with threadpoolctl.threadpool_limits(limits=1):
        while True:
            try:
                request = connection.recv_bytes()
            except EOFError:
                return
            connection.send_bytes(_build(request))


def _build(request: bytes) -> bytes:
    try:
        build, value = pickle.loads(request)
    except UNSENDABLE as error:  # a function of the node's __main__, say: the worker does not run that script
        return pickle.dumps(("unsendable", f"{type(error).__name__}: {error}"))
    try:
        design = build(value)
    except REFUSALS as error:
        return pickle.dumps(("refused", type(error), str(error)))
    try:
        return pickle.dumps(("built", design))
    except UNSENDABLE as error:
        return pickle.dumps(("unsendable", f"{type(error).__name__}: {error}"))


class Redesigner:
    """``build(value)`` for one node, in its worker process once the worker is up."""

    def __init__(self, warn: Callable[[str], None]) -> None:
        self._warn = warn
        self._connection = None
        self._process = None
        self._ready = False
        self._given_up = False

    def build(self, build: Callable[[Any], Any], value: Any) -> Any:
        """``build(value)``: in the worker when it is up, else here (starting the worker at the first call)."""
        if self._given_up:
            return build(value)
        try:
            request = pickle.dumps((build, value))
        except UNSENDABLE as error:
            return self._here(build, value, f"it cannot be sent to a worker ({error})")
        if self._process is None:
            self._start(request)  # the worker's warm-up is this very design, built here meanwhile
            return build(value)
        if not self.ready():
            return build(value)  # still starting
        try:
            self._connection.send_bytes(request)
            if not self._connection.poll(REPLY_TIMEOUT_S):
                raise TimeoutError(f"no design within {REPLY_TIMEOUT_S:g} s")
            reply = pickle.loads(self._connection.recv_bytes())
        except (OSError, EOFError, TimeoutError) as error:
            return self._here(build, value, f"its worker failed ({error})")
        if reply[0] == "refused":
            raise reply[1](reply[2])
        if reply[0] == "unsendable":
            return self._here(build, value, f"it cannot go through the worker's pipe ({reply[1]})")
        return reply[1]

    def ready(self, timeout_s: float = 0.0) -> bool:
        """Whether the worker is up (it has built its warm-up), waiting for it up to ``timeout_s``."""
        if not self._ready and self._process is not None and self._connection.poll(timeout_s):
            self._connection.recv_bytes()
            self._ready = True
        return self._ready

    def _start(self, warm_up: bytes) -> None:
        ours, theirs = socket.socketpair()
        self._process = subprocess.Popen([sys.executable, "-m", __name__, str(theirs.fileno())],
                                         pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL)
        theirs.close()
        self._connection = Connection(ours.detach())
        self._connection.send_bytes(pickle.dumps(sys.path))
        self._connection.send_bytes(warm_up)

    def _here(self, build: Callable[[Any], Any], value: Any, why: str) -> Any:
        self._warn(f"redesigns are built in this process from now on: {why}")
        self.close()
        self._given_up = True
        return build(value)

    def close(self) -> None:
        """End the worker (at once: it holds nothing to save)."""
        if self._process is not None:
            self._connection.close()
            self._process.kill()
            self._process.wait()
            self._process, self._ready = None, False


if __name__ == "__main__":
    serve(int(sys.argv[1]))
