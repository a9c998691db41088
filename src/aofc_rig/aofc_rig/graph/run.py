"""A scenario through the node graph, without launch: the four nodes in one executor, or as four
processes (aofc_rig.graph.composition), observed by a probe (aofc_rig.graph.probe) whose records become the
same :class:`~aofc_experiments.trajectory.Trajectory` as the headless loop's, and so the same metrics."""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Iterator

import numpy as np
import rclpy
from rclpy.signals import SignalHandlerOptions

from aofc_experiments.analysis import modelling_error
from aofc_experiments.scenarios import Scenario
from aofc_experiments.trajectory import Row, Trajectory
from aofc_rig.graph import composition, record as record_check
from aofc_rig.graph.layouts import DEFAULT_LAYOUT, OBSERVER_PRIORITY
from aofc_rig.graph.plan import Fault, GraphError, GraphPlan
from aofc_rig.graph.probe import Probe
from pendulum_sim.plant import PendulumState
from rig_common import cdr, topics
from rig_common.health import LoopRecord
from rig_common.node import SchedulingOptions
from rig_common.runtime import configure_dds

__all__ = ["Fault", "GraphError", "GraphRun", "run", "trajectory"]


@dataclass
class GraphRun:
    trajectory: Trajectory
    counts: dict[str, int]
    """Messages in the run's record, per topic (a resent lockstep sample counts twice)."""
    repeated: dict[str, list[int]]
    """Per topic, the stamps the record holds more than once."""
    wall_s: float
    samples: int
    """Samples the plant published (lockstep: exactly the requested steps; realtime: from the
    loop's closing on)."""
    received: dict[str, np.ndarray]
    """Per topic, the sorted distinct stamps the record holds [ns]."""
    loop: LoopRecord | None = None
    """Realtime: the plant's own record of its loop from its closing on: for every sample in
    order, its stamp and when the voltage answering it arrived after it was taken (-1: none did)."""
    lost: dict[str, int] = field(default_factory=dict)
    """Realtime: per loop topic, the messages the plant's record says the run published that its
    record lacks (empty: complete; aofc_rig.graph.record)."""
    published: dict[str, int] = field(default_factory=dict)
    """Messages each loop topic's publisher sent (one-process runs only)."""
    usage: dict[str, dict[str, float]] = field(default_factory=dict)
    """Process runs: per process (its nodes joined by "+"), and for this process as "rig",
    ``cpu_pct`` of one core and peak ``rss_mb`` (rig_common.procstats.Monitor)."""
    rss_mb: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    """Process runs: per process, (monotonic time [s], resident set size [MB]) every 0.5 s."""
    watchdog_trips: int | None = None
    """Realtime: the amplifier's watchdog trips while the loop ran (its summary's count)."""

    @property
    def stamps(self) -> dict[str, int]:
        """Distinct stamps in the record, per topic."""
        return {name: len(received) for name, received in self.received.items()}


def run(scenario: Scenario, mode: str, duration: float | None = None, processes: bool = False,
        record: Path | None = None, with_reference: bool = True,
        progress: Callable[[int], None] | None = None, fault: Fault | None = None,
        scheduling: SchedulingOptions | None = None, layout: int = DEFAULT_LAYOUT,
        observer_priority: int = OBSERVER_PRIORITY, complete: bool = True, log_dir: Path | None = None,
        storage: dict[str, object] | None = None) -> GraphRun:
    """Run the scenario through the node graph, recording every topic into the bag directory
    ``record`` if given. ``with_reference=False`` leaves the reference to someone else (a bag
    being played, say). ``progress`` is called now and then with the samples done so far.
    ``fault`` puts a faulty link on one of the loop's topics; ``scheduling``, ``layout`` and
    ``observer_priority``: the loop's node processes and the recorder's (GraphPlan.make). Raises
    GraphError if the run cannot complete, and, with ``complete``, if its record lacks a message
    the plant's record says it published (realtime; without, GraphRun.lost says what). ``log_dir``:
    the nodes of this process log to a file there instead of the console (rcl's file log,
    ROS_LOG_DIR), when this run is the first to start ROS in the process. ``storage``: the recorder's
    storage parameters (GraphPlan.storage)."""
    plan = GraphPlan.make(scenario, mode, duration, processes, record, with_reference, progress, fault, scheduling,
                          layout, observer_priority, storage)
    owns_context = not rclpy.ok()
    if owns_context:  # Ctrl-C stays a KeyboardInterrupt, so that every node and process is cleaned up
        configure_dds()
        if log_dir is not None:
            os.environ["ROS_LOG_DIR"] = str(log_dir)
        quiet = [] if log_dir is None else ["--ros-args", "--disable-stdout-logs"]
        rclpy.init(args=quiet, signal_handler_options=SignalHandlerOptions.NO)
    try:
        with composition.observers(plan) as observed:
            finished = (composition.run_processes if processes else composition.run_in_process)(plan, observed)
            data = finished.data if finished.data is not None else observed.probe.decode()
        result = _result(plan, data, finished)
    except (GraphError, ValueError):  # ValueError: a parameter a node refused, already one line
        raise
    except Exception as error:  # anything else a node or the composition raised
        raise GraphError(f"the graph failed: {type(error).__name__}: {error}") from error
    finally:
        if owns_context:
            rclpy.try_shutdown()
    if result.lost and complete:
        raise GraphError(record_check.describe(result.lost, finished.loop, "the recorder's bag" if plan.recorded_apart
                                               else "the probe's"))
    return result


def _result(plan: GraphPlan, data: Probe, finished: composition.Finished) -> GraphRun:
    loop = None if finished.loop is None else finished.loop.closed
    samples = finished.samples if loop is None else len(loop)
    if samples is None:  # lockstep process runs: what the probe heard
        samples = len(data.rows[topics.ENCODERS.name])
    run = GraphRun(trajectory(plan.scenario, data.rows, plan.lockstep), data.counts, data.repeated, finished.wall_s,
                   samples, {name: np.array(sorted(rows)) for name, rows in data.rows.items()}, loop,
                   published=finished.published, watchdog_trips=None if plan.lockstep else finished.watchdog_trips)
    if finished.loop is not None:
        run.lost = record_check.missing(data, finished.loop)
    if finished.monitor is not None:
        run.usage = finished.monitor.report()
        run.rss_mb = {name: [(t, u.rss_mb) for t, u in series] for name, series in finished.monitor.history.items()}
    return run


def trajectory(scenario: Scenario, rows: dict[str, dict[int, tuple]], lockstep: bool) -> Trajectory:
    """The run's trajectory (:func:`trajectory_rows`) from each loop topic's values by stamp
    (``rows``, by topic name: a Probe's, or a bag's)."""
    stamps = sorted(set().union(*(rows[t.name] for t in topics.SAMPLES)))
    groups = ((ns, {t.name: rows[t.name][ns] for t in topics.SAMPLES if ns in rows[t.name]}) for ns in stamps)
    return Trajectory.from_rows(scenario, trajectory_rows(scenario, groups, lockstep))


def trajectory_rows(scenario: Scenario, groups: Iterable[tuple[int, dict[str, tuple]]], lockstep: bool
                    ) -> Iterator[Row]:
    """Rows for the samples that were answered, in stamp order, from the loop topics' values at
    each stamp (``groups``, in stamp order, as rig_bag.tables.by_stamp streams them). Lockstep:
    every sample has its reference of the same stamp (GraphError otherwise), and t = 0 at the first
    sample. Realtime: the reference the controller answered with (its internals' y_d), t = 0 where
    the reference's own time starts (its first message, y_d(0)), so that the metrics find its edges
    where they are even when the plant started later; a sample the loop did not answer is left out."""
    encoders, reference = topics.ENCODERS.name, topics.REFERENCE.name
    answers = (topics.GROUND_TRUTH_TOPIC.name, topics.COMMAND.name, topics.APPLIED.name, topics.INTERNALS_TOPIC.name)
    origin = first_sample = None
    waiting: list[tuple[int, tuple]] = []  # realtime rows before the reference's first message
    for ns, group in groups:
        if origin is None and not lockstep and reference in group:
            origin = ns
        if encoders not in group:
            continue
        first_sample = ns if first_sample is None else first_sample
        if origin is None and lockstep:
            origin = ns
        if not all(name in group for name in answers):
            if lockstep:
                raise GraphError(f"lockstep: sample {ns} ns was not answered on every topic")
            continue
        truth, command, applied, internals = (group[name] for name in answers)
        u_lc, u_dc, u_nn, y_m, _, e_hat1, e_hat2, y_d = internals
        if lockstep and group.get(reference, (None,))[0] != y_d:
            raise GraphError(f"lockstep: the sample at {ns / cdr.NS_PER_S:.3f} s was not answered with its reference")
        x = PendulumState(*truth)
        u, g = command[0], applied[0]
        values = (y_d, group[encoders][2], y_m, u, g, u_lc, u_dc, u_nn, e_hat1, e_hat2,
                  modelling_error(scenario.plant, scenario.controller, x, g, u), x.th1, x.th2, x.th3)
        if origin is None:
            waiting.append((ns, values))
            continue
        for early, before in waiting:
            yield Row((early - origin) / cdr.NS_PER_S, *before)
        waiting = []
        yield Row((ns - origin) / cdr.NS_PER_S, *values)
    origin = first_sample if origin is None else origin  # realtime without a reference message
    for early, before in waiting:
        yield Row((early - origin) / cdr.NS_PER_S, *before)
