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
