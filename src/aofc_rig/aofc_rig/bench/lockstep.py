"""`rig bench`: wall-clock figures of this machine (not a test; docs/performance.md, "Speed").

One run measures the headless loop and its parts, the graph in lockstep (one executor and
four processes) beside the bare ring, and the graph in real time (aofc_rig.bench.realtime)
beside the floor chain: the platform's own figures, the same transport and scheduling with no
computation (aofc_rig.bench.floor), so that the loop's figures read as ratios to them.
"""
from __future__ import annotations

import statistics
import time

import numpy as np
from rig_controllers.interface import host_advance, host_output

from aofc_controller import controller as ctl
from aofc_experiments import closed_loop, metrics, scenarios
from aofc_experiments.report import text_cell
from aofc_rig import progress
from aofc_rig.bench import realtime as bench_realtime
from aofc_rig.graph.layouts import DEFAULT_LAYOUT, OBSERVER_PRIORITY
from pendulum_sim import plant
from rig_common.health import percentiles
from rig_controllers import registry


def _percentiles(samples_us) -> dict[str, float]:
    """p50, p99 and max [µs] (rig_common.health.percentiles), keyed as `rig bench` prints them."""
    return {f"{key}_us": value for key, value in percentiles(np.asarray(samples_us, dtype=float)).items()}


def headless(scenario_name: str = "proposed", duration: float = 20.0, repeats: int = 3,
             controller: str = registry.PAPER) -> dict[str, object]:
    """The headless loop's real-time factor (median of ``repeats``), and the controller and
    plant steps timed one by one on that run's signals (``controller``: the one the rig hosts)."""
    scenario = scenarios.with_controller(scenarios.get(scenario_name), controller)
    walls = []
    traj = None
    for _ in progress.runs(f"headless {scenario_name}, {duration:g} s", repeats):
        start = time.perf_counter()
        traj = closed_loop.run(scenario, duration)
        walls.append(time.perf_counter() - start)

    step_ns = _controller_steps(scenario, traj["y"].tolist(), traj["y_d"].tolist())

    clock = time.perf_counter_ns
    x = plant.PendulumState()
    plant_ns = []
    for g in traj["g_u"].tolist():
        t0 = clock()
        x = plant.step(scenario.plant, x, g)
        plant_ns.append(clock() - t0)

    quality = metrics.compute(traj, closed_loop.run(scenario.nominal_counterpart(), duration))
    return {"headless_wall_s": {"median": statistics.median(walls), "min": min(walls)},
            "headless_rtf": duration / statistics.median(walls),
            "headless_ss_error": quality["ss_error"], "headless_rms_vs_nominal": quality["rms_vs_nominal"],
            "controller_step": _percentiles(np.array(step_ns) / 1e3),
            "plant_step": _percentiles(np.array(plant_ns) / 1e3)}


def _controller_steps(scenario: scenarios.Scenario, ys: list[float], y_ds: list[float]) -> list[int]:
    """[ns] of each controller step on these inputs: the paper's step, or a hosted controller's
    output and advance as its host calls them."""
    clock = time.perf_counter_ns
    step_ns = []
    if scenario.hosted is None:
        law = ctl.Controller(scenario.controller)
        state = law.initial_state()
        for y, y_d in zip(ys, y_ds, strict=True):
            t0 = clock()
            state, _ = ctl.step(law, state, y, y_d)
            step_ns.append(clock() - t0)
        return step_ns
    hosted = registry.make(scenario.hosted.name, scenario.hosted.params)
    state = hosted.initial_state()
    for y, y_d in zip(ys, y_ds, strict=True):
        t0 = clock()
        out, update = host_output(hosted, state, y, y_d)
        state = host_advance(hosted, state, out, update)
        step_ns.append(clock() - t0)
    return step_ns


WARM_UP_S = 1.0
"""Simulated seconds of an untimed lockstep run first: the first graph run of a process was the
slowest of its repeats in each of six series here (by 15-45%), whatever the code."""


def lockstep(scenario_name: str, duration: float, controller: str = registry.PAPER) -> dict[str, float]:
    """Real-time factors of the lockstep graph, one executor and four processes (each from the
    probe's first sample to its last: ProbeNode.sampling_wall_s), after a warm-up run, and the
    bare ring for as many steps (aofc_rig.bench.floor), with the four processes' rate as a fraction of it."""
    from aofc_rig.bench import floor
    from aofc_rig.graph import run as graph

    scenario = scenarios.with_controller(scenarios.get(scenario_name), controller)
    dt = scenario.controller.dt
    with progress.samples("lockstep warm-up", WARM_UP_S, dt) as bar:
        graph.run(scenario, "lockstep", WARM_UP_S, progress=bar)
    with progress.samples("lockstep, one executor", duration, dt) as bar:
        one = graph.run(scenario, "lockstep", duration, progress=bar)
    with progress.samples("lockstep, four processes", duration, dt) as bar:
        four = graph.run(scenario, "lockstep", duration, processes=True, layout=4, progress=bar)
    ring = floor.measure("ring", round(duration / scenario.controller.dt))
    ring_steps_per_s = ring["steps"] / ring["wall_s"]
    four_steps_per_s = duration / scenario.controller.dt / four.wall_s
    return {"lockstep_rtf": duration / one.wall_s, "lockstep_processes_rtf": duration / four.wall_s,
            "floor_ring_steps_per_s": ring_steps_per_s,
            "lockstep_processes_vs_ring": four_steps_per_s / ring_steps_per_s}


def executors(duration: float = 2.0) -> dict[str, float]:
    """Lockstep steps per second of each executor, one process and four (`--graph`)."""
    import os

    from aofc_rig.graph import run as graph
    from rig_common import runtime

    scenario = scenarios.get("proposed")
    figures = {}
    previous = os.environ.get(runtime.EXECUTOR_ENV)
    try:
        for choice in runtime.EXECUTORS:
            os.environ[runtime.EXECUTOR_ENV] = choice
            for label, processes in (("one_process", False), ("four_processes", True)):
                run = graph.run(scenario, "lockstep", duration, processes, layout=4)
                figures[f"executor_{choice}_{label}_steps_per_s"] = duration * 1000 / run.wall_s
    finally:
        if previous is None:
            os.environ.pop(runtime.EXECUTOR_ENV, None)
        else:
            os.environ[runtime.EXECUTOR_ENV] = previous
    return figures


def run(scenario_name: str = "proposed", duration: float = 60.0, lockstep_duration: float = 20.0,
        with_executors: bool = False, scheduling=None, layouts: tuple[int, ...] = (DEFAULT_LAYOUT,),
        repeat: int = 1, load: int = 0, observer_priority: int = OBSERVER_PRIORITY, awake: bool = False,
        controller: str = registry.PAPER) -> dict[str, object]:
    """Every figure of `rig bench` (the keys of its --json): headless, lockstep, and the realtime
    part (bench_realtime.repeated: ``repeat`` runs of each of ``layouts`` beside ``load`` CPU hogs;
    ``scheduling`` of the loop's node processes, ``observer_priority`` the recorder's)."""
    result: dict[str, object] = {"scenario": scenario_name, "controller": controller,
                                 "lockstep_duration_s": lockstep_duration}
    result.update(headless(scenario_name, lockstep_duration, controller=controller))
    result.update(lockstep(scenario_name, lockstep_duration, controller))
    result.update(bench_realtime.repeated(scenario_name, duration, repeat, scheduling, layouts, observer_priority,
                                          load, awake, controller))
    if with_executors:
        result.update(executors())
    return result


def text(result: dict[str, object]) -> str:
    """`rig bench`'s figures as lines of text."""
    wall, lockstep_s = result["headless_wall_s"], result["lockstep_duration_s"]
    ss, rms = (text_cell(result[f"headless_{key}"], ".4f") for key in ("ss_error", "rms_vs_nominal"))
    hosted = "" if result.get("controller", registry.PAPER) == registry.PAPER else f" ({result['controller']})"
    lines = [f"headless {result['scenario']}{hosted}, {lockstep_s:g} s: median {wall['median']:.3f} s wall "
             f"(min {wall['min']:.3f} s), {result['headless_rtf']:.1f}x real time; ss_error "
             f"{ss} rad, rms_vs_nominal {rms} rad"]
    for part in ("controller_step", "plant_step"):
        p = result[part]
        lines.append(f"  {part:16s} p50 {p['p50_us']:.1f} us  p99 {p['p99_us']:.1f} us  max {p['max_us']:.1f} us")
    lines.append(f"lockstep: one executor {result['lockstep_rtf']:.2f}x, four processes "
                 f"{result['lockstep_processes_rtf']:.2f}x real time; bare ring {result['floor_ring_steps_per_s']:.0f} "
                 f"steps/s, four processes at {100 * result['lockstep_processes_vs_ring']:.0f}% of it")
    lines += bench_realtime.text(result)
    lines += [f"{key:46s} {value:.0f}" for key, value in result.items() if key.startswith("executor_")]
    return "\n".join(lines)
