"""Run a scenario headless and report its metrics: what `rig sim --headless` prints."""
from __future__ import annotations

import math
import time

from . import closed_loop, metrics
from .scenarios import Scenario


def evaluate(scenario: Scenario, duration: float | None = None
             ) -> tuple[closed_loop.Trajectory, dict[str, object]]:
    """The run, and its metrics with ``scenario``, ``duration_s`` and ``wall_s``.

    wall_s is the time of the scenario's own run; the nominal reference run for
    ``rms_vs_nominal`` is not counted."""
    start = time.perf_counter()
    traj = closed_loop.run(scenario, duration)
    wall = time.perf_counter() - start
    nominal = traj if scenario.nominal else closed_loop.run(scenario.nominal_counterpart(), duration)
    report: dict[str, object] = {"scenario": scenario.name,
                                 "duration_s": len(traj) * scenario.controller.dt,
                                 "wall_s": wall}
    report.update(metrics.compute(traj, nominal))
    return traj, report


def json_safe(report: dict[str, object]) -> dict[str, object]:
    """NaN (a metric the run cannot define) becomes None, i.e. JSON null."""
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in report.items()}
