"""Composing the node graph without launch: the nodes in this process and executor, or as
processes by the plan's layout (a node executable each, or rig_container for several). The
observers run here (probe, recorder), but for a realtime process run, which a recorder process
of its own observes."""
from __future__ import annotations

import os
import secrets
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter

from aofc_rig.graph import record
from aofc_rig.graph.container import NAME as CONTAINER, node_class
from aofc_rig.graph.layouts import RECORDER
from aofc_rig.graph.plan import GraphError, GraphPlan
from aofc_rig.graph.probe import OBSERVED, ProbeNode, sampling_wall_s
from aofc_rig.graph.record import RecorderWatch
from pendulum_sim.actuator_node import ActuatorNode, trips_in_log
from rig_common import lifeline, procstats, runtime, topics
from rig_common.health import LoopRecord
from rig_common.node import SchedulingOptions, settle_process
from rig_common.nodes import LOOP_NODES, RIG_NODES
from rig_common.params_file import PARAMETERS_KEY
from rig_common.runtime import freeze_start_up_objects, make_executor, spin_until, wait_for_readers

STARTUP_TIMEOUT_S = 30.0
"""Wall time for the graph to answer its first sample (processes starting, discovery)."""
DRAIN_TIMEOUT_S = 5.0
"""Wall time for the last messages to reach the observers once the plant has stopped."""
PROGRESS_SAMPLES = 250
"""Samples between progress reports of a run the probe observes: a quarter of a simulated second,
several a wall second at any speed the graph runs at here (0.5-2× real time). Counted from the
probe's arrivals, not from slices of the executor's spin: this rclpy's EventsExecutor returns
from spin_until_future_complete(timeout) only once the future is done while events keep coming
(a 5-s lockstep run reported progress once, at its end: `rig paper`'s bar stood at 0)."""
SLOWEST = 0.1
"""A run in one process slower than this fraction of real time (after start-up) is reported as
failed (this rclpy's EventsExecutor lets the bound pass only when no event comes: a stall)."""
STALL_TIMEOUT_S = 30.0
"""Wall time a run of processes may go without a new sample (the first: STARTUP_TIMEOUT_S more)
before it is reported as stalled. It takes as long as the machine needs otherwise: a bound of 10 x
real time on the whole run failed four-process lockstep runs at a quarter of this machine's speed."""
STOP_TIMEOUT_S = 5.0
"""Wall time a node process has to stop on SIGINT before it is killed; for the recorder's, wall time
without its bag growing (it writes what its readers still hold first: more, on a slow machine)."""
PROGRESS_POLL_S = 0.5
"""How often a stopping process's progress is looked at (:func:`stop`): a recorder's bag grows by a
flush every 0.5 s of its own at most."""
FOLDER_PREFIX = "rig_graph_"
"""A run's folder in the temp directory is named ``rig_graph_<pid of rig>_<random>``."""
_REAPER = 'cat; rm -rf -- "$0"'
"""The reaper's shell: wait for the end of the pipe on its stdin, then remove the folder ``$0``."""


@dataclass
class Observers:
    """The executor of this process, with the probe and, when recording, the recorder in it; or,
    for a run a recorder process observes, the watch on that recorder."""

    executor: object
    probe: ProbeNode | None = None
    watch: RecorderWatch | None = None
    recorders: list[Node] = field(default_factory=list)

    def complete(self, steps: int) -> bool:
        """Every observer has the run's ``steps`` messages on every observed topic (lockstep)."""
        names = ["/" + t.name for t in OBSERVED]
        return self.probe.complete(steps) and all(node.recorded()[name] >= steps
                                                  for node in self.recorders for name in names)


@dataclass
class Finished:
    """How a run ended: the sampling's wall time, the samples the plant published (None: count
    them in the record), per-topic publisher counts (one-process runs), the process monitor
    (process runs), the plant's record of its loop (realtime), the run's record when a recorder
    process made it (None: the probe's), and the amplifier's watchdog trips (realtime)."""

    wall_s: float
    samples: int | None = None
    published: dict[str, int] = field(default_factory=dict)
    monitor: procstats.Monitor | None = None
    loop: LoopRecord | None = None
    data: record.Record | None = None
    watchdog_trips: int | None = None


@contextmanager
def observers(plan: GraphPlan) -> Iterator[Observers]:
    """The observers of a run; the bag is finished and every observer destroyed on the way out."""
    observed = Observers(make_executor())
    if plan.recorded_apart:
        observed.watch = RecorderWatch()
    else:
        observed.probe = ProbeNode()
    if plan.record is not None and not plan.recorded_apart:
        from rig_bag.recorder_node import RecorderNode

        observed.recorders.append(RecorderNode(parameter_overrides=[
            Parameter("bag", value=str(plan.record)), Parameter("use_sim_time", value=plan.lockstep),
            *(Parameter(name, value=value) for name, value in plan.storage.items())]))
    nodes = [node for node in (observed.probe, observed.watch, *observed.recorders) if node is not None]
    for node in nodes:
        observed.executor.add_node(node)
    try:
        yield observed
    finally:
        for node in nodes:
            observed.executor.remove_node(node)
            node.destroy_node()  # the recorder's finishes the bag
        observed.executor.shutdown(timeout_sec=STOP_TIMEOUT_S)


def _budget(plan: GraphPlan) -> float:
    return STARTUP_TIMEOUT_S + plan.steps * plan.dt / SLOWEST


def progressing(count: Callable[[], int], clock: Callable[[], float] = time.monotonic) -> Callable[[], bool]:
    """Whether ``count()`` has grown within the last STALL_TIMEOUT_S of ``clock`` [s]
    (STARTUP_TIMEOUT_S more for its first)."""
    last = [count(), clock() + STARTUP_TIMEOUT_S]

    def going() -> bool:
        n, now = count(), clock()
        if n != last[0]:
            last[:] = [n, now]
        return now - last[1] < STALL_TIMEOUT_S
    return going


def _wait(plan: GraphPlan, observed: Observers, plant_done: Callable[[], bool],
          plant_error: Callable[[], str | None], samples: Callable[[], int],
          progress: Callable[[], None] = lambda: None) -> None:
    """Spin until the plant has published its samples (``samples()`` so far: the run fails when they
    stop coming, :func:`progressing`) and, in lockstep, the observers have the answers. ``progress``
    is called on every turn. A stall of the recorder's count says what its statuses tell."""
    executor, going = observed.executor, progressing(samples)

    def over() -> bool:
        return plant_done() or plant_error() is not None

    spin_until(executor, lambda: progress() or over() or not going())
    if not over():
        raise GraphError(f"the graph stalled at {samples()} of {plan.steps} samples: none came for "
                         f"{STALL_TIMEOUT_S:.0f} s"
                         + (f" ({observed.watch.stalled()})" if observed.watch is not None else ""))
    if plant_error() is not None:
        raise GraphError(plant_error())
    if plan.lockstep and not spin_until(executor, lambda: observed.complete(plan.steps), DRAIN_TIMEOUT_S):
        raise GraphError(f"the run's last messages did not all arrive within {DRAIN_TIMEOUT_S:.0f} s "
                         f"(of {plan.steps} per topic)")
    if not plan.lockstep and observed.probe is not None:
        spin_until(executor, lambda: False, 0.2)  # let the answers to the last samples arrive


@dataclass(frozen=True)
class RunFolder:
    """A run's temporary folder, and the write end of the pipe whose holders keep it."""

    path: Path
    keep: int


@contextmanager
def run_folder() -> Iterator[RunFolder]:
    """A folder for the run's files (params files, logs, the plant's timing record, a bag) that
    outlives neither the run nor its processes, SIGKILL of this one included, which no cleanup of
    its own survives. A reaper, a shell in a session of its own (out of reach of Ctrl-C and group
    kills), reads a pipe to its end, then removes the folder; the write end is held by this
    process and by every node process it starts (``RunFolder.keep``), and the kernel closes it in
    each as it ends, however it ends: the folder goes once nothing can write into it any more.
    The reaper starts before the folder is made, so that no moment leaves one without it."""
    folder = Path(tempfile.gettempdir()) / f"{FOLDER_PREFIX}{os.getpid()}_{secrets.token_hex(4)}"
    read, keep = os.pipe()
    reaper = subprocess.Popen(["sh", "-c", _REAPER, str(folder)], stdin=read, stdout=subprocess.DEVNULL,
                              start_new_session=True)
    os.close(read)
    try:
        folder.mkdir(mode=0o700)  # as tempfile.mkdtemp makes it: ours alone
        yield RunFolder(folder, keep)
    finally:
        os.close(keep)
        try:
            reaper.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:  # a node process still holds the pipe: removed when it ends
            pass


def run_in_process(plan: GraphPlan, observed: Observers) -> Finished:
    """The nodes in this process, in the observers' executor."""
    executor = observed.executor
    nodes: list[Node] = []
    runtime.loop_process(SchedulingOptions().blas_threads)
    with run_folder() as folder:
        timing = _ask_timing(plan, folder.path)
        try:
            for name in RIG_NODES:
                if name in plan.parameters:
                    overrides = [Parameter(k, value=v) for k, v in plan.parameters[name].items()]
                    nodes.append(node_class(name)(parameter_overrides=overrides,
                                                  cli_args=["--ros-args", *plan.remap_args(name)]))
            for node in nodes:
                node.announce_start()
                executor.add_node(node)
            plant = nodes[-1]
            if plan.progress is not None:
                observed.probe.report_every(PROGRESS_SAMPLES, plan.progress)
            with loop_scheduled(nodes):
                executor.spin_until_future_complete(plant.done, _budget(plan))  # no Python loop per message
            for node in nodes[:-1]:  # the run is over for every node: summaries, no watchdog trip
                node.finish()
            _wait(plan, observed, plant.finished, lambda: plant.error, lambda: plant.counts["samples"])
            wait_for_readers(p for node in nodes for p in node.publishers)  # a bridge, a recorder of
            # another process: what they have not received goes with the writers, as the nodes go
            published = {topic: n for node in nodes for topic, n in node.published().items()}
            finished = Finished(observed.probe.sampling_wall_s(), plant.counts["samples"], published)
            finished.watchdog_trips = next((node.trips for node in nodes if isinstance(node, ActuatorNode)), None)
        finally:
            for node in nodes:
                executor.remove_node(node)
                node.destroy_node()  # the plant's writes its timing record
        finished.loop = _load(timing)
        return finished


@contextmanager
def loop_scheduled(nodes: list[Node]) -> Iterator[None]:
    """This process scheduled as the loop's nodes ask (their SchedulingOptions, as a node process
    of theirs would be: a realtime run's SCHED_FIFO priority and CPU, GraphPlan.make) while the
    block runs their loop, its start-up objects frozen; back to normal scheduling after it. The
    side threads stay off the loop (runtime.keep_off_the_loop)."""
    cpus = os.sched_getaffinity(0)
    settle_process([node for node in nodes if node.get_name() in LOOP_NODES])()
    try:
        yield
    finally:
        runtime.leave_loop_scheduling(cpus)


def run_processes(plan: GraphPlan, observed: Observers) -> Finished:
    """The nodes as processes, grouped by the plan's layout: a node executable for a node alone,
    rig_container for several (aofc_rig.graph.container), from parameter files of the plan."""
    bindir = Path(sys.executable).parent
    procs: dict[tuple[str, ...], subprocess.Popen] = {}
    groups = plan.process_groups()
    with run_folder() as run:
        folder = run.path
        logs = {group: folder / f"{label(group)}.log" for group in groups}

        def failure() -> str | None:
            """The first process that stopped when it should not have, with its last log line."""
            for group, p in procs.items():
                code = p.poll()
                if code not in (None, 0) or (code == 0 and "pendulum_node" not in group):
                    lines = logs[group].read_text().strip().splitlines()
                    return f"{' and '.join(group)} exited with status {code}: {lines[-1] if lines else 'no message'}"
            return None

        def launch(group: tuple[str, ...]) -> subprocess.Popen:
            path = folder / f"{label(group)}.yaml"
            path.write_text(yaml.safe_dump({name: {PARAMETERS_KEY: plan.parameters[name]} for name in group}))
            command = [str(bindir / group[0])] if len(group) == 1 else [str(bindir / CONTAINER), *group]
            remaps = [arg for name in group for arg in plan.remap_args(name, scoped=len(group) > 1)]
            with open(logs[group], "w") as log:
                return lifeline.start([*command, "--ros-args", "--params-file", str(path), *remaps],
                                      stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                      pass_fds=(run.keep,))

        timing = _ask_timing(plan, folder)
        bag = _ask_bag(plan, folder)
        try:
            for group in groups[:-1]:
                procs[group] = launch(group)
            if observed.probe is not None:  # it hears the others before the plant's first sample
                launched = {name for group in procs for name in group}
                downstream = [t.name for t in OBSERVED if t.publisher in launched]
                if not spin_until(observed.executor, lambda: observed.probe.connected(downstream)
                                  or failure() is not None, STARTUP_TIMEOUT_S) or failure() is not None:
                    raise GraphError(failure() or f"the nodes did not come up within {STARTUP_TIMEOUT_S:.0f} s")
            freeze_start_up_objects()
            plant = procs[groups[-1]] = launch(groups[-1])  # the plant's process last
            monitor = procstats.Monitor({"rig": os.getpid(), **{label(g): p.pid for g, p in procs.items()}})
            samples = observed.probe.counter(topics.ENCODERS.name) if observed.probe is not None else \
                (lambda: observed.watch.recorded(topics.ENCODERS.name))

            def report() -> None:
                monitor.sample()
                if plan.progress is not None:
                    plan.progress(samples())
            _wait(plan, observed, lambda: plant.poll() == 0, failure, samples, report)
            monitor.sample(force=True)
            loop = _load(timing)
            if bag is not None:  # until the bag holds the run's last messages, or what it can
                last = record.last_stamps(loop)
                spin_until(observed.executor, lambda: observed.watch.holds(last), DRAIN_TIMEOUT_S)
            stop_run(procs, bag)
            wall = (observed.probe.sampling_wall_s() if observed.probe is not None
                    else sampling_wall_s(loop.closed.stamp_ns))
            trips = [trips_in_log(log.read_text()) for log in logs.values()]
            return Finished(wall, monitor=monitor, loop=loop,
                            data=None if bag is None else record.read_back(bag, plan.scenario, plan.lockstep,
                                                                           plan.trajectory),
                            watchdog_trips=next((n for n in trips if n is not None), None))
        finally:
            stop_run(procs, bag)  # Ctrl-C, SIGTERM, a failure: the same end, the bag finished or rebuilt


def stop_run(procs: dict[tuple[str, ...], subprocess.Popen], bag: Path | None) -> None:
    """End a run's processes: the loop's first, so that nothing more comes to record, then the
    recorder's (:func:`stop`, given time while its bag grows); a recorder killed leaves its bag
    rebuilt (record.recover_killed)."""
    recorder = procs.get((RECORDER,))
    stop(p for p in procs.values() if p is not recorder)
    if recorder is not None and stop([recorder], {recorder: lambda: bag_bytes(bag)}) and bag is not None:
        record.recover_killed(bag, STOP_TIMEOUT_S)


def label(group: tuple[str, ...]) -> str:
    """A process's name in the figures and its files: its nodes', joined by "+"."""
    return "+".join(group)


def _ask_timing(plan: GraphPlan, folder: Path) -> Path | None:
    """Realtime: have the plant keep its record of the loop and write it into ``folder``."""
    if plan.lockstep:
        return None
    timing = folder / "plant_timing.npz"
    plan.parameters["pendulum_node"]["timing_file"] = str(timing)
    return timing


def _ask_bag(plan: GraphPlan, folder: Path) -> Path | None:
    """A recorder process's bag: the one asked for, or one in ``folder`` for the run's record."""
    if not plan.recorded_apart:
        return None
    bag = plan.record if plan.record is not None else folder / "record"
    plan.parameters[RECORDER].update(bag=str(bag), **plan.storage)
    return bag


def _load(timing: Path | None) -> LoopRecord | None:
    """The plant's record of its loop, written as it ended."""
    try:
        return None if timing is None else LoopRecord.load(timing)
    except (OSError, ValueError, KeyError) as error:
        raise GraphError(f"the plant's timing record {timing.name} could not be read: {error}") from None


def bag_bytes(bag: Path | None) -> int:
    """The bytes a bag's files hold on disk so far (a recorder's progress)."""
    try:
        return sum(f.stat().st_size for f in bag.iterdir()) if bag is not None else 0
    except OSError:  # a file renamed or removed as it was listed
        return -1


def stop(procs, progress: dict | None = None) -> list[subprocess.Popen]:
    """SIGINT every process still running, then SIGKILL each that has not stopped within
    STOP_TIMEOUT_S, or, for one ``progress`` gives a measure of its work (a callable), within
    STOP_TIMEOUT_S of that measure's last change; the processes killed."""
    procs, progress, killed = list(procs), progress or {}, []
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    deadline = time.monotonic() + STOP_TIMEOUT_S
    for p in procs:
        measure = progress.get(p)
        seen = None if measure is None else measure()
        poll_s = STOP_TIMEOUT_S if measure is None else PROGRESS_POLL_S
        while True:
            try:
                p.wait(timeout=max(0.1, min(deadline - time.monotonic(), poll_s)))
                break
            except subprocess.TimeoutExpired:
                now = None if measure is None else measure()
                if now != seen:
                    seen, deadline = now, time.monotonic() + STOP_TIMEOUT_S
                elif time.monotonic() >= deadline:
                    killed.append(p)
                    p.kill()
                    try:
                        p.wait(timeout=STOP_TIMEOUT_S)
                    except subprocess.TimeoutExpired:  # stuck in the kernel: nothing more to do from here
                        pass
                    break
    return killed
