"""`rig bench`: wall-clock figures of this machine (not a test; README, "Speed").

One run measures the headless loop and its parts, the graph in lockstep (one executor and
four processes), the graph in real time as four processes with the recorder, and, beside them,
the platform's floor (aofc_rig.floor: the same transport and scheduling with no computation),
so that the loop's figures read as ratios to the platform's own.
"""
from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from aofc_controller import controller as ctl
from pendulum_sim import plant
from rig_common.health import percentiles

from . import closed_loop, scenarios

PERIOD_US = 1000.0
"""A sample is on time when its applied voltage is back within its own 1-ms period."""


def _percentiles(samples_us) -> dict[str, float]:
    """p50, p99 and max [µs] (rig_common.health.percentiles), keyed as `rig bench` prints them."""
    return {f"{key}_us": value for key, value in percentiles(np.asarray(samples_us, dtype=float)).items()}


def headless(scenario_name: str = "proposed", duration: float = 20.0, repeats: int = 3) -> dict[str, object]:
    """The headless loop's real-time factor (median of ``repeats``), and the controller and
    plant steps timed one by one on that run's signals."""
    scenario = scenarios.get(scenario_name)
    walls = []
    traj = None
    for _ in range(repeats):
        start = time.perf_counter()
        traj = closed_loop.run(scenario, duration)
        walls.append(time.perf_counter() - start)

    controller = ctl.Controller(scenario.controller)
    state = controller.initial_state()
    step_ns = []
    clock = time.perf_counter_ns
    for y, y_d in zip(traj["y"].tolist(), traj["y_d"].tolist(), strict=True):
        t0 = clock()
        state, _ = ctl.step(controller, state, y, y_d)
        step_ns.append(clock() - t0)

    x = plant.PendulumState()
    plant_ns = []
    for g in traj["g_u"].tolist():
        t0 = clock()
        x = plant.step(scenario.plant, x, g)
        plant_ns.append(clock() - t0)

    return {"headless_wall_s": {"median": statistics.median(walls), "min": min(walls)},
            "headless_rtf": duration / statistics.median(walls),
            "controller_step": _percentiles(np.array(step_ns) / 1e3),
            "plant_step": _percentiles(np.array(plant_ns) / 1e3)}


WARM_UP_S = 1.0
"""Simulated seconds of an untimed lockstep run first: the first graph run of a process was the
slowest of its repeats in each of six series here (by 15-45%), whatever the code."""


def lockstep(scenario_name: str, duration: float) -> dict[str, float]:
    """Real-time factors of the lockstep graph, one executor and four processes (each from the
    probe's first sample to its last: ProbeNode.sampling_wall_s), after a warm-up run."""
    from . import graph

    scenario = scenarios.get(scenario_name)
    graph.run(scenario, "lockstep", WARM_UP_S)
    one = graph.run(scenario, "lockstep", duration)
    four = graph.run(scenario, "lockstep", duration, processes=True)
    return {"lockstep_rtf": duration / one.wall_s, "lockstep_processes_rtf": duration / four.wall_s}


def platform_floor(duration: float, ring_steps: int, scheduling=None) -> dict[str, float]:
    """The floor beside the loop: the bare 1-kHz chain for ``duration`` at the realtime run's
    scheduling (GraphPlan's default unless ``scheduling``), the bare ring for ``ring_steps`` at the
    lockstep process runs' (normal scheduling)."""
    from . import floor
    from .plan import LOOP_PRIORITY

    priority = LOOP_PRIORITY if scheduling is None else scheduling.rt_priority
    chain = floor.measure("chain", round(duration * 1000), priority)
    ring = floor.measure("ring", ring_steps)
    return {**timing("floor_realtime", np.asarray(chain["latency_us"])),
            "floor_ring_steps_per_s": ring["steps"] / ring["wall_s"]}


def _recorded_realtime_run(scenario_name: str, duration: float, scheduling=None):
    """The realtime graph as four processes with the recorder, and what the bag lost per topic:
    messages stamped within the run (up to the last sample; nodes publish on until stopped)
    that the probe received but the bag does not hold."""
    from rig_bag import reader
    from rig_common import topics

    from . import graph

    with tempfile.TemporaryDirectory(prefix="rig_bench_") as tmp:
        bag = Path(tmp) / "bag"
        run = graph.run(scenarios.get(scenario_name), "realtime", duration, processes=True, record=bag,
                        scheduling=scheduling)
        in_bag: dict[str, set[int]] = {}
        for channel, _, message in reader.iter_messages(reader.read_info(bag)):
            in_bag.setdefault(channel.topic.lstrip("/"), set()).add(message.publish_time)
    last = run.received[topics.ENCODERS.name][-1]
    lost = {}
    for name, stamps in run.received.items():
        missing = sum(1 for ns in stamps[stamps <= last] if ns not in in_bag.get(name, ()))
        if missing:
            lost[name] = missing
    return run, lost


def _on_time(latency_us: np.ndarray) -> np.ndarray:
    """Which samples had their voltage back within their own period (the plant's record)."""
    return (latency_us >= 0) & (latency_us <= PERIOD_US)


def timing(prefix: str, latency_us: np.ndarray) -> dict[str, float]:
    """A record of answer latencies [µs] (-1: unanswered, rig_common.health.AnswerTimes) as
    ``<prefix>_on_time_fraction`` and ``<prefix>_latency_p50/p99/max_us`` of the answered ones."""
    answered = _percentiles(latency_us[latency_us >= 0])
    return {f"{prefix}_on_time_fraction": float(np.mean(_on_time(latency_us))) if len(latency_us) else 0.0,
            **{f"{prefix}_latency_{key}": value for key, value in answered.items()}}


def realtime(scenario_name: str, duration: float, scheduling=None) -> dict[str, object]:
    """The realtime graph as four processes with the recorder: timeliness at the plant (its own
    record of when each sample's voltage came back) and, under ``probe_*``, at the observer;
    control quality; CPU, memory; and what the bag lost against what the probe received."""
    from rig_common import topics

    from . import closed_loop, metrics

    run, lost = _recorded_realtime_run(scenario_name, duration, scheduling)
    plant_latency = run.answer_latency_us
    probe = _percentiles(run.probe_latency_ns / 1e3)
    quality = metrics.compute(run.trajectory, closed_loop.run(run.trajectory.scenario.nominal_counterpart(), duration))
    return {
        "realtime_duration_s": duration, "realtime_samples": run.samples,
        "realtime_answered": int(np.sum(plant_latency >= 0)), **timing("realtime", plant_latency),
        "realtime_period_p99_us": _percentiles(np.diff(run.received[topics.ENCODERS.name]) / 1e3)["p99_us"],
        "realtime_ss_error": quality["ss_error"], "realtime_rms_vs_nominal": quality["rms_vs_nominal"],
        "probe_on_time_fraction": float(np.sum(run.probe_latency_ns <= PERIOD_US * 1e3)) / max(run.samples, 1),
        "probe_latency_p50_us": probe["p50_us"], "probe_latency_p99_us": probe["p99_us"],
        "probe_latency_max_us": probe["max_us"],
        "bag_messages_lost": int(sum(lost.values())), "bag_lost_by_topic": lost,
        "nodes": run.usage,
    }


RSS_GROWTH_LIMIT = 0.10
"""Soak: a node's resident memory may grow by at most 10% from the end of the first minute
(start-up allocations done) to the end of the run. Judged for the four node processes; the
"rig" process is reported only, as its probe keeps every message of the run by design."""
MISS_GROWTH_LIMIT = 0.01
"""Soak: the late fraction of the last third of the run may exceed the first third's by at
most one percentage point: more is a loop that degrades with time."""


def soak(scenario_name: str = "proposed", duration: float = 600.0, scheduling=None) -> dict[str, object]:
    """`rig bench --soak`: the realtime graph (four processes and the recorder) for ``duration``:
    memory growth per process, late samples (at the plant) over time, and the bag's completeness."""
    run, lost = _recorded_realtime_run(scenario_name, duration, scheduling)
    growth = {}
    for name, series in run.rss_mb.items():
        t0 = series[0][0]
        settled = [rss for t, rss in series if t - t0 >= min(60.0, duration / 3)]
        growth[name] = settled[-1] / settled[0] - 1.0 if settled else float("nan")
    late_by_third = [1.0 - float(np.mean(_on_time(part))) for part in np.array_split(run.answer_latency_us, 3)]
    result = {"soak_duration_s": duration, "samples": run.samples, "rss_growth": growth,
              "late_fraction_by_third": late_by_third, "bag_messages_lost": int(sum(lost.values()))}
    result["passed"] = bool(all(g <= RSS_GROWTH_LIMIT for name, g in growth.items() if name != "rig")
                            and late_by_third[-1] <= late_by_third[0] + MISS_GROWTH_LIMIT and not lost)
    return result


def executors(duration: float = 2.0) -> dict[str, float]:
    """Lockstep steps per second of each executor, one process and four (`--graph`)."""
    import os

    from rig_common import runtime

    from . import graph

    scenario = scenarios.get("proposed")
    figures = {}
    previous = os.environ.get(runtime.EXECUTOR_ENV)
    try:
        for choice in runtime.EXECUTORS:
            os.environ[runtime.EXECUTOR_ENV] = choice
            for label, processes in (("one_process", False), ("four_processes", True)):
                run = graph.run(scenario, "lockstep", duration, processes)
                figures[f"executor_{choice}_{label}_steps_per_s"] = duration * 1000 / run.wall_s
    finally:
        if previous is None:
            os.environ.pop(runtime.EXECUTOR_ENV, None)
        else:
            os.environ[runtime.EXECUTOR_ENV] = previous
    return figures


def run(scenario_name: str = "proposed", duration: float = 60.0, lockstep_duration: float = 20.0,
        with_executors: bool = False, scheduling=None) -> dict[str, object]:
    """Every figure of `rig bench` (the keys of its --json); ``scheduling``: of the loop's node
    processes in the realtime run (default: graph's)."""
    result: dict[str, object] = {"scenario": scenario_name, "lockstep_duration_s": lockstep_duration}
    result.update(headless(scenario_name, lockstep_duration))
    result.update(lockstep(scenario_name, lockstep_duration))
    result.update(realtime(scenario_name, duration, scheduling))
    result.update(platform_floor(duration, round(lockstep_duration * 1000), scheduling))
    if with_executors:
        result.update(executors())
    return result


def text(result: dict[str, object]) -> str:
    """`rig bench`'s figures as lines of text."""
    wall, lockstep_s = result["headless_wall_s"], result["lockstep_duration_s"]
    lines = [f"headless {result['scenario']}, {lockstep_s:g} s: median {wall['median']:.3f} s wall "
             f"(min {wall['min']:.3f} s), {result['headless_rtf']:.1f}x real time"]
    for part in ("controller_step", "plant_step"):
        p = result[part]
        lines.append(f"  {part:16s} p50 {p['p50_us']:.1f} us  p99 {p['p99_us']:.1f} us  max {p['max_us']:.1f} us")
    lines.append(f"lockstep: one executor {result['lockstep_rtf']:.2f}x, four processes "
                 f"{result['lockstep_processes_rtf']:.2f}x real time")
    lines.append(f"realtime, four processes and the recorder, {result['realtime_duration_s']:g} s, at the plant: "
                 f"{100 * result['realtime_on_time_fraction']:.2f}% of {result['realtime_samples']} samples on time; "
                 f"latency p50 {result['realtime_latency_p50_us']:.0f} us, "
                 f"p99 {result['realtime_latency_p99_us']:.0f} us, max {result['realtime_latency_max_us']:.0f} us; "
                 f"period p99 {result['realtime_period_p99_us']:.0f} us; "
                 f"ss_error {result['realtime_ss_error']:.4f} rad, "
                 f"rms_vs_nominal {result['realtime_rms_vs_nominal']:.4f} rad; "
                 f"bag messages lost {result['bag_messages_lost']}")
    lines.append(f"  at the probe: {100 * result['probe_on_time_fraction']:.2f}% on time, "
                 f"latency p99 {result['probe_latency_p99_us']:.0f} us, max {result['probe_latency_max_us']:.0f} us")
    lines.append(f"floor (no computation): 1-kHz chain {100 * result['floor_realtime_on_time_fraction']:.2f}% on time, "
                 f"latency p50 {result['floor_realtime_latency_p50_us']:.0f} us, "
                 f"p99 {result['floor_realtime_latency_p99_us']:.0f} us, "
                 f"max {result['floor_realtime_latency_max_us']:.0f} us; ring "
                 f"{result['floor_ring_steps_per_s']:.0f} steps/s, lockstep four processes at "
                 f"{100 * result['lockstep_processes_rtf'] * 1000 / result['floor_ring_steps_per_s']:.0f}% of it")
    for name, usage in result["nodes"].items():
        lines.append(f"  {name:16s} cpu {usage['cpu_pct']:5.1f}%  peak rss {usage['rss_mb']:.0f} MB")
    lines += [f"{key:46s} {value:.0f}" for key, value in result.items() if key.startswith("executor_")]
    return "\n".join(lines)


def soak_text(result: dict[str, object]) -> str:
    """`rig bench --soak`'s verdict as one line."""
    growth = ", ".join(f"{k} {100 * v:+.1f}%" for k, v in result["rss_growth"].items())
    late = " / ".join(f"{100 * v:.2f}%" for v in result["late_fraction_by_third"])
    return (f"soak {result['soak_duration_s']:g} s, {result['samples']} samples: rss growth {growth}; "
            f"late fraction by third {late}; bag messages lost {result['bag_messages_lost']}: "
            f"{'PASSED' if result['passed'] else 'FAILED'}")
