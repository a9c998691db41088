"""`rig study`: which readings of the paper's open choices, or of departures from its printed
values (``--space``), reproduce which claims of Section V.

Each reading (aofc_experiments.readings) runs the six scenarios of the claims headless, batched on
arrays as the sweep is: baseline, proposed, no_nn and no_dc for LONG seconds, large_ch and
large_no_ch for SHORT seconds. The baseline (C(s) alone) depends on a reading only through
the discretization of C(s), so each task runs it once per discretization. Seven claims are
then judged (aofc_experiments.claims).
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from reference_gen.reference import ReferenceParams

from . import closed_loop, metrics, study_figure, tasks
from .claims import CLAIMS, LONG, LONG_RUNS, NAMES, RUNS, SHORT, SHORT_RUNS, Reports, first_held, judge, nearness
from .readings import DEFAULT_BUDGET, PRESETS, SPACES, Reading, departure, draw, near, shrink, steps, varied
from .report import json_safe, markdown_cell
from .trajectory import Trajectory

READINGS_PER_TASK = 48
"""Readings per task: 144 copies of 40 s on arrays (about 0.7 GB of samples), large enough
that the per-step cost of Python is shared, small enough for a progress bar and for a
rerun on a dead worker to cost little. Tasks do not depend on the number of workers, so a
study gives the same numbers wherever it runs."""


@lru_cache(maxsize=None)
def _nominal(reference: ReferenceParams, duration: float, discretization: str) -> Trajectory:
    """The nominal loop under ``reference``: it depends on a reading only through C(s)'s
    discretization (once per process)."""
    return closed_loop.run(replace(Reading(discretization=discretization).scenario("nominal", duration),
                                   reference=reference))


def _report(traj: Trajectory) -> dict[str, object]:
    s = traj.scenario
    with np.errstate(over="ignore", invalid="ignore"):  # a diverged run's metrics are inf or NaN, and judged so
        report = metrics.compute(traj, _nominal(s.reference, s.duration, s.controller.discretization))
    return {**report, "max_abs_y": float(np.max(np.abs(traj["y"])))}


def _batches(job: tuple[list[Reading], float, float]) -> list[tuple[list[tuple[int, str]], list[str], list]]:
    """The two batches of a task: per batch, the (reading, scenario) of its first runs, the
    discretizations of the baselines after them, and the scenarios (LONG_RUNS with the
    baselines, SHORT_RUNS)."""
    readings, long, short = job
    baselines = list(dict.fromkeys(r.discretization for r in readings))
    batches = []
    for names, duration, extra in ((LONG_RUNS, long, baselines), (SHORT_RUNS, short, [])):
        keys = [(i, name) for i in range(len(readings)) for name in names]
        batch = [readings[i].scenario(name, duration) for i, name in keys]
        batches.append((keys, extra, batch + [Reading(discretization=d).scenario("baseline", duration) for d in extra]))
    return batches


def task_steps(job: tuple[list[Reading], float, float]) -> int:
    """The steps :func:`evaluate` takes for ``job`` (its progress, counted in them)."""
    return sum(closed_loop.batch_steps(batch) for _, _, batch in _batches(job))


def evaluate(job: tuple[list[Reading], float, float]) -> list[dict[str, object]]:
    """One task: per reading, its params, its metrics per scenario of RUNS and its claims;
    ``job`` is (readings, long, short), the durations [s] of LONG_RUNS and SHORT_RUNS."""
    readings = job[0]
    reports: list[Reports] = [{} for _ in readings]
    shared: dict[str, dict[str, object]] = {}
    for keys, extra, batch in _batches(job):
        trajs = closed_loop.run_batch(batch, advance=tasks.advance)
        for (i, name), traj in zip(keys, trajs[:len(keys)], strict=True):
            reports[i][name] = _report(traj)
        shared.update({d: _report(traj) for d, traj in zip(extra, trajs[len(keys):], strict=True)})
    for reading, report in zip(readings, reports, strict=True):
        report["baseline"] = shared[reading.discretization]
    return [{"params": asdict(r), "claims": judge(m), "metrics": {name: m[name] for name in RUNS}}
            for r, m in zip(readings, reports, strict=True)]


REFINE = (4, 8)
"""(rounds, readings per round) of the refinement that follows the draws and the scan of a space
with departures: each round takes 8 readings not yet refined (_starts: the best, by most claims
then smallest departure, and those one claim short nearest to holding it) and evaluates their
neighbours: each shrunk toward the printed values (readings.shrink), and each compass step
(readings.steps) of STEP_DECADES, halved each round; up to 8 × 16 readings a round, three tasks.
The draws and the scan find where claims hold; this walks the best of them toward the printed
values and along the edge of the region where they hold, so that the smallest departure that
holds the most claims is searched for, not only sampled."""

STEP_DECADES = 0.25
"""The first round's compass step [decades]: a factor 1.78, about the width of the region where
Γ_M and k hold all seven claims (docs/study.md); the fourth round's, 1/32 decade (a factor 1.07),
is finer than the margins of the claims' thresholds in those readings."""


def _evaluate(where, readings: list[Reading], durations: tuple[float, float], per_task: int,
              what: str) -> list[dict[str, object]]:
    """Each reading's row (evaluate), in order; the tasks take the readings in order of their NN's
    size, so that each task's runs share one batch's arrays."""
    order = sorted(range(len(readings)), key=lambda i: readings[i].n_hidden)
    jobs = [([readings[i] for i in order[j:j + per_task]], *durations) for j in range(0, len(order), per_task)]
    rows = [row for chunk in where.map(evaluate, jobs, f"{what} on {where.description}",
                                       sum(task_steps(job) for job in jobs)) for row in chunk]
    results = [row for _, row in sorted(zip(order, rows, strict=True), key=lambda pair: pair[0])]
    for row in results:
        row["departure"] = departure(Reading(**row["params"]))
    return results


def _order(row: dict[str, object]) -> tuple[int, float, float]:
    """The ranking's key: most claims, then the smallest departure, then the smallest proposed ss_error."""
    ss = row["metrics"]["proposed"]["ss_error"]
    return -sum(row["claims"].values()), row["departure"], ss if ss is not None and math.isfinite(ss) else math.inf


def _starts(rows: list[dict[str, object]], refined: set[int], top: int) -> list[int]:
    """The ``top`` rows a round refines, of those not refined yet (the default, row 0, never): half
    the best (_order; at least one), then, of the rows one claim short of the most that depart
    less than the best, those nearest to holding it (claims.nearness), then the best again if too
    few: the best alone are often one family, and a reading that nearly holds a claim it misses
    is where a small step may find them all."""
    held = [sum(row["claims"].values()) for row in rows]
    free = [i for i in range(1, len(rows)) if i not in refined and rows[i]["departure"] > 0]
    ranked = sorted(free, key=lambda i: _order(rows[i]))
    best = min((row["departure"] for row, n in zip(rows, held, strict=True) if n == max(held)))

    def nearest(i: int) -> float:
        return -nearness(rows[i]["metrics"], [name for name, ok in rows[i]["claims"].items() if not ok])

    short = sorted((i for i in free if held[i] == max(held) - 1 and rows[i]["departure"] < best), key=nearest)
    return list(dict.fromkeys(ranked[:(top + 1) // 2] + short + ranked))[:top]


def _refine(where, results: list[dict[str, object]], seen: set[Reading], refine: tuple[int, int],
            durations: tuple[float, float], per_task: int) -> list[dict[str, object]]:
    """The refined rows (REFINE) after ``results`` (the default first, then the drawn and scanned ones);
    ``seen``: the readings evaluated already."""
    rounds, top = refine
    refined: set[int] = set()
    added: list[dict[str, object]] = []
    for n in range(rounds):
        rows = results + added
        best = _starts(rows, refined, top)
        refined.update(best)
        candidates = []
        for i in best:
            around = Reading(**rows[i]["params"])
            for reading in shrink(around) + steps(around, STEP_DECADES / 2 ** n):
                if reading not in seen:
                    seen.add(reading)
                    candidates.append((i - 1, reading))
        if not candidates:
            break
        evaluated = _evaluate(where, [r for _, r in candidates], durations, per_task, f"refinement {n + 1}")
        added += [{**row, "parent": parent} for (parent, _), row in zip(candidates, evaluated, strict=True)]
    return added


def run(budget: int = DEFAULT_BUDGET, seed: int = 0, workers: int | None = None, scheduler: str | None = None,
        durations: tuple[float, float] = (LONG, SHORT), per_task: int = READINGS_PER_TASK,
        space: str = "open", refine: tuple[int, int] = REFINE, scan: bool = True) -> dict[str, object]:
    """The default reading and ``budget`` drawn ones from ``space`` (readings.SPACES), as tasks of
    ``per_task`` readings on local processes or the Dask cluster at ``scheduler``
    (aofc_experiments.tasks), then, for a space with departures, the scan of readings.near and the
    ``refine`` rounds of REFINE: study.json's document. In ``readings`` the scan's readings (each
    with ``scan``) follow the drawn ones, and the refined ones follow those, each with the index of
    the reading it neighbours (``parent``). ``durations`` of LONG_RUNS and SHORT_RUNS [s],
    ``per_task``, ``refine`` and ``scan`` other than the defaults are for tests (the claims'
    thresholds are the paper's at LONG and SHORT)."""
    drawn = [Reading()] + draw(budget, seed, which=space)
    scanned = near() if space != "open" and scan else []
    with tasks.runner(scheduler, workers) as where:
        results = _evaluate(where, drawn + scanned, durations, per_task, "study")
        for row in results[len(drawn):]:
            row["scan"] = True
        if space != "open":
            results += _refine(where, results, set(drawn + scanned), refine, durations, per_task)
    return {"seed": seed, "budget": budget, "space": space, "durations_s": list(durations), "claims": list(NAMES),
            "default": results[0], "readings": results[1:]}


def ranked(document: dict[str, object]) -> list[tuple[int, dict[str, object]]]:
    """(index in ``readings``, reading) by claims reproduced, then by the smallest departure from
    the printed values, then by proposed ss_error."""
    return sorted(enumerate(document["readings"]), key=lambda item: _order(item[1]))


def _row(label: str, r: dict[str, object], names: tuple[str, ...]) -> str:
    p, m = r["params"], r["metrics"]
    params = " | ".join(markdown_cell(p[k]) for k in names)
    held = " | ".join("✓" if r["claims"][n] else "✗" for n in NAMES)
    cells = [m["proposed"]["ss_error"], m["proposed"]["rms_vs_nominal"], m["no_dc"]["extrema_per_half_period"],
             metrics.phi_ratio(m["proposed"])]
    return (f"| {label} | {sum(r['claims'].values())} | {markdown_cell(r['departure'])} | {params} | {held} | "
            + " | ".join(markdown_cell(v) for v in cells) + " |")


def _label(i: int, row: dict[str, object]) -> str:
    """Reading ``i`` of study.json's readings by its number (from 1), and where a refined one came from."""
    return f"reading {i + 1}" + (f", refined from {row['parent'] + 1}" if "parent" in row else "") \
        + (", scan" if "scan" in row else "")


def standing(document: dict[str, object]) -> dict[str, str]:
    """Per claim, where it holds: under the printed values (the default reading), under a reading
    of the open choices only (departure 0), only under a departure (the smallest one named), or
    in no reading of the study."""
    rows = document["readings"]
    out = {}
    for name in NAMES:
        found = first_held(name, document["default"]["claims"],
                           [(r["departure"], i, r["claims"]) for i, r in enumerate(rows)])
        if found is None:
            out[name] = "holds in no reading of this study"
        elif found[1] is None:
            out[name] = "holds under the printed values"
        elif found[0] == 0.0:
            out[name] = "holds under open choices only (the printed values kept)"
        else:
            smallest, i = found
            out[name] = f"needs a departure: the smallest, {smallest:.3g} decades, is {_label(i, rows[i])}"
    return out


def cell(text: str) -> str:
    """``text`` inside a markdown table's cell (its ``|`` escaped)."""
    return text.replace("|", "\\|")


def tally(document: dict[str, object]) -> tuple[int, int, int]:
    """study.json's readings as (drawn, scanned, refined)."""
    rows = document["readings"]
    scanned, refined = sum("scan" in r for r in rows), sum("parent" in r for r in rows)
    return len(rows) - scanned - refined, scanned, refined


def _claims(document: dict[str, object], readings: list[dict[str, object]]):
    """Per claim: the claim, the share of ``readings`` where it holds, and whether the default holds it."""
    for c in CLAIMS:
        yield c, sum(r["claims"][c.name] for r in readings) / len(readings), document["default"]["claims"][c.name]


def claims_summary(document: dict[str, object]) -> str:
    """The claims in a line each, as `rig study` prints them (study.md has the readings' table)."""
    where, readings = standing(document), study_figure.drawn(document)
    width = max(len(c.name) for c in CLAIMS)
    return "\n".join(f"{c.name:{width}s} {c.figure:9s} {'✓' if held else '✗'} printed values; holds in "
                     f"{100 * share:3.0f}% of the drawn readings; {where[c.name]}"
                     for c, share, held in _claims(document, readings))


def markdown(document: dict[str, object], top: int = 25) -> str:
    """study.md: how often each claim holds and where (printed values, open choices, a departure),
    then the readings ranked (the default among them; ``departure``: readings.departure)."""
    names, where = varied(document["space"]), standing(document)
    readings = study_figure.drawn(document)
    _, scanned, refined = tally(document)
    lines = [f"# Study of {SPACES[document['space']]}: {len(readings)} readings, seed {document['seed']}"
             + (f", a scan of {scanned} near the printed values" if scanned else "")
             + (f", and {refined} refined from the best of them" if refined else ""), "",
             "| claim | figure | rule | holds in (drawn readings) | default | where it holds |",
             "|---|---|---|---:|:---:|---|"]
    for c, share, held in _claims(document, readings):
        lines.append(f"| `{c.name}` | {c.figure} | {cell(c.rule)} | {100 * share:.0f}% | "
                     f"{'✓' if held else '✗'} | {where[c.name]} |")
    counts = [sum(r["claims"].values()) for r in readings]
    lines += ["", "Readings by claims reproduced: " + ", ".join(
        f"{n}: {counts.count(n)}" for n in range(len(NAMES), -1, -1) if counts.count(n)), "",
        f"## The {top} best readings, and the default", "",
        "Ranked by claims reproduced, then by the departure from the printed values (decades, plus one per "
        "named choice changed), then by proposed ss_error; \"3 (reading 41)\" is the third, the 41st of "
        "study.json's readings (\"refined from 7\": a neighbour of the 7th, shrunk toward the printed values or a "
        "compass step from it).", "",
        "| rank | claims | departure | " + " | ".join(names) + " | " + " | ".join(NAMES)
        + " | proposed ss_error | proposed rms_vs_nominal | no_dc extrema/half-period | proposed rms_phi_err/rms_phi |",
        "|---" * (3 + len(names) + len(NAMES) + 4) + "|",
        _row("default", document["default"], names)]
    lines += [_row(f"{rank + 1} ({_label(i, r)})", r, names) for rank, (i, r) in enumerate(ranked(document)[:top])]
    return "\n".join(lines) + "\n"


def write(document: dict[str, object], out: Path) -> tuple[str, list[Path]]:
    """study.json, study.md and study.png into ``out``, and the findings behind them
    (aofc_experiments.findings: findings.json, findings.png); returns study.md's text and the figures."""
    from . import findings

    out.mkdir(parents=True, exist_ok=True)
    safe = json_safe(document)
    (out / "study.json").write_text(json.dumps(safe, indent=1) + "\n")
    decay = findings.nn_decay()
    job = (list(PRESETS.values()), *document["durations_s"])  # ~27 s here: a bar of its own, counted in steps
    judged = tasks.Local(1).map(evaluate, [job], "the presets, for the findings", task_steps(job))[0]
    numbers = findings.summary(decay, PRESETS, dict(zip(PRESETS, judged, strict=True)))
    (out / "findings.json").write_text(json.dumps(numbers, indent=1) + "\n")
    text = markdown(safe) + findings.markdown(numbers)
    (out / "study.md").write_text(text)
    return text, [study_figure.draw(safe, out / "study.png"), study_figure.findings(decay, numbers, safe,
                                                                                     out / "findings.png")]
