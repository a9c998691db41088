"""Run a scenario (headless or through the node graph) and report its metrics: what `rig sim` prints."""
from __future__ import annotations

import time
from pathlib import Path

from aofc_experiments import closed_loop, metrics
from aofc_experiments.scenarios import Scenario
from aofc_experiments.trajectory import Trajectory
from aofc_rig.graph.layouts import DEFAULT_LAYOUT, OBSERVER_PRIORITY

REALTIME_PREFIX = "realtime_"
"""The keys of a realtime run's timing, as `rig sim --json` and `rig bench` give them."""


def loop_figures(run) -> dict[str, float]:
    """A realtime graph run's timing at the plant (its own record: rig_common.health.LoopRecord),
    under `rig bench`'s names: realtime_ + each key of LoopRecord.figures, and the amplifier's
    ``watchdog_trips`` (None when its count could not be read)."""
    period_us = run.trajectory.scenario.controller.dt * 1e6
    figures = {**run.loop.figures(period_us), "watchdog_trips": run.watchdog_trips}
    return {REALTIME_PREFIX + key: value for key, value in figures.items()}


BEHIND = 0.005
"""A realtime run fell behind when its loop missed more ticks than this fraction of its samples
(its samples took 0.5% longer than their periods): the 99.5% on-time target of the statuses'
``diagnostics.miss_warn``."""


def fell_behind(report: dict[str, object]) -> str | None:
    """One line when a realtime run's loop fell behind real time, with its figures; else None."""
    samples, missed = report.get(REALTIME_PREFIX + "samples"), report.get(REALTIME_PREFIX + "missed_ticks")
    if not samples or missed is None or missed <= BEHIND * samples:
        return None
    figure = {key: report[REALTIME_PREFIX + key] for key in
              ("span_s", "on_time_fraction", "deadline_misses", "watchdog_trips")}
    trips = "" if figure["watchdog_trips"] is None else f", {figure['watchdog_trips']} watchdog trips"
    return (f"the loop fell behind real time: {samples} samples ({report['duration_s']:g} s) "
            f"took {figure['span_s']:.1f} s, {missed} missed ticks; {100 * figure['on_time_fraction']:.2f}% "
            f"answered on time, {figure['deadline_misses']} deadline misses{trips}")


def nominal_for(traj: Trajectory) -> Trajectory:
    """The nominal loop under the run's reference, over the run's span: started from rest at the
    run's first sample (a realtime plant starts after the reference has run for a while) and as
    long as its samples took (a realtime plant that missed ticks took longer than their count)."""
    dt = traj.scenario.controller.dt
    start = float(traj["t"][0]) if len(traj) else 0.0
    span = float(traj["t"][-1]) - start + dt if len(traj) else dt
    return closed_loop.run(traj.scenario.nominal_counterpart(), span, start_s=start)


def evaluate(scenario: Scenario, duration: float | None = None, mode: str = "headless",
             processes: bool = False, record=None, progress=None, fault=None, scheduling=None,
             layout: int = DEFAULT_LAYOUT, observer_priority: int = OBSERVER_PRIORITY, log_dir: Path | None = None,
             storage: dict[str, object] | None = None,
             real_time_factor: float = 0.0) -> tuple[Trajectory, dict[str, object]]:
    """The run, and its metrics with ``scenario``, ``mode``, ``duration_s`` and ``wall_s``
    (graph runs add ``messages``, the count in the run's record per topic, realtime runs how the
    loop kept time (:func:`loop_figures`), and ``bag`` when ``record`` names a bag directory to
    record into).

    mode: "headless" (no ROS), "lockstep" or "realtime" (the node graph; ``processes`` runs
    the nodes as processes, ``layout`` of them; ``progress(samples)`` is called now and then;
    ``fault``, a graph.Fault, puts a faulty link on one topic; ``scheduling``, of the loop's node
    processes, ``observer_priority`` the recorder's; ``log_dir``: where the nodes log, as in
    graph.run; ``storage``, the recorder's storage parameters, and ``real_time_factor``, a lockstep
    run's pace, as in graph.run). duration_s is the
    simulated time of the run, realtime from the loop's closing;
    wall_s the time of the scenario's own run; the nominal reference run for ``rms_vs_nominal``
    (always headless) is not counted. A realtime run whose record lacks a sample is a GraphError."""
    extra: dict[str, object] = {}
    dt = scenario.controller.dt
    if mode == "headless":
        start = time.perf_counter()
        traj = closed_loop.run(scenario, duration)
        wall = time.perf_counter() - start
        duration_s = len(traj) * dt
    else:
        from aofc_rig.graph import run as graph

        result = graph.run(scenario, mode, duration, processes, record, progress=progress, fault=fault,
                           scheduling=scheduling, layout=layout, observer_priority=observer_priority,
                           log_dir=log_dir, storage=storage, real_time_factor=real_time_factor)
        traj, wall, extra = result.trajectory, result.wall_s, {"messages": result.counts}
        duration_s = result.samples * dt
        if result.loop is not None:
            extra.update(loop_figures(result))
        if record is not None:
            extra["bag"] = str(Path(record).resolve())
    nominal = traj if scenario.nominal else nominal_for(traj)
    report: dict[str, object] = {"scenario": scenario.name, "mode": mode, "duration_s": duration_s, "wall_s": wall}
    if scenario.hosted is not None:
        report["controller"] = scenario.hosted.name
    report.update(metrics.compute(traj, nominal))
    report.update(extra)
    return traj, report
