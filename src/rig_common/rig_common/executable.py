"""The `main` of a node executable, and of several nodes in one process (rig_container): read the
ROS arguments and params files, build the nodes, spin them until their run ends, clean up."""
from __future__ import annotations

import re
import signal
import sys
from typing import Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.task import Future

from . import memtrace, node_help, parameter_host, params_file
from .node import RigNode, settle_process
from .parameters import ParameterError
from .runtime import SPIN_PERIOD_S, configure_dds, make_executor, wait_for_readers


def _refuse(name: str, error: object) -> int:
    """A usage error of node executable ``name``: one line, status 2."""
    print(f"{name}: error: {error}", file=sys.stderr)
    return 2


def main(name: str, factory: type[RigNode], args: list[str] | None = None) -> int:
    """Entry point of one node executable (``factory``: its node class): :func:`run_nodes` with
    that one node."""
    return run_nodes(name, (factory,), args)


def run_nodes(name: str, factories: Sequence[type[RigNode]], args: list[str] | None = None) -> int:
    """Run the nodes of ``factories`` as one process (``name``: its executable), each node with its
    own parameters and topics, all in one executor: start, spin until finished or Ctrl-C/SIGTERM,
    clean up. The run ends with the first node's run to end (the plant's, after max_steps; one
    that failed), as it does in one process: the others then finish too. ``-h``/``--help`` prints
    the nodes' parameters and exits 0 without starting ROS.

    A parameter a node cannot start with, a params file that cannot be read, ROS arguments rcl
    refuses, nodes of one process asking for different scheduling (node.settle_process), and with
    ``strict`` what a params file or a ``-p`` gives that a node does not take (params_file.report; a
    warning each without it) print one line and exit with status 2; a node that finishes with an error
    (node.exit_code() != 0) makes the process exit with that status.

    Ctrl-C and SIGTERM stop it through rclpy's signal handler (context shutdown), never as a
    KeyboardInterrupt: that could fire in the middle of a callback (a recorder between writing a
    message and counting it) and leave the node's state half-updated. One that comes while the
    process starts, before rclpy has its handlers, stops it as soon as its nodes are made, with
    their summary (before its arguments are read, Python's own KeyboardInterrupt still ends it)."""
    argv = sys.argv if args is None else args
    user_arguments, paths = params_file.split_arguments(argv[1:])
    if node_help.wants_help(user_arguments):
        print("\n".join(node_help.help_text(name, factory) for factory in factories), end="")
        return 0
    try:
        files = {path: params_file.load(path) for path in paths}
    except params_file.ParamsFileError as error:
        return _refuse(name, error)
    stopping: list[int] = []  # Ctrl-C or SIGTERM, from now on: rclpy.init's handlers chain to these
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda number, frame: stopping.append(number))
    configure_dds(late_joiner=all(factory.JOINS_LATE for factory in factories))  # a loop node keeps shared memory
    memtrace.start(name)
    try:
        rclpy.init(args=argv)
    except rclpy_implementation.RCLError as error:  # rcl has logged its own line before
        return _refuse(name, re.sub(r", at [^,]+:[0-9]+", "", str(error)))
    nodes: list[RigNode] = []
    host = None
    parameter_host.host_this_process()
    try:
        try:
            for factory in factories:
                nodes.append(factory())
            params_file.report(nodes, files, argv)
            settle = settle_process(nodes)
            host = parameter_host.host(nodes)
        except (ParameterError, params_file.ParamsFileError) as error:
            return _refuse(name, error)
        except Exception:
            if rclpy.ok():
                raise
            return 0  # stopped while the nodes were being made: the context is gone, as on Ctrl-C
        for node in nodes:
            node.announce_start()
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        settle()
        if not stopping:  # a signal while starting: stop now, with the summary
            _spin(executor, nodes)
        for node in nodes:
            node.stopped()  # its summary, when Ctrl-C or SIGTERM ended it (finish() gave it otherwise)
        code = max(node.exit_code() for node in nodes)
        if rclpy.ok():  # finished on its own: let reliable readers take the last messages first
            wait_for_readers(p for node in nodes for p in node.publishers)
        for node in nodes:
            executor.remove_node(node)
        memtrace.finish()
        return code
    finally:
        if host is not None:
            host.close()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


def _spin(executor, nodes: Sequence[RigNode]) -> None:
    """Spin until one node's run is over (then every node's is), rclpy shuts down, or Ctrl-C."""
    first_done = Future()
    for node in nodes:
        node.done.add_done_callback(lambda _: first_done.done() or first_done.set_result(True))
    try:
        while rclpy.ok() and not first_done.done():
            executor.spin_until_future_complete(first_done, timeout_sec=SPIN_PERIOD_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        return
    except Exception as error:
        if rclpy.ok():
            raise
        # Ctrl-C or SIGTERM shut the context down while a callback was calling into rcl (a
        # recorder creating a parameter client failed on the invalid context): that is the
        # shutdown itself, not an error of the node
        nodes[0].get_logger().debug(f"stopped during a callback: {error}")
        return
    if first_done.done():  # else Ctrl-C or SIGTERM shut rclpy down between two spins: stopped(), not finish()
        for node in nodes:
            node.finish()
