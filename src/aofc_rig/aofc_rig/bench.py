"""`rig bench`: wall-clock speed of the headless loop and of its parts (not a test)."""
from __future__ import annotations

import statistics
import time

import numpy as np

from aofc_controller import controller as ctl
from pendulum_sim import plant

from . import closed_loop, scenarios


def _percentiles(samples_ns: list[int]) -> dict[str, float]:
    us = np.array(samples_ns) / 1e3
    return {"p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99)),
            "max_us": float(us.max())}


def run(scenario_name: str = "proposed", duration: float = 20.0, repeats: int = 3) -> dict[str, object]:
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
    for y, y_d in zip(traj["y"].tolist(), traj["y_d"].tolist()):
        t0 = clock()
        state, _ = ctl.step(controller, state, y, y_d)
        step_ns.append(clock() - t0)

    x = plant.PendulumState()
    plant_ns = []
    for g in traj["g_u"].tolist():
        t0 = clock()
        x = plant.step(scenario.plant, x, g)
        plant_ns.append(clock() - t0)

    return {
        "scenario": scenario_name,
        "duration_s": duration,
        "headless_wall_s": {"median": statistics.median(walls), "min": min(walls)},
        "real_time_factor": duration / statistics.median(walls),
        "controller_step": _percentiles(step_ns),
        "plant_step": _percentiles(plant_ns),
    }


def graph_figures(duration: float = 20.0, realtime_duration: float = 60.0) -> dict[str, object]:
    """Wall-clock figures of the node graph: lockstep in one executor and in four processes,
    the two executors compared, and realtime latency across four processes."""
    import os

    from rig_common import runtime

    from . import graph

    scenario = scenarios.get("proposed")
    figures: dict[str, object] = {}
    for label, processes in (("lockstep_one_executor", False), ("lockstep_four_processes", True)):
        run = graph.run(scenario, "lockstep", duration, processes)
        figures[label] = {"duration_s": duration, "wall_s": run.wall_s, "real_time_factor": duration / run.wall_s}
    previous = os.environ.get(runtime.EXECUTOR_ENV)
    try:
        for choice in runtime.EXECUTORS:
            os.environ[runtime.EXECUTOR_ENV] = choice
            for label, processes in (("one_process", False), ("four_processes", True)):
                run = graph.run(scenario, "lockstep", 2.0, processes)
                figures[f"executor_{choice}_{label}"] = {"steps_per_s": 2000 / run.wall_s}
    finally:
        if previous is None:
            os.environ.pop(runtime.EXECUTOR_ENV, None)
        else:
            os.environ[runtime.EXECUTOR_ENV] = previous
    figures["recording_realtime_one_process"] = recording_loss(realtime_duration)
    run = graph.run(scenario, "realtime", realtime_duration, processes=True)
    latency_us = run.latency_ns / 1e3
    figures["realtime_four_processes"] = {
        "duration_s": realtime_duration, "samples": run.samples, "answered": int(len(latency_us)),
        "answered_within_period": float(np.mean(latency_us < 1000.0) * len(latency_us) / max(run.samples, 1)),
        "latency_p50_us": float(np.percentile(latency_us, 50)) if len(latency_us) else None,
        "latency_p99_us": float(np.percentile(latency_us, 99)) if len(latency_us) else None,
    }
    return figures


def recording_loss(duration: float = 60.0) -> dict[str, object]:
    """Record a realtime run and compare each topic's count in the bag with what its publisher sent."""
    import tempfile
    from pathlib import Path

    from rig_bag import reader

    from . import graph

    with tempfile.TemporaryDirectory(prefix="rig_bench_") as tmp:
        bag = Path(tmp) / "bag"
        run = graph.run(scenarios.get("proposed"), "realtime", duration, record=bag)
        in_bag = {t.name.lstrip("/"): t.count for t in reader.read_info(bag).topics}
    return {"duration_s": duration, "published": sum(run.published.values()),
            "recorded": sum(in_bag[name] for name in run.published),
            "lost": {name: sent - in_bag[name] for name, sent in run.published.items() if sent != in_bag[name]}}
