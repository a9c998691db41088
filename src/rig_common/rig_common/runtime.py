"""How rig nodes run: the executor, spinning until a condition, and the process's scheduling
(rig_common.executable holds a node executable's `main`)."""
from __future__ import annotations

import gc
import os
import sys
import threading
import time
from typing import Callable, Iterable

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor

from .dds import configure as configure_dds  # noqa: F401 (every rig process calls it before rclpy.init)

SPIN_PERIOD_S = 0.1
"""spin_once timeout: how often a spinning process checks whether it should stop."""
ACK_TIMEOUT_S = 5.0
"""How long the writers of a finished run (a node process's, a one-process graph's, a bag player's
at its end) wait for their reliable readers to acknowledge the last messages (wait_for_readers);
the wait ends as soon as they have. A message lost in transport is repaired at its writer's next
heartbeat (every 0.1 s in the rig's profile, rig_common.dds.PROFILES; Fast DDS's default 3 s where a user's own
profile leaves it), so the bound covers one round: with 1 s, a by-hand plant beside two CPU hogs
left before the recorder had its last 244 samples (with the 3-s default)."""


ACK_POLL_S = 0.05
"""[s] Longest single wait of wait_for_readers: rclpy holds the GIL while it waits, so the other
threads of the process run between two (a 5-s wait held them all, seen in a test)."""


def wait_for_readers(publishers: Iterable, timeout_s: float = ACK_TIMEOUT_S) -> bool:
    """Wait until every reliable reader of ``publishers`` has acknowledged their messages, at most
    ``timeout_s`` in all; whether they all did. A writer destroyed before that takes with it what
    its readers have not received (a reader held up, or a message lost in transport and not yet
    repaired): call this before the nodes of a finished run go."""
    deadline = time.monotonic() + timeout_s
    waiting = list(publishers)
    while waiting:
        poll_s = min(ACK_POLL_S, max(0.0, deadline - time.monotonic()))
        waiting = [p for p in waiting if not p.wait_for_all_acked(Duration(nanoseconds=round(poll_s * 1e9)))]
        if poll_s < ACK_POLL_S:
            break
    return not waiting


EXECUTORS = ("events", "single")
EXECUTOR_ENV = "RIG_EXECUTOR"


def make_executor():
    """rclpy.experimental.EventsExecutor by default, driven by spin_once or
    spin_until_future_complete: measured fastest here (docs/performance.md, "Executors"); its blocking
    spin() busy-loops and misses other processes' messages in this rclpy build.
    RIG_EXECUTOR=single selects the SingleThreadedExecutor, for comparison."""
    choice = os.environ.get(EXECUTOR_ENV, "events")
    if choice not in EXECUTORS:
        raise ValueError(f"{EXECUTOR_ENV} must be one of {EXECUTORS}, got {choice!r}")
    return EventsExecutor() if choice == "events" else SingleThreadedExecutor()


def steady_clock() -> Clock:
    """A clock for wall-time watchdogs and resends, unaffected by /clock and system time steps."""
    return Clock(clock_type=ClockType.STEADY_TIME)


ASYNC_WRITER_THREAD = "dds.asyn"
"""Name prefix of Fast DDS's asynchronous writer thread (one per participant)."""


SWITCH_INTERVAL_S = 0.0002
"""[s] The interpreter's switch interval in a process that runs loop nodes (Python's default is
5 ms): how long the loop's thread can wait for the interpreter's lock while its side thread
(rig_common.side) computes, a redesign say. Measured: docs/performance.md, "Parameter changes"."""
_OFF_LOOP: set[int] = set()
"""Native ids of this process's threads that run on any CPU below the loop's priority (side threads)."""
SIDE_PRIORITY_BELOW = 1
"""A real-time process's side threads run at SCHED_FIFO this far below its loop's priority. At
normal scheduling, a side thread that held the interpreter's lock when another process took its
CPU kept the loop's thread waiting for that lock until the scheduler came back to it: the loop
slept through ticks while nothing of its own process ran (docs/performance.md, "Missed ticks")."""
_side_priority = 0
"""SCHED_FIFO priority of this process's side threads (0: normal scheduling, the process is not real-time)."""


def keep_off_the_loop() -> None:
    """The calling thread runs on any CPU, below the loop's real-time priority (normal scheduling
    in a process that is not real-time), now and when the process is scheduled later
    (:func:`schedule_process`): it would otherwise inherit the loop's priority and CPU from the
    thread that started it."""
    _OFF_LOOP.add(threading.get_native_id())
    _schedule_off_the_loop(0)


def _schedule_off_the_loop(tid: int) -> None:
    try:
        if _side_priority:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(_side_priority))
        else:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        os.sched_setaffinity(tid, range(os.cpu_count() or 1))
    except (OSError, AttributeError):  # not Linux, refused, or the thread has ended: it keeps what it has
        pass


_pools = None


def loop_process(blas_threads: int) -> None:
    """This process runs loop nodes: its numerical libraries' thread pools (BLAS, OpenMP) get
    ``blas_threads`` threads, and the interpreter the switch interval SWITCH_INTERVAL_S.

    A pool of OpenBLAS spins its threads while it waits for them; in a process whose threads are
    all pinned to one CPU at SCHED_FIFO, the caller that spins never lets the thread it waits for
    run, so the first matrix function (scipy's expm in a controller's redesign) spun for good, the
    loop frozen (docs/performance.md, "Thread pools")."""
    global _pools
    import threadpoolctl  # after numpy: it limits the libraries loaded so far and later ones alike

    _pools = threadpoolctl.threadpool_limits(limits=blas_threads)
    sys.setswitchinterval(SWITCH_INTERVAL_S)


def use_realtime_priority(priority: int, name: str, writer_priority: int = 0) -> bool:
    """SCHED_FIFO at ``priority`` for every thread of this process (the executor's and the DDS
    middleware's receive and event threads) except Fast DDS's asynchronous writer thread, which
    gets ``writer_priority`` (0: normal scheduling), and its side threads, SIDE_PRIORITY_BELOW
    below ``priority`` (:func:`keep_off_the_loop`); when the OS refuses, one line on stderr and
    normal scheduling.

    The writer thread never runs at the loop's priority because its send loop retries a writer's
    lock without blocking (ros2/rmw_fastrtps#666): at the priority of the lock's holder it can
    spin on a CPU that the holder then never gets. Seen here as two such threads taking both
    cores for good beside a loaded machine, the loop's threads starved. Below the holders' priority
    they preempt it."""
    global _side_priority
    try:
        for tid in _loop_threads():
            if not _thread_name(tid).startswith(ASYNC_WRITER_THREAD):
                os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(priority))
            elif writer_priority:
                os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(writer_priority))
    except (OSError, AttributeError) as error:
        _refused(name, f"real-time priority {priority}", error, "running with normal scheduling")
        return False
    _side_priority = max(1, priority - SIDE_PRIORITY_BELOW)
    _reschedule_side_threads()
    return True


def _reschedule_side_threads() -> None:
    for tid in _OFF_LOOP & {int(t) for t in os.listdir("/proc/self/task")}:
        _schedule_off_the_loop(tid)


def _refused(name: str, lever: str, error: BaseException, instead: str) -> None:
    reason = getattr(error, "strerror", None) or error
    print(f"{name}: warning: {lever} refused ({reason}); {instead}", file=sys.stderr)


def cpu_set(text: str) -> set[int] | None:
    """The CPUs of a list such as ``1``, ``0,1`` or ``0-1`` (empty: None, any CPU); ValueError
    for anything else."""
    if not text.strip():
        return None
    cpus: set[int] = set()
    for part in text.split(","):
        low, _, high = part.strip().partition("-")
        if not (low.isdigit() and (not high or high.isdigit())):
            raise ValueError(f"cpus must list CPUs such as 1, 0,1 or 0-1, got {text!r}")
        cpus.update(range(int(low), int(high or low) + 1))
    return cpus


MCL_CURRENT, MCL_FUTURE = 1, 2
"""mlockall(2) flags (Linux)."""


def schedule_process(name: str, priority: int, writer_priority: int = 0, cpus: set[int] | None = None,
                     lock_memory: bool = False) -> None:
    """This process's scheduling: its CPUs (every thread's affinity), its memory locked in RAM,
    then its real-time priority (:func:`use_realtime_priority`). A lever the OS refuses is one
    line on stderr, and the process runs on without it."""
    if cpus is not None:
        try:
            for tid in _loop_threads():
                os.sched_setaffinity(int(tid), cpus)
        except OSError as error:
            _refused(name, f"CPUs {sorted(cpus)}", error, "running on any CPU")
    if lock_memory:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
            _refused(name, "mlockall", OSError(ctypes.get_errno(), os.strerror(ctypes.get_errno())),
                     "memory not locked")
    if priority:
        use_realtime_priority(priority, name, writer_priority)


def leave_loop_scheduling(cpus: set[int]) -> None:
    """Undo :func:`schedule_process` in a process that goes on after its loop has run (`rig`, whose
    nodes ran in its own executor): every thread back to normal scheduling on ``cpus``, its side
    threads on any CPU."""
    global _side_priority
    for tid in _loop_threads():
        try:
            os.sched_setscheduler(int(tid), os.SCHED_OTHER, os.sched_param(0))
            os.sched_setaffinity(int(tid), cpus)
        except OSError:  # the thread has ended, or the OS refuses: nothing to undo
            pass
    _side_priority = 0
    _reschedule_side_threads()


def _loop_threads() -> list[str]:
    """This process's threads but those kept off the loop (:func:`keep_off_the_loop`)."""
    return [tid for tid in os.listdir("/proc/self/task") if int(tid) not in _OFF_LOOP]


def _thread_name(tid: str) -> str:
    try:
        with open(f"/proc/self/task/{tid}/comm", encoding="utf-8") as comm:
            return comm.read().strip()
    except OSError:  # the thread has ended
        return ""


def freeze_start_up_objects() -> None:
    """Keep the cyclic GC's full collections out of the 1-kHz loop: collect once, then move every
    object made during start-up (modules, nodes, parameters) to the permanent generation, so that
    later collections never scan them. A full collection of a process with rclpy, numpy and scipy
    loaded takes ~12 ms here, of the rig process with its observers 64 ms; after this, ~0."""
    gc.collect()
    gc.freeze()


def spin_until(executor, done: Callable[[], bool], timeout_s: float | None = None) -> bool:
    """Spin until ``done()`` (True) or ``timeout_s`` of wall time (False), or shutdown."""
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    while rclpy.ok() and not done():
        if deadline is not None and time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=SPIN_PERIOD_S)
    return done()
