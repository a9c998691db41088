"""`rig paper`: Section V on the emulated rig. Every scenario (through the graph in lockstep,
each recorded to a bag, or headless), the metrics as JSON and as a table, and Figs. 9-14."""
from __future__ import annotations

import json
import pickle
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from tqdm import tqdm

from aofc_experiments import firmness, metrics, plots, scenarios
from aofc_experiments.readings import Reading, describe
from aofc_experiments.report import json_safe, markdown_cell
from aofc_rig import progress, sim
from rig_controllers import registry

COLUMNS = (("ss_error", "ss_error [rad]"), ("rms_track", "rms_track [rad]"),
           ("rms_vs_nominal", "rms_vs_nominal [rad]"), ("rms_model", "rms_model [rad]"),
           ("overshoot_pct", "overshoot [%]"), ("extrema_per_half_period", "extrema/half-period"),
           ("rms_phi", "rms_phi [V]"), ("rms_phi_err", "rms_phi_err [V]"),
           ("sat_fraction", "sat_fraction"), ("deadzone_fraction", "deadzone_fraction"),
           ("max_abs_u", "max_abs_u [V]"), ("finite", "finite"))
"""The table's columns: every metric key but PHI_COLUMNS' and ``bounded``, with its unit
(tests/graph/test_paper.py keeps the two complete); the finite column says when a finite run
diverged (:func:`outcome`)."""
PHI_COLUMNS = tuple((key, key) for key in metrics.PHI_TRACKING_KEYS)
"""The second table's: where Φ is tracked (ratios, docs/results.md "Metrics")."""

LOGS = "logs"
"""The folder of the output where the graph runs' nodes log (rcl's log files)."""


class FirmnessCheck:
    """Whether one run is firm (aofc_experiments.firmness.probe), checked in a process of its own
    while the next scenario runs: a graph run in lockstep keeps about one core busy (`rig paper` took
    75 s of CPU in 73 s of wall time, 2026-12-25 on the 2-core AMD EPYC VM), and the checks were 19 s
    of the 102 s. A process each, not a pool: nothing of it outlives its check (multiprocessing's
    spawned pool leaves its resource tracker running; a fork would copy DDS's threads' locks)."""

    def __init__(self, scenario: scenarios.Scenario, report: dict[str, object], duration: float | None) -> None:
        self.name, self.report = scenario.name, report
        self._process = subprocess.Popen([sys.executable, "-m", firmness.__name__], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE)
        with self._process.stdin as job:
            job.write(pickle.dumps((scenario, report, duration)))

    def into(self, reports: dict[str, dict[str, object]]) -> None:
        """Wait for the check; its run's report, with the firmness, JSON-safe into ``reports``."""
        with self._process as process:
            out = process.stdout.read()
        if process.returncode != 0:
            raise RuntimeError(f"the firmness check of {self.name} ended with exit status {process.returncode}")
        firm, spread = pickle.loads(out)
        reports[self.name] = json_safe({**self.report, "firm": firm, "spread": {k: list(v) for k, v in spread.items()}})

    def end(self) -> None:
        """Stop the check if it still runs (a run interrupted: it is of no use now)."""
        self._process.kill()
        self._process.wait()


@dataclass(frozen=True)
class PaperRun:
    out: Path
    reports: dict[str, dict[str, object]]
    """Per scenario, the metrics of ``sim.evaluate`` (NaN as None)."""
    figures: list[Path]


def _cell(value: object) -> str:
    if isinstance(value, bool):
        return "yes" if value else "NO"
    return markdown_cell(value, ".4g")


def table_cell(report: dict[str, object], key: str) -> str:
    return {"bounded": "yes", "diverged": "diverged", "not finite": "NO"}[outcome(report)] if key == "finite" \
        else _cell(report[key])


ROUNDING_MARK = " ‡"
"""After a scenario's name in the table: its numbers depend on rounding (aofc_experiments.firmness)."""


def table(reports: dict[str, dict[str, object]], columns: tuple[tuple[str, str], ...] = COLUMNS) -> str:
    """The metrics of ``columns`` as a markdown table, one row per scenario (ROUNDING_MARK on those
    not firm)."""
    lines = ["| scenario | mode | " + " | ".join(head for _, head in columns) + " |",
             "|---|---|" + "---:|" * len(columns)]
    for name, r in reports.items():
        mark = "" if r.get("firm", True) else ROUNDING_MARK
        lines.append(f"| {name}{mark} | {r['mode']} | " + " | ".join(table_cell(r, key) for key, _ in columns) + " |")
    return "\n".join(lines) + "\n"


def spread_table(reports: dict[str, dict[str, object]]) -> str:
    """The spread of the scenarios that are not firm, or an empty string when all are."""
    loose = {name: r["spread"] for name, r in reports.items() if not r.get("firm", True)}
    if not loose:
        return ""
    heads = dict(COLUMNS)
    lines = [f"{ROUNDING_MARK.strip()} These numbers depend on rounding: a nudge of the reference by "
             f"{firmness.NUDGE_RAD:g} rad moves them by more than {firmness.FIRM_REL:g} of themselves, as another "
             f"machine's rounding would. Their range over the run and {firmness.NUDGES} nudges "
             f"(k·{firmness.NUDGE_RAD:g} rad, k = 1..{firmness.NUDGES}):", "",
             "| scenario | " + " | ".join(heads[k] for k in firmness.KEYS) + " |",
             "|---|" + "---:|" * len(firmness.KEYS)]
    for name, spread in loose.items():
        lines.append(f"| {name} | " + " | ".join(f"{_cell(spread[k][0])} – {_cell(spread[k][1])}"
                                                for k in firmness.KEYS) + " |")
    return "\n".join(lines) + "\n"


def outcome(report: dict[str, object]) -> str:
    """How the run ended, in a word: bounded, diverged (finite, beyond metrics.BOUND), or not finite."""
    return "bounded" if report["bounded"] else "diverged" if report["finite"] else "not finite"


def _summary(report: dict[str, object]) -> str:
    return (f"{report['scenario']:22s} {report['mode']:9s} ss_error {_cell(report['ss_error']):>8s} rad  "
            f"rms_model {_cell(report['rms_model']):>8s} rad  {outcome(report):10s}  "
            f"{report['wall_s']:.1f} s")


def _evaluate(scenario: scenarios.Scenario, duration: float | None, graph: bool, bag: Path, logs: Path):
    if not graph:
        return sim.evaluate(scenario, duration)
    with progress.samples(scenario.name, scenario.duration if duration is None else duration,
                          scenario.controller.dt) as bar:
        return sim.evaluate(scenario, duration, "lockstep", record=bag, log_dir=logs, progress=bar)


def run(out: Path, names: Sequence[str] = tuple(scenarios.SCENARIOS), headless: bool = False,
        duration: float | None = None, on_start: Callable[[], None] = lambda: None,
        reading: Reading = Reading(), controller: str = registry.PAPER) -> PaperRun:
    """Run ``names`` under ``reading`` of the open choices (graph runs record to
    ``out/bags/<name>/``, their nodes logging to ``out/logs/`` instead of the console; the nominal
    loop has no rig and always runs headless) and write
    ``metrics.json``, ``metrics.md`` and the figures into ``out``. ``on_start`` runs once the
    arguments are found good, before the first run. ``controller``: the controller of every scenario
    but the nominal loop (scenarios.with_controller)."""
    chosen = [scenarios.with_controller(reading.scenario(name), controller) for name in dict.fromkeys(names)]
    bags = out / "bags"
    for s in chosen:  # refuse before running anything, not half-way through
        if not (headless or s.nominal) and (bags / s.name).exists():
            raise ValueError(f"{bags / s.name} exists; choose a new --out folder")
    on_start()
    out.mkdir(parents=True, exist_ok=True)
    runs, reports = {}, {}
    check: FirmnessCheck | None = None
    try:
        with tqdm(chosen, desc="scenarios", unit="scenario", disable=None) as bar:
            for s in bar:
                traj, report = _evaluate(s, duration, not (headless or s.nominal), bags / s.name, out / LOGS)
                if check is not None:  # one check at a time: it had this run's length to finish
                    check.into(reports)
                check = FirmnessCheck(s, report, duration)
                runs[s.name] = traj
                bar.write(_summary(report))
        if check is not None:
            check.into(reports)
    finally:
        if check is not None:
            check.end()
    (out / "metrics.json").write_text(json.dumps(reports, indent=2) + "\n")
    (out / "metrics.md").write_text("\n".join(filter(None, (table(reports), "Where Φ is tracked:\n",
                                                            table(reports, PHI_COLUMNS), spread_table(reports)))))
    changed = ", ".join(filter(None, (describe(reading), "" if controller == registry.PAPER
                                      else f"controller {controller}")))
    note = f" [{changed}]" if changed else ""
    with tqdm(desc="figures", unit="figure", leave=False, disable=None) as bar:
        return PaperRun(out, reports, plots.paper_figures(runs, out, note, drawn=lambda _: bar.update()))
