"""The side thread: what a rig process does away from its loop's thread.

ros2_control runs its update loop on a real-time thread and the rest (services, parameter
changes, diagnostics) on a normal one, handing a new command to the loop through a realtime
buffer. A rig process does the same: its nodes' services (parameters, type description), their
/diagnostics statuses and what they hand over to be done later (:meth:`SideThread.call_soon`,
e.g. a log line) run on one thread of the process at normal scheduling, on any CPU, with its
own rclpy executor; the loop's executor never sees them. A parameter change prepared there is
taken by the loop at a sample boundary (rig_common.parameters.Handover).

The loop's thread and this one share the interpreter's lock: the process's switch interval
(runtime.SWITCH_INTERVAL_S) bounds how long the loop waits for it while this thread computes.
"""
from __future__ import annotations

import atexit
import queue
import threading
from typing import Any, Callable

import rclpy.logging
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.guard_condition import GuardCondition

from . import runtime

_LOGGER = rclpy.logging.get_logger("rig_side_thread")
THREAD_NAME = "rig side"
JOIN_TIMEOUT_S = 2.0
"""[s] How long a process waits for its side thread to end once its last node has gone."""


class _Entities:
    """What the side thread's executor serves of one node (or of its own): the executor reads
    these lists as it reads a node's (rclpy.executors.Executor._wait_for_ready_callbacks)."""

    def __init__(self, context: Context, services: list = (), timers: list = (), guards: list = ()) -> None:
        self.services, self.timers, self.guards = list(services), list(timers), list(guards)
        self.subscriptions: list = []
        self.clients: list = []
        self.waitables: list = []
        self.executor = None
        self.context = context


class SideThread:
    """The side thread of one rclpy context (one per process in practice)."""

    def __init__(self, context: Context) -> None:
        self._context = context
        self._handle = context.handle
        """The context's life it serves: a context shut down and initialized again is a new one."""
        self._executor = SingleThreadedExecutor(context=context)
        self._entities: dict[int, _Entities] = {}
        self._calls: queue.SimpleQueue[Callable[[], Any]] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._stop = False
        # what call_soon hands over runs as this guard's callback: an executor woken by its own
        # guard (Executor.wake) waits again until its timeout instead of returning
        group = MutuallyExclusiveCallbackGroup()
        self._wakeup = GuardCondition(self._drain, group, context)
        group.add_entity(self._wakeup)
        self._executor.add_node(_Entities(context, guards=[self._wakeup]))
        self.thread = threading.Thread(target=self._run, name=THREAD_NAME, daemon=True)
        self.thread.start()

    def adopt(self, node, services: list, timers: list) -> None:
        """Serve these services and timers of ``node`` here: they leave the node's own lists, so
        that the loop's executor never waits on them."""
        group = MutuallyExclusiveCallbackGroup()
        for entity in (*services, *timers):
            (node._services if entity in services else node._timers).remove(entity)
            entity.callback_group = group
            group.add_entity(entity)
        with self._lock:
            entities = self._entities.get(id(node))
            if entities is not None:
                entities.services += services
                entities.timers += timers
                return
            entities = self._entities[id(node)] = _Entities(node.context, services, timers)
        self._executor.add_node(entities)

    def release(self, node) -> bool:
        """Give ``node``'s entities back to it (before it is destroyed, which destroys them), after
        what was handed over to be done soon; whether the thread still serves other nodes."""
        self._drain()
        with self._lock:
            entities = self._entities.pop(id(node), None)
            others = bool(self._entities)
        if entities is not None:
            self._executor.remove_node(entities)
            node._services.extend(entities.services)
            node._timers.extend(entities.timers)
        return others

    def call_soon(self, call: Callable[[], Any]) -> None:
        """Run ``call`` on the side thread soon (a few microseconds of the caller's)."""
        self._calls.put(call)
        self._wakeup.trigger()

    def serves(self, context: Context) -> bool:
        """Whether this thread is ``context``'s in the context's present life."""
        return context.handle is self._handle and context.ok() and self.thread.is_alive()

    def _drain(self) -> None:
        while True:
            try:
                call = self._calls.get_nowait()
            except queue.Empty:
                return
            try:
                call()
            except Exception as error:  # one failed call must not keep the others from running
                _LOGGER.error(f"{type(error).__name__}: {error}", throttle_duration_sec=1.0)

    def stop(self) -> None:
        self._stop = True
        try:
            self._wakeup.trigger()
        except Exception:  # the context is gone already: the thread's wait ends with it
            pass
        if threading.current_thread() is not self.thread:
            self.thread.join(JOIN_TIMEOUT_S)

    def _run(self) -> None:
        runtime.keep_off_the_loop()
        while not self._stop and self.serves(self._context):
            try:
                self._executor.spin_once(timeout_sec=runtime.SPIN_PERIOD_S)
            except ExternalShutdownException:
                break
            except Exception as error:  # a failed status or service call must not end the others
                if not self.serves(self._context):
                    break
                _LOGGER.error(f"{type(error).__name__}: {error}", throttle_duration_sec=1.0)
        self._executor.shutdown(timeout_sec=0)


_THREADS: dict[int, SideThread] = {}
_THREADS_LOCK = threading.Lock()


def side_thread(context: Context) -> SideThread:
    """The side thread of ``context``, started on first use; it ends with the context's shutdown
    or the interpreter's exit at the latest (a thread still inside rcl then aborts the process:
    "terminate called without an active exception"), e.g. after a node refused to start."""
    with _THREADS_LOCK:
        side = _THREADS.get(id(context))
        if side is None or not side.serves(context):
            side = _THREADS[id(context)] = SideThread(context)
            context.on_shutdown(side.stop)
        return side


@atexit.register
def _stop_all() -> None:
    with _THREADS_LOCK:
        sides = list(_THREADS.values())
        _THREADS.clear()
    for side in sides:
        side.stop()


def leave(node) -> None:
    """``node`` is about to be destroyed: its entities go back to it, and the side thread of its
    context ends once no node is left to it."""
    with _THREADS_LOCK:
        side = _THREADS.get(id(node.context))
        if side is None or side.release(node):
            return
        del _THREADS[id(node.context)]
    side.stop()


def on_side_thread() -> bool:
    """Whether the calling thread is a side thread."""
    return threading.current_thread().name == THREAD_NAME
