"""What every rig node shares: its parameters from the core dataclasses, the lockstep/realtime
mode, its health and /diagnostics, counts, refusing bad input, and how it finishes.

A node lists its parameter dataclasses in ``PARAMETERS`` (``rig config`` writes its
config/*.yaml from the same list), picks its callbacks for the mode once, in its constructor,
and forwards each message to a plain logic class or a core step function (the shape of
ros2/demos pendulum_control).
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from functools import partial
from typing import Any, Callable, ClassVar, Sequence, TypeVar

import rclpy.logging
from rclpy.node import Node
from rclpy.parameter_service import ParameterService
from rclpy.task import Future

from . import handoff, messages, parameter_host, runtime, side, topics, unlocked
from .diagnostics import Diagnostics, Status
from .health import OK, Health, HealthThresholds
from .parameter_changes import HANDOVER_TIMEOUT_S, ParameterChanges, ScheduledSets
from .parameters import DataclassParameters, ParameterError, accept_numbers_for_doubles
from .params_file import ParamsFileOptions
from .peers import PUBLISHER, SUBSCRIBER, PeerWatch, StartupOptions
from .schema import param, parameter_set

T = TypeVar("T")
MODES = ("lockstep", "realtime")


@dataclass(frozen=True)
@parameter_set
class ModeOptions:
    """How the loop's nodes keep time (docs/architecture.md, "Two modes")."""

    mode: str = param("realtime", "lockstep (simulated time, /clock from pendulum_node) or realtime (wall clock)",
                      choices=MODES, read_only=True)

    @property
    def lockstep(self) -> bool:
        return self.mode == "lockstep"


@dataclass(frozen=True)
@parameter_set
class SchedulingOptions:
    """How a node process is scheduled (rig_common.executable.run_nodes: a node executable, or a
    container of several nodes, which must agree; nodes composed into another process, such as
    `rig`'s, leave that process as it is). rt_priority 0 keeps normal scheduling: a real-time
    priority is for the loop's nodes, as ros2_control's controller manager runs its loop at
    SCHED_FIFO 50, and, below theirs, for the observers of a realtime run (the recorder), so that
    normal work cannot starve them while they hold reliable subscriptions on the loop. gc_freeze:
    after start-up, collect once and freeze the objects made so far out of the cyclic GC (a full
    collection costs ~12 ms in a node process here). The other levers default to off, each
    measured (docs/performance.md, "Real time"): lock_memory (mlockall), cpus (affinity), writer_priority
    (Fast DDS's asynchronous writer thread, which sends the repairs a reliable reader asks for).
    blas_threads: the numerical libraries' pools, decided on purpose in every process that runs
    loop nodes (runtime.loop_process)."""

    rt_priority: int = param(0, "SCHED_FIFO priority of the process (0: normal scheduling)", ge=0, le=99,
                             read_only=True)
    gc_freeze: bool = param(True, "freeze the start-up objects out of the cyclic GC", read_only=True)
    lock_memory: bool = param(False, "lock the process's memory in RAM (mlockall: no page fault in the loop)",
                              read_only=True)
    cpus: str = param("", "CPUs the process may run on, e.g. 1 or 0-1 (empty: any)", read_only=True)
    writer_priority: int = param(0, "SCHED_FIFO priority of Fast DDS's asynchronous writer thread, below "
                                 "rt_priority (0: normal scheduling)", ge=0, le=99, read_only=True)
    blas_threads: int = param(1, "threads of the process's numerical thread pools (BLAS, OpenMP): 1 keeps a "
                              "redesign on the thread that asks for it (docs/performance.md, \"Thread pools\")",
                              ge=1, le=256, read_only=True)
    parameter_host: bool = param(True, "realtime: a helper process serves the parameter services of the "
                                 "process's loop nodes, so that a get or a set costs the loop's interpreter "
                                 "nothing but an accepted change (rig_common.parameter_host)", read_only=True)

    def __post_init__(self) -> None:
        runtime.cpu_set(self.cpus)  # refuses what is not a CPU list
        if self.writer_priority and self.writer_priority >= self.rt_priority:
            raise ValueError(f"writer_priority must be below rt_priority (its send loop spins on a lock at "
                             f"that priority: docs/performance.md, \"Real time\"), got {self.writer_priority} and "
                             f"{self.rt_priority}")


def settle_process(nodes: Sequence["RigNode"]) -> Callable[[], None]:
    """These nodes run as a process of their own: what gives the process their scheduling options,
    to call once every thread of it is up (the executor's too). ParameterError naming the two
    nodes when they do not agree: one process has one scheduling."""
    options = [node.params(SchedulingOptions) for node in nodes]
    for node, other in zip(nodes[1:], options[1:], strict=True):
        if other != options[0]:
            raise ParameterError(f"the nodes of one process share its scheduling: {nodes[0].get_name()} has "
                                 f"{options[0]}, {node.get_name()} {other}")
    scheduling, name = options[0], nodes[0].get_name()

    def settle() -> None:
        runtime.loop_process(scheduling.blas_threads)
        runtime.schedule_process(name, scheduling.rt_priority, scheduling.writer_priority,
                                 runtime.cpu_set(scheduling.cpus), scheduling.lock_memory)
        if scheduling.gc_freeze:
            runtime.freeze_start_up_objects()
    return settle


@dataclass(frozen=True)
class Group:
    """One parameter dataclass of a node, declared under ``prefix``."""

    cls: type
    prefix: str = ""


class RigNode(ParameterChanges, handoff.ScopedTimers, Node):
    """Base of every rig node. Subclasses set ``PARAMETERS`` (their parameter dataclasses; the
    scheduling options and the ``diagnostics.*`` thresholds are added here) and ``DIAGNOSTIC`` (status name suffix and
    hardware id), and may override :meth:`sample_period_s`, :meth:`prepare_parameters`,
    :meth:`parameters_changed` and :meth:`status`."""

    PARAMETERS: ClassVar[tuple[Group, ...]] = ()
    DIAGNOSTIC: ClassVar[tuple[str, str]] = ("node", "rig")
    JOINS_LATE: ClassVar[bool] = False
    """Whether the node may join a graph whose loop runs (a viewer's bridge): its process then
    reaches a graph on this host by UDP (rig_common.dds.configure's ``late_joiner``) when every
    node of the process joins late (a loop node's process keeps shared memory)."""

    @classmethod
    def parameter_groups(cls) -> tuple[Group, ...]:
        loop = ((Group(StartupOptions), Group(ScheduledSets)) if any(g.cls is ModeOptions for g in cls.PARAMETERS)
                else ())
        return (*cls.PARAMETERS, *loop, Group(SchedulingOptions), Group(ParamsFileOptions),
                Group(HealthThresholds, "diagnostics."))

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, start_parameter_services=False, **kwargs)
        self.counts: dict[str, int] = {"malformed": 0}
        """What the node handled, by kind (``malformed``: messages refused as unreadable)."""
        self.done = Future()
        """Completes when the node's run is over (True) or has failed (False)."""
        self.error: str | None = None
        accept_numbers_for_doubles(self)
        self._groups: dict[type, DataclassParameters] = {}
        for group in self.parameter_groups():
            group = self.hosted_group(group)
            self._groups[group.cls] = DataclassParameters(self, group.cls(), group.prefix,
                                                          prepare=self.prepare_parameters)
        self._log_due: dict[tuple, int] = {}
        """Per calling line of log_soon, when it may log again [monotonic ns]."""
        self.watch_parameter_sets()
        self.lockstep: bool = ModeOptions in self._groups and self.params(ModeOptions).lockstep
        """The loop's nodes in lockstep (their mode is read-only: decided once)."""
        self.health = Health(round(self.sample_period_s() * 1e9), self.params(HealthThresholds),
                             realtime=ModeOptions in self._groups and not self.lockstep)
        """Deadlines are judged for the loop's nodes in realtime only."""
        self.peers = PeerWatch(self, self.finish) if StartupOptions in self._groups else None
        """The loop's nodes: what they need to close their loop, and mixed modes (rig_common.peers)."""
        self._outputs: list[tuple[messages.JointStateWriter, int]] = []
        """The loop topics the node writes, each with the readers it waits for (:meth:`outputs_ready`)."""
        self._outputs_ready = False
        role, hardware_id = self.DIAGNOSTIC
        self.diagnostics = Diagnostics(self, f"{name}: {role}", hardware_id, self.health, self._status)
        self.parameters_hosted = parameter_host.hosting() and self.hostable()
        if not self.parameters_hosted:
            ParameterService(self)
        self.side = side.side_thread(self.context)
        """Where the node's services and status run, away from its loop (rig_common.side)."""
        self.side.adopt(self, list(self.services), [self.diagnostics.timer])
        self.take_sets_between_callbacks()

    # -- parameters
    def parameter_preparer(self) -> Callable[[Any], object] | None:
        """What :meth:`prepare_parameters` does, as a function that can be pickled (a parameter host
        builds with it), or None when the node prepares nothing."""
        return None

    def hostable(self) -> bool:
        """Whether a parameter host may serve this node's parameters: a realtime loop node with
        ``parameter_host`` on, and its preparer if it prepares anything."""
        prepares = type(self).prepare_parameters is not ParameterChanges.prepare_parameters
        return self.health.realtime and self.params(SchedulingOptions).parameter_host and not (
            prepares and self.parameter_preparer() is None)

    def parameter_spec(self) -> parameter_host.NodeSpec:
        """What a parameter host needs to serve this (hostable) node's parameters."""
        return parameter_host.NodeSpec(self.get_name(), self.get_namespace(), list(self._parameters.values()),
                                       [(type(g.value), g.prefix) for g in self._groups.values()],
                                       self.parameter_preparer(), HANDOVER_TIMEOUT_S)

    def serve_parameters_here(self, why: str) -> None:
        """The node's parameter host could not start or is gone (``why``): the node serves its
        parameters itself from now on."""
        self.get_logger().warning(f"serving its parameters itself: {why}")
        self.parameters_hosted = False
        ParameterService(self)
        self.side.adopt(self, [s for s in self.services if s.srv_name.rpartition("/")[2] in parameter_host.SERVICES],
                        [])

    def hosted_group(self, group: Group) -> Group:
        """The group this node declares for one of ``parameter_groups()``, in their order, once the
        groups before it are declared: the same (a node hosting a controller picks its controller's
        parameters by a parameter declared before them: rig_controllers.controller_node)."""
        return group

    def params(self, cls: type[T]) -> T:
        """The current value of one of the node's parameter dataclasses."""
        return self._groups[cls].value

    def sample_period_s(self) -> float:
        """The nominal interval between the node's samples [s] (the loop's 1 kHz)."""
        return 0.001

    def announce_start(self) -> None:
        """One INFO line once the node is set up. It also pays, before the loop, what a process's
        first log line costs (~10 ms here), which a first "loop closed" line would otherwise take
        out of the loop (in one process, enough for the amplifier's watchdog to trip), and what
        its first /diagnostics status costs (numpy's first percentile, ~25 ms here)."""
        self.diagnostics.status()
        self.get_logger().info("started" + (f" in {self.params(ModeOptions).mode}" if ModeOptions in self._groups
                                            else ""))

    # -- input and output
    def log_soon(self, level: str, text: str, throttle_s: float = 0.0) -> None:
        """A log line written (and sent to /rosout) by the side thread, the interpreter's lock
        released meanwhile (rig_common.unlocked): the loop's thread pays a queue's hand-over for it,
        not the line (an rclpy line costs 0.1-30 ms here, its lock held through it). With
        ``throttle_s``: at most one line per that many seconds from the calling line of code."""
        caller = sys._getframe(1)
        if throttle_s:
            site, now = (caller.f_code, caller.f_lineno), time.monotonic_ns()
            if now < self._log_due.get(site, 0):
                return
            self._log_due[site] = now + round(throttle_s * 1e9)
        self.side.call_soon(partial(unlocked.log, self.get_logger().name, level, text, unlocked.where(caller)))

    def reject(self, reason: str) -> None:
        """A message that cannot be read: counted, reported, logged (throttled), and dropped."""
        self.counts["malformed"] += 1
        self.health.note_rejected()
        self.log_soon("warning", f"rejected a message on {reason}", throttle_s=1.0)

    def subscribe(self, topic: topics.Topic, callback):
        """Read one of the loop's topics: every sample in lockstep, the newest only in realtime
        (topics.NEWEST_QOS); a malformed message is refused (:meth:`reject`), and so is one stamped
        in the other mode (rig_common.peers); the loop needs a publisher of ``topic``."""
        qos = topic.qos if self.lockstep else topics.NEWEST_QOS
        if self.peers is None:
            return messages.subscribe(self, topic, callback, self.reject, qos)
        self.peers.expect(topic, PUBLISHER)
        return messages.subscribe(self, topic, callback, self.reject, qos, self.lockstep, self.peers.mixed_stamp)

    def note_handled(self) -> None:
        """A sample handled now: an input that came and a sample for the period statistics."""
        now = time.monotonic_ns()
        self.health.note_input(now)
        self.health.note_sample(now)

    def writer(self, topic: topics.Topic, observed_only: bool = False) -> messages.JointStateWriter:
        """A writer of one of the loop's topics, which waits for its readers (:meth:`outputs_ready`);
        ``observed_only``: a topic no loop node reads (one reader fewer), else the loop needs one."""
        writer = messages.JointStateWriter(self, topic)
        wanted = self.params(StartupOptions).start_subscribers - observed_only
        self._outputs.append((writer, max(wanted, 0)))
        if not observed_only:
            self.peers.expect(topic, SUBSCRIBER)
        return writer

    def published(self) -> dict[str, int]:
        """Messages published so far, by loop topic this node writes."""
        return {writer.topic: writer.count for writer, _ in self._outputs}

    def outputs_ready(self) -> bool:
        """Every loop topic the node writes has its start_subscribers readers (once they have, for
        the rest of the run: a reader leaving later does not stop the loop). Until then the node
        publishes nothing there, and answers nothing: a sample it drops the plant resends in
        lockstep, and in realtime it comes before the loop has closed."""
        if not self._outputs_ready:
            self._outputs_ready = all(writer.subscribers() >= wanted for writer, wanted in self._outputs) \
                and not self.start_readers_missing()
        return self._outputs_ready

    def outputs_unmatched(self) -> list[str]:
        """Each loop topic the node writes whose writer has matched fewer readers than it waits for
        (start_subscribers), and why, e.g. "/motor/command: 0 of 1 readers matched (the graph lists
        1: not matched by the middleware yet)": the graph lists a reader before the middleware's
        discovery has matched it to this writer."""
        unmatched = []
        for writer, wanted in self._outputs:
            if (matched := writer.subscribers()) < wanted:
                resolved = self.resolve_topic_name(writer.topic)
                listed = self.count_subscribers(resolved)
                why = f"the graph lists {listed}: not matched by the middleware yet" if listed >= wanted \
                    else "start_subscribers"
                unmatched.append(f"{resolved}: {matched} of {wanted} readers matched ({why})")
        return unmatched

    def start_readers_missing(self) -> list[str]:
        """Each loop topic the node writes that a named start reader (StartupOptions.start_readers)
        does not read yet, or whose readers in the graph the writer has not all matched yet, e.g.
        "recorder_node on /encoders"."""
        names = self.params(StartupOptions).start_reader_names
        missing = []
        for writer, _ in self._outputs if names else ():
            resolved = self.resolve_topic_name(writer.topic)
            readers = self.get_subscriptions_info_by_topic(resolved)
            present = {info.node_name for info in readers}
            missing += [f"{name} on {resolved}" for name in names
                        if name not in present or writer.subscribers() < len(readers)]
        return missing

    def loop_closed(self, what: str) -> None:
        """The node's loop closed: ``what`` happened first (one INFO line)."""
        self.peers.close(what)

    # -- the end of a run
    def summary(self) -> str:
        """The run in one line: samples, deadline misses, rejected inputs and the node's own counts."""
        health = self.health.counts
        own = ", ".join(f"{k} {v}" for k, v in self.counts.items() if k not in ("samples", "rejected", "malformed"))
        return (f"samples {health['samples']}, deadline misses {health['deadline_misses']}, rejected inputs "
                f"{health['rejected']} (malformed {self.counts['malformed']})" + (f", {own}" if own else ""))

    def finish(self, error: str | None = None) -> None:
        """End the run: complete ``done`` (False with ``error``, logged after the summary); in
        realtime, a last status with the summary's counts."""
        if self.done.done():
            return
        if self.peers is not None:
            self.peers.flush()
        self.get_logger().info(("failed: " if error is not None else "finished: ") + self.summary())
        if self.health.realtime:  # a realtime run's record (a bag, `rig diag`) ends with the summary's figures
            self.diagnostics.publish()
        if error is not None:
            self.error = error
            self.get_logger().error(error)
        self.done.set_result(error is None)

    def stopped(self) -> None:
        """Stopped from outside (Ctrl-C, SIGTERM) before its run was over: the summary. Logged as
        ``<node>.stop``: the node's own logger would also try /rosout, whose context is shut down
        by then ("Failed to publish log message to rosout")."""
        if not self.done.done():
            logger = rclpy.logging.get_logger(f"{self.get_logger().name}.stop")
            if self.peers is not None:
                self.peers.flush(logger)
            logger.info("stopped: " + self.summary())

    def exit_code(self) -> int:
        return 0 if self.error is None else 1

    def destroy_node(self) -> None:
        side.leave(self)
        handoff.HANDOFF.forget(self)
        super().destroy_node()

    # -- /diagnostics
    def status(self, now: int) -> Status:
        """The node's own level, reasons and values at monotonic time ``now`` [ns]."""
        return OK, [], {}

    def _status(self, now: int) -> Status:
        level, reasons, values = self.status(now)
        if self.peers is not None:
            peer_level, peer_reasons = self.peers.status()
            level, reasons = max(level, peer_level), reasons + peer_reasons
        if self.last_change:
            values["last_parameter_change"] = self.last_change
        return level, reasons, {**values, "malformed": str(self.counts["malformed"])}
