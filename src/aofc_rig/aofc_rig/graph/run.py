"""A scenario through the node graph, without launch: the four nodes in one executor, or as four
processes (aofc_rig.graph.composition), observed by a probe (aofc_rig.graph.probe) whose records become the
same :class:`~aofc_experiments.trajectory.Trajectory` as the headless loop's, and so the same metrics."""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import rclpy
from rclpy.signals import SignalHandlerOptions

from aofc_experiments.scenarios import Scenario
from aofc_experiments.trajectory import Trajectory
from aofc_rig.graph import composition, record as record_check
from aofc_rig.graph.layouts import DEFAULT_LAYOUT, OBSERVER_PRIORITY
from aofc_rig.graph.plan import Fault, GraphError, GraphPlan
from aofc_rig.graph.rows import trajectory
from rig_common import topics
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
        storage: dict[str, object] | None = None, with_trajectory: bool = True,
        real_time_factor: float = 0.0) -> GraphRun:
    """Run the scenario through the node graph, recording every topic into the bag directory
    ``record`` if given. ``with_reference=False`` leaves the reference to someone else (a bag
    being played, say). ``progress`` is called now and then with the samples done so far.
    ``fault`` puts a faulty link on one of the loop's topics; ``scheduling``, ``layout`` and
    ``observer_priority``: the loop's node processes and the recorder's (GraphPlan.make). Raises
    GraphError if the run cannot complete, and, with ``complete``, if its record lacks a message
    the plant's record says it published (realtime; without, GraphRun.lost says what). ``log_dir``:
    the nodes of this process log to a file there instead of the console (rcl's file log,
    ROS_LOG_DIR), when this run is the first to start ROS in the process. ``storage``: the recorder's
    storage parameters (GraphPlan.storage). ``with_trajectory=False``: a realtime process run's
    trajectory is left empty (GraphPlan.trajectory). ``real_time_factor``: a lockstep run's pace
    (GraphPlan.make)."""
    plan = GraphPlan.make(scenario, mode, duration, processes, record, with_reference, progress, fault, scheduling,
                          layout, observer_priority, storage, real_time_factor)
    plan.trajectory = with_trajectory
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
            data = finished.data if finished.data is not None else \
                record_check.Record.of(observed.probe.decode(), plan.scenario, plan.lockstep)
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


def _result(plan: GraphPlan, data: record_check.Record, finished: composition.Finished) -> GraphRun:
    loop = None if finished.loop is None else finished.loop.closed
    samples = finished.samples if loop is None else len(loop)
    if samples is None:  # lockstep process runs: what the probe heard
        samples = len(data.received[topics.ENCODERS.name])
    run = GraphRun(data.trajectory, data.counts, data.repeated, finished.wall_s, samples, data.received, loop,
                   published=finished.published, watchdog_trips=None if plan.lockstep else finished.watchdog_trips)
    if finished.loop is not None:
        run.lost = record_check.missing(data.received, finished.loop)
    if finished.monitor is not None:
        run.usage = finished.monitor.report()
        run.rss_mb = {name: [(t, u.rss_mb) for t, u in series] for name, series in finished.monitor.history.items()}
    return run
