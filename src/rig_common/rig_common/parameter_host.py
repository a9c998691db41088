"""The parameter services of a realtime process's loop nodes, served by a helper process.

A rig process's side thread (rig_common.side) shares the interpreter's lock with its loop's thread, so
whatever Python it runs costs the loop: each time the loop's executor lets the lock go (every wait)
and takes it back, it waits for the side thread's switch interval. rclpy's service machinery is that
Python: a `get_parameters` every 50 ms raised the default layout's missed ticks from 4 / 6 / 17 to
3 / 40 / 31 in three 40-s runs (docs/performance.md, "Parameter services in a process of their own").

Here a helper process (``python -m rig_common.parameter_host FD``, normal scheduling on every CPU, an
interpreter of its own) holds, for each node, a hidden shadow node (``_<name>_parameters``) with the
same parameters, declared by the same code from the node's current values. It serves
`/<node>/list_parameters`, `describe_parameters`, `get_parameters`, `get_parameter_types`,
`set_parameters` and `set_parameters_atomically` under the node's name, judges a set as the node
would (rclpy's type, range and read-only checks, the dataclass, the redesign) and publishes its
/parameter_events in the node's name. Only an accepted change reaches the node's process: through a
pipe, the judged value with what it needs built, which the loop takes at a sample boundary
(parameter_changes). The node's process answers whether the loop took it; a get, a list or a refused
set costs it nothing.

Differences from a node that serves its own parameters: `rig node info` / `ros2 node info` list the
six services under the shadow node, not the node; a remapping of one of those service names is not
followed; `use_sim_time` cannot change at run time (a realtime loop keeps the wall clock). When the
helper cannot start or ends, the node serves its parameters itself again (a warning says so).
"""
from __future__ import annotations

import os
import pickle
import queue
import signal
import socket
import subprocess
import sys
import threading
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any, Callable, Sequence

START_TIMEOUT_S = 30.0
"""[s] How long a process waits for its helper's services to be up before it serves them itself
(its start imports rclpy and the controllers and builds their designs: 1-3 s here)."""
ANSWER_MARGIN_S = 3.0
"""[s] How long past the node's hand-over timeout the helper waits for its answer to a set before
it refuses the set (the node's process is then stalled)."""
REBUILD = "rebuild"
"""In place of what a set needs built, when that cannot go through the pipe: the node builds it."""


def rebuild(prepared: object) -> bool:
    """Whether what a set needs came as REBUILD (a design is never a string)."""
    return isinstance(prepared, str) and prepared == REBUILD
UNSENDABLE = (pickle.PicklingError, TypeError, AttributeError, ImportError)
"""What pickling raises for what cannot go through the pipe (a class defined in a script, a lock)."""
SPIN_PERIOD_S = 0.1
"""[s] How often the helper checks whether its node's process has closed the pipe."""
SERVICES = ("describe_parameters", "get_parameters", "get_parameter_types", "list_parameters", "set_parameters",
            "set_parameters_atomically")
"""rclpy's parameter services (rclpy.parameter_service), by the last part of their names."""


@dataclass(frozen=True)
class NodeSpec:
    """What the helper needs to stand in for one node's parameters."""

    name: str
    namespace: str
    values: list
    """Every parameter of the node, as rclpy Parameters with their current values."""
    groups: list
    """Each parameter dataclass of the node and its prefix, in their order of declaration."""
    preparer: Callable[[Any], object] | None
    """What the node's prepare_parameters does, as a function that can go through a pipe."""
    handover_timeout_s: float


# -- the helper process
def serve(fd: int) -> None:
    """The helper: one shadow node per NodeSpec, until the node process's end of the pipe closes."""
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    try:
        os.sched_setaffinity(0, range(os.cpu_count() or 1))
    except OSError:  # a CPU set narrower than the machine: the inherited CPUs then
        pass
    for signum in (signal.SIGINT, signal.SIGTERM):  # Ctrl-C reaches the whole group: end with the node's process
        signal.signal(signum, signal.SIG_IGN)
    connection = Connection(fd)
    sys.path[:] = pickle.loads(connection.recv_bytes())
    specs: list[NodeSpec] = pickle.loads(connection.recv_bytes())
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    pipe = _Pipe(connection)
    executor = SingleThreadedExecutor()
    shadow_class = _shadow_class()
    shadows = [shadow_class(spec, pipe) for spec in specs]
    for shadow in shadows:
        executor.add_node(shadow)
    pipe.send(("ready",))
    threading.Thread(target=pipe.read, args=(rclpy.try_shutdown,), daemon=True).start()
    try:
        while rclpy.ok():
            try:
                executor.spin_once(timeout_sec=SPIN_PERIOD_S)
            except Exception as error:  # one failed request must not end the others' service
                if rclpy.ok():
                    print(f"rig parameter host: {type(error).__name__}: {error}", file=sys.stderr, flush=True)
    finally:
        for shadow in shadows:
            shadow.destroy_node()
        rclpy.try_shutdown()


class _Pipe:
    """The helper's end: sets asked of the node's process, answered by the reading thread."""

    def __init__(self, connection: Connection) -> None:
        self._connection = connection
        self._lock = threading.Lock()
        self._answers: dict[int, queue.SimpleQueue] = {}
        self._next = 0

    def send(self, message: tuple) -> None:
        with self._lock:
            self._connection.send_bytes(pickle.dumps(message))

    def ask(self, name: str, parameters: list, judged: list, timeout_s: float) -> str | None:
        """Hand an accepted set to node ``name``; the reason it was not taken, or None."""
        with self._lock:
            self._next += 1
            ask_id, answer = self._next, queue.SimpleQueue()
            self._answers[ask_id] = answer
        try:
            message = pickle.dumps(("set", ask_id, name, parameters, judged))
        except UNSENDABLE:
            message = pickle.dumps(("set", ask_id, name, parameters,
                                    [(cls, value, REBUILD) for cls, value, _ in judged]))
        with self._lock:
            self._connection.send_bytes(message)
        try:
            return answer.get(timeout=timeout_s)
        except queue.Empty:
            return f"the node's process did not answer within {timeout_s:g} s (it is stalled): nothing changed"
        finally:
            with self._lock:
                del self._answers[ask_id]

    def read(self, ended: Callable[[], None]) -> None:
        while True:
            try:
                _, ask_id, reason = pickle.loads(self._connection.recv_bytes())
            except (EOFError, OSError):
                ended()
                return
            with self._lock:
                answer = self._answers.get(ask_id)
            if answer is not None:  # else asked too long ago: refused already
                answer.put(reason)


def _shadow_class():
    """The shadow node's class (rclpy is imported by the helper only once its path is set)."""
    from rcl_interfaces.msg import SetParametersResult
    from rclpy.node import Node
    from rclpy.parameter_service import ParameterService

    from .parameters import DataclassParameters, ParameterError, accept_numbers_for_doubles, judge_groups

    class Shadow(Node):
        """A hidden node whose parameters are one node's, served under that node's name: rclpy
        names the parameter services and a ParameterEvent's ``node`` after ``get_name()``."""

        def __init__(self, spec: NodeSpec, pipe: _Pipe) -> None:
            self._served, self._spec, self._pipe = spec.name, spec, pipe
            super().__init__(f"_{spec.name}_parameters", namespace=spec.namespace, parameter_overrides=spec.values,
                             start_parameter_services=False, enable_rosout=False)
            accept_numbers_for_doubles(self)
            self._groups = [DataclassParameters(self, cls(), prefix, prepare=spec.preparer) for cls, prefix in
                            spec.groups]
            self.add_on_set_parameters_callback(self._judge)
            ParameterService(self)

        def get_name(self) -> str:
            return self._served

        def _judge(self, parameters: list) -> SetParametersResult:
            try:
                judged = judge_groups(self._groups, parameters)
            except ParameterError as error:
                return SetParametersResult(successful=False, reason=str(error))
            others = [p.name for p in parameters if not any(p.name in group.names for group in self._groups)]
            if others:  # use_sim_time: rclpy's own, which the node's process would not see
                return SetParametersResult(successful=False, reason=f"{', '.join(others)} cannot change while the "
                                           "loop runs")
            reason = self._pipe.ask(self._served, parameters,
                                    [(type(value), value, prepared) for _, value, prepared in judged],
                                    self._spec.handover_timeout_s + ANSWER_MARGIN_S)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
            for group, value, prepared in judged:
                group.commit(value, prepared)
            return SetParametersResult(successful=True)

    return Shadow


# -- the node's process
class ParameterHost:
    """The helper serving the parameter services of ``nodes`` (one process's, which serve none
    themselves), started here."""

    def __init__(self, nodes: Sequence, specs: list[NodeSpec]) -> None:
        self._nodes = {node.get_name(): node for node in nodes}
        ours, theirs = socket.socketpair()
        self._process = subprocess.Popen([sys.executable, "-m", __name__, str(theirs.fileno())],
                                         pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL)
        theirs.close()
        self._connection = Connection(ours.detach())
        self._lock = threading.Lock()
        self._closing = False
        self._connection.send_bytes(pickle.dumps(sys.path))
        self._connection.send_bytes(pickle.dumps(specs))
        if not self._connection.poll(START_TIMEOUT_S):
            self.close()
            raise TimeoutError(f"its services were not up within {START_TIMEOUT_S:g} s")
        try:
            ready = pickle.loads(self._connection.recv_bytes()) == ("ready",)
        except EOFError:  # it ended while starting (its reason on stderr)
            ready = False
        if not ready:
            self.close()
            raise RuntimeError(f"it ended while starting (exit status {self._process.returncode})")
        self._thread = threading.Thread(target=self._read, name="rig parameter host", daemon=True)

    def start(self) -> None:
        """Take the helper's sets from now on."""
        self._thread.start()

    def _read(self) -> None:
        from . import runtime

        runtime.keep_off_the_loop()
        while True:
            try:
                _, ask_id, name, parameters, judged = pickle.loads(self._connection.recv_bytes())
            except (EOFError, OSError):
                break
            try:
                reason = self._nodes[name].take_judged(parameters, judged)
            except Exception as error:  # a failed hand-over must still be answered, and the next set taken
                reason = f"the node could not take the change ({type(error).__name__}: {error}): nothing changed"
            with self._lock:
                if self._closing:
                    return
                self._connection.send_bytes(pickle.dumps(("answer", ask_id, reason)))
        with self._lock:
            if self._closing:
                return
        for node in self._nodes.values():
            node.serve_parameters_here(f"its parameter host (pid {self._process.pid}) ended "
                                       f"(exit status {self._process.wait()})")

    def close(self) -> None:
        """End the helper (at once: it holds nothing to save)."""
        with self._lock:
            self._closing = True
        self._connection.close()
        self._process.kill()
        self._process.wait()


_hosting = False


def host_this_process() -> None:
    """The loop nodes made in this process from now on leave their parameter services to a parameter
    host (RigNode.hostable says which do), which :func:`host` starts once they are made."""
    global _hosting
    _hosting = True


def hosting() -> bool:
    return _hosting


def host(nodes: Sequence) -> ParameterHost | None:
    """A started ParameterHost for those of ``nodes`` that left it their parameter services; if it
    cannot start, they serve their parameters themselves (a warning each)."""
    hosted = [node for node in nodes if node.parameters_hosted]
    if not hosted:
        return None
    try:
        helper = ParameterHost(hosted, [node.parameter_spec() for node in hosted])
    except (OSError, TimeoutError, RuntimeError, *UNSENDABLE) as error:
        for node in hosted:
            node.serve_parameters_here(f"its parameter host could not start ({error})")
        return None
    helper.start()
    return helper


if __name__ == "__main__":
    serve(int(sys.argv[1]))
