"""`rig compare CTRL... --out DIR`: the same scenarios run by each controller, the metrics of `rig paper`
in one table (compare.md, compare.json), and per scenario one figure of the controllers overlaid:
tracking y against y_d, the command u and the applied voltage g(u) (docs/controllers.md, "Compared")."""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from aofc_experiments import scenarios
from aofc_experiments.plots import LABELS, plt, save_figure
from aofc_experiments.report import json_safe
from aofc_experiments.trajectory import Trajectory
from aofc_rig import paper, progress, sim
from rig_controllers import registry

RIGS = {"proposed": "the paper's rig: dead zone 0.1 V, saturation 1.2 V, LuGre friction",
        "large_ch": "the paper's rig under a 3-rad command: saturation (Fig. 14)",
        "backlash": "backlash before the dead zone", "hysteresis": "Prandtl-Ishlinskii hysteresis before the dead zone",
        "rate_limit": "the amplifier's slew limit", "sensor_noise": "encoder quantization and noise"}
"""What each scenario's rig adds, whoever controls it (a scenario's description names the paper's controller)."""
SCENARIOS = tuple(RIGS)
"""The rig's nonlinearities one at a time: the dead zone and friction of the paper's rig (proposed),
its saturation (the 3-rad command of Fig. 14), then backlash, hysteresis, a slew limit, sensor noise."""


@dataclass(frozen=True)
class Comparison:
    out: Path
    reports: dict[str, dict[str, dict[str, object]]]
    """Per scenario, per controller, the metrics of ``sim.evaluate`` (NaN as None)."""
    figures: list[Path]


def table(reports: dict[str, dict[str, dict[str, object]]]) -> str:
    """One row per scenario and controller, rig paper's columns."""
    heads = " | ".join(head for _, head in paper.COLUMNS)
    lines = [f"| scenario | controller | {heads} |", "|---|---|" + "---:|" * len(paper.COLUMNS)]
    for name, by_controller in reports.items():
        for controller, r in by_controller.items():
            lines.append(f"| {name} | {controller} | "
                         + " | ".join(paper.table_cell(r, key) for key, _ in paper.COLUMNS) + " |")
    return "\n".join(lines) + "\n"


def figure(name: str, runs: dict[str, Trajectory], out: Path) -> Path:
    """y (with y_d), u and g(u) of every controller on scenario ``name``, overlaid."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True, constrained_layout=True)
    first = next(iter(runs.values()))
    axes[0].plot(first["t"], first["y_d"], label=LABELS["y_d"][0], **LABELS["y_d"][1])
    for controller, traj in runs.items():
        for ax, column in zip(axes, ("y", "u", "g_u"), strict=True):
            ax.plot(traj["t"], traj[column], lw=1.0, label=controller)
    for ax, what in zip(axes, (r"tracking: $y = \theta_3$ [rad]", "command $u$ [V]", "applied $g(u)$ [V]"),
                        strict=True):
        ax.set_ylabel(what)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"{name}: {RIGS.get(name, first.scenario.description)}")
    axes[-1].set_xlabel("t [s]")
    return save_figure(fig, out / f"compare_{name}.png")


def run(out: Path, controllers: Sequence[str], names: Sequence[str] = SCENARIOS, duration: float | None = None,
        lockstep: bool = False) -> Comparison:
    """Each scenario of ``names`` run by each of ``controllers`` (headless, or through the graph in
    lockstep: the same numbers), into ``out``: compare.json, compare.md and compare_<scenario>.png.
    ValueError before anything runs for a controller that is not installed or a nominal scenario."""
    if "nominal" in names:
        raise ValueError("the nominal scenario has no rig: it is the paper's model with C(s) whatever the controller")
    for controller in controllers:
        registry.find(controller)
    out.mkdir(parents=True, exist_ok=True)
    reports: dict[str, dict[str, dict[str, object]]] = {}
    figures = []
    for name in dict.fromkeys(names):
        runs = {}
        reports[name] = {}
        for controller in dict.fromkeys(controllers):
            scenario = scenarios.with_controller(scenarios.get(name), controller)
            label = f"{name} {controller}"
            if lockstep:
                with progress.samples(label, duration or scenario.duration, scenario.controller.dt) as bar:
                    traj, report = sim.evaluate(scenario, duration, "lockstep", progress=bar, log_dir=out / "logs")
            else:
                traj, report = sim.evaluate(scenario, duration)
            runs[controller], reports[name][controller] = traj, json_safe(report)
        figures.append(figure(name, runs, out))
    (out / "compare.json").write_text(json.dumps(reports, indent=2) + "\n")
    (out / "compare.md").write_text(table(reports))
    return Comparison(out, reports, figures)
