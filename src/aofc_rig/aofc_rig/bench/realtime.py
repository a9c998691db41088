"""`rig bench`'s realtime part (docs/performance.md, "Real time"): the realtime graph as processes, recorded by
the recorder's process, beside the floor chain of the same shape (aofc_rig.bench.floor), both beside
an optional CPU load, repeated so that the figures state their spread; and the soak.

Every timing figure is the plant's own record of its loop (rig_common.health.LoopRecord).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from aofc_experiments import scenarios
from aofc_experiments.report import text_cell
from aofc_rig import progress
from aofc_rig.graph.layouts import DEFAULT_LAYOUT, OBSERVER_PRIORITY, RECORDER
from aofc_rig.graph.plan import loop_scheduling
from rig_common.health import LoopRecord, percentiles
from rig_common.machine import cpu_load, keep_awake
from rig_common.node import SchedulingOptions
from rig_controllers import registry

PERIOD_US = 1000.0
"""A sample is on time when its applied voltage is back within its own 1-ms period."""


def floor_chain(duration: float, scheduling: SchedulingOptions, layout: int) -> dict[str, float]:
    """The bare 1-kHz chain, of the layout's shape, at the loop's scheduling, as the loop's figures."""
    from aofc_rig.bench import floor

    chain = floor.measure("chain", round(duration * 1000), scheduling, layout)
    record = LoopRecord(np.asarray(chain["stamp_ns"], dtype=np.int64), np.asarray(chain["latency_us"]))
    return {f"floor_realtime_{key}": value for key, value in record.figures(PERIOD_US).items()}


def realtime(scenario_name: str, duration: float, scheduling: SchedulingOptions | None = None,
             layout: int = DEFAULT_LAYOUT, observer_priority: int = OBSERVER_PRIORITY, load: int = 0,
             awake: bool = False, controller: str = registry.PAPER) -> dict[str, object]:
    """One realtime run of the graph (its nodes in ``layout`` processes, recorded by the recorder's
    process) and of the floor chain of the same shape, both beside ``load`` CPU hogs (and, with
    ``awake``, idle spinners: rig_common.machine): timeliness at the plant, against the floor's;
    control quality; CPU, memory; and what the bag lacks of what the plant's record says the run
    published."""
    from aofc_experiments import metrics
    from aofc_rig import sim
    from aofc_rig.graph import run as graph

    scheduling = loop_scheduling("realtime", layout, scheduling)
    scenario = scenarios.with_controller(scenarios.get(scenario_name), controller)
    with cpu_load(load), keep_awake(awake):
        with progress.samples(f"realtime, layout {layout}", duration, scenario.controller.dt) as bar:
            run = graph.run(scenario, "realtime", duration, processes=True, scheduling=scheduling,
                            layout=layout, observer_priority=observer_priority, complete=False, progress=bar)
        floor = floor_chain(duration, scheduling, layout)
    quality = metrics.compute(run.trajectory, sim.nominal_for(run.trajectory))
    period = percentiles(np.diff(run.loop.stamp_ns) / 1e3)
    result = {**sim.loop_figures(run), "realtime_period_p99_us": period["p99"],
              "realtime_ss_error": quality["ss_error"], "realtime_rms_vs_nominal": quality["rms_vs_nominal"],
              "bag_messages_lost": int(sum(run.lost.values())), **floor}
    result["on_time_vs_floor_points"] = 100 * (result["realtime_on_time_fraction"]
                                               - result["floor_realtime_on_time_fraction"])
    result["p99_vs_floor"] = result["realtime_latency_p99_us"] / result["floor_realtime_latency_p99_us"]
    result["bag_lost_by_topic"], result["nodes"] = run.lost, run.usage
    return result


WORSE_WHEN_LOWER = ("realtime_on_time_fraction", "floor_realtime_on_time_fraction", "on_time_vs_floor_points")
"""The figures whose worst run is their lowest; of every other figure, the highest."""


def spread(runs: list[dict[str, object]]) -> dict[str, object]:
    """Repeated runs summed up: each figure's median under its own key, each figure's worst run
    under ``worst`` (WORSE_WHEN_LOWER), every run under ``runs``, the last run's ``nodes``."""
    figures = [k for k, v in runs[0].items() if isinstance(v, (int, float)) and not isinstance(v, bool)]
    summary: dict[str, object] = {k: float(np.median([r[k] for r in runs])) for k in figures}
    summary["worst"] = {k: (min if k in WORSE_WHEN_LOWER else max)(r[k] for r in runs) for k in figures}
    summary["nodes"] = runs[-1]["nodes"]
    summary["runs"] = runs
    return summary


def repeated(scenario_name: str, duration: float, repeat: int, scheduling: SchedulingOptions | None = None,
             layouts: tuple[int, ...] = (DEFAULT_LAYOUT,), observer_priority: int = OBSERVER_PRIORITY,
             load: int = 0, awake: bool = False, controller: str = registry.PAPER) -> dict[str, object]:
    """The realtime part of `rig bench`: per layout, ``repeat`` runs of :func:`realtime` and their
    :func:`spread`, under ``layouts``; the first layout's also at the top level."""
    by_layout = {str(layout): spread([realtime(scenario_name, duration, scheduling, layout, observer_priority, load,
                                               awake, controller) for _ in range(repeat)]) for layout in layouts}
    first = by_layout[str(layouts[0])]
    return {"realtime_duration_s": duration, "realtime_repeat": repeat, "load": load, "keep_awake": awake,
            "layout": layouts[0], **first, "layouts": by_layout}


RSS_GROWTH_LIMIT = 0.10
"""Soak: a node's resident memory may grow by at most 10% from the end of the first minute
(start-up allocations done) to the end of the run. Judged for the node processes; the "rig"
process is reported only."""
MISS_GROWTH_LIMIT = 0.01
"""Soak: the late fraction of the last third of the run may exceed the first third's by at
most one percentage point: more is a loop that degrades with time."""


SOAK_SPLIT_BYTES = 1_000_000_000
"""`rig bench --soak --record`'s bag is split at 1 GB, with the default compression."""


def soak(scenario_name: str = "proposed", duration: float = 600.0, scheduling: SchedulingOptions | None = None,
         layout: int = DEFAULT_LAYOUT, record: Path | None = None) -> dict[str, object]:
    """`rig bench --soak`: the realtime graph (its processes and the recorder's) for ``duration``:
    memory growth per process, late samples (at the plant) over time, and the bag's completeness.
    With ``record``, the recorder's bag goes there (split at SOAK_SPLIT_BYTES), and the result has
    its size, the recorder's CPU, and every `rig bag` tool's time and peak RSS on it
    (aofc_rig.bench.bags)."""
    from aofc_rig.graph import run as graph

    run = graph.run(scenarios.get(scenario_name), "realtime", duration, processes=True, scheduling=scheduling,
                    layout=layout, complete=False, record=record, with_trajectory=False,
                    storage=None if record is None else {"max_bag_size": SOAK_SPLIT_BYTES})
    growth = {}
    for name, series in run.rss_mb.items():
        t0 = series[0][0]
        settled = [rss for t, rss in series if t - t0 >= min(60.0, duration / 3)]
        growth[name] = settled[-1] / settled[0] - 1.0 if settled else float("nan")
    late_by_third = [1.0 - float(np.mean((part >= 0) & (part <= PERIOD_US)))
                     for part in np.array_split(run.loop.latency_us, 3)]
    lost = int(sum(run.lost.values()))
    result = {"soak_duration_s": duration, "samples": run.samples, "rss_growth": growth,
              "late_fraction_by_third": late_by_third, "bag_messages_lost": lost}
    result["passed"] = bool(all(g <= RSS_GROWTH_LIMIT for name, g in growth.items() if name != "rig")
                            and late_by_third[-1] <= late_by_third[0] + MISS_GROWTH_LIMIT and not lost)
    if record is not None:
        from aofc_rig.bench import bags

        result["bag"] = bags.on_bag(record, record.parent / f"{record.name}_tools")
        result["recorder_cpu_pct"] = run.usage.get(RECORDER, {}).get("cpu_pct", float("nan"))
    return result


def soak_text(result: dict[str, object]) -> str:
    """`rig bench --soak`'s verdict as one line."""
    growth = ", ".join(f"{k} {100 * v:+.1f}%" for k, v in result["rss_growth"].items())
    late = " / ".join(f"{100 * v:.2f}%" for v in result["late_fraction_by_third"])
    line = (f"soak {result['soak_duration_s']:g} s, {result['samples']} samples: rss growth {growth}; "
            f"late fraction by third {late}; bag messages lost {result['bag_messages_lost']}: "
            f"{'PASSED' if result['passed'] else 'FAILED'}")
    if "bag" not in result:
        return line
    bag = result["bag"]
    tools = "; ".join(f"{name} {t['wall_s']:.1f} s, {t['messages_per_s']:,.0f} msg/s, {t['peak_rss_mb']:.0f} MB"
                      for name, t in bag["tools"].items())
    return (f"{line}\nbag {bag['path']}: {bag['messages']} messages, {bag['mb']:.0f} MB in {bag['files']} files; "
            f"recorder CPU {result['recorder_cpu_pct']:.1f}% of a core\n{tools}")


def text(result: dict[str, object]) -> list[str]:
    """The realtime part's lines of `rig bench`'s text: per layout, the median and the worst run."""
    lines = []
    for layout, summary in result["layouts"].items():
        worst = summary["worst"]
        lines.append(f"realtime, layout {layout} ({layout} loop processes) and the recorder's, "
                     f"{result['realtime_duration_s']:g} s x {result['realtime_repeat']}, load {result['load']}"
                     f"{', CPUs kept awake' if result['keep_awake'] else ''}: "
                     "median (worst run)")
        for label, key, scale, unit in (("on time", "realtime_on_time_fraction", 100, "%"),
                                        ("latency p50", "realtime_latency_p50_us", 1, " us"),
                                        ("latency p99", "realtime_latency_p99_us", 1, " us"),
                                        ("latency max", "realtime_latency_max_us", 1, " us"),
                                        ("missed ticks", "realtime_missed_ticks", 1, "")):
            floor = key.replace("realtime_", "floor_realtime_")
            lines.append(f"  {label:12s} {scale * summary[key]:8.2f}{unit} ({scale * worst[key]:.2f}{unit})   "
                         f"floor {scale * summary[floor]:8.2f}{unit} ({scale * worst[floor]:.2f}{unit})")
        lines.append(f"  vs floor     on time {summary['on_time_vs_floor_points']:+.2f} points "
                     f"({worst['on_time_vs_floor_points']:+.2f}), p99 x{summary['p99_vs_floor']:.2f} "
                     f"({worst['p99_vs_floor']:.2f})")
        ss, ss_worst, rms, rms_worst = (text_cell(run[f"realtime_{key}"], ".4f")
                                        for key in ("ss_error", "rms_vs_nominal") for run in (summary, worst))
        lines.append(f"  control      ss_error {ss} rad ({ss_worst}), rms_vs_nominal {rms} rad "
                     f"({rms_worst}); bag messages lost "
                     f"{summary['bag_messages_lost']:.0f} ({worst['bag_messages_lost']:.0f})")
        for name, usage in summary["nodes"].items():
            lines.append(f"  {name:40s} cpu {usage['cpu_pct']:5.1f}%  peak rss {usage['rss_mb']:.0f} MB")
    return lines
