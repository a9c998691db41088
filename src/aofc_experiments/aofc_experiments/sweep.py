"""`rig sweep`: the baseline and the proposed scheme, headless, over random plant variations.

Each run draws one rig (inertias, stiffness, friction, dead zone and amplifier limit within
``Ranges``) and runs both schemes on it, so the two distributions are paired. The controller
is not told: its plant model (36) and its saturation estimate û_lim stay the paper's.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from . import closed_loop, metrics, scenarios, tasks
from .report import json_safe, markdown_cell

SCHEMES = ("baseline", "proposed")
BOUND = metrics.BOUND


@dataclass(frozen=True)
class Ranges:
    """The plant variations, drawn uniformly and independently per run.

    inertia: factor on each J_i, drawn per disk (±20%).
    stiffness: factor on the shaft stiffness K (±20%).
    friction: factor on T_c, T_s and σ2 together (×0.5–2), drawn log-uniformly so that
        halving and doubling are equally likely.
    dead_zone: the amplifier's dead zone u_d [V] (0–0.2).
    u_lim: the amplifier's saturation level [V] (0.8–2).
    """

    inertia: tuple[float, float] = (0.8, 1.2)
    stiffness: tuple[float, float] = (0.8, 1.2)
    friction: tuple[float, float] = (0.5, 2.0)
    dead_zone: tuple[float, float] = (0.0, 0.2)
    u_lim: tuple[float, float] = (0.8, 2.0)


@dataclass(frozen=True)
class Variation:
    """One drawn rig: the factors and levels applied to the paper's."""

    index: int
    J1: float
    J2: float
    J3: float
    K: float
    friction: float
    dead_zone: float
    u_lim: float

    def scenario(self, scheme: str) -> scenarios.Scenario:
        """The scenario of a scheme of SCHEMES on this rig, or of a hosted controller ``scheme`` (on the
        proposed scenario's rig)."""
        base = scenarios.get(scheme) if scheme in SCHEMES else scenarios.with_controller(scenarios.get("proposed"),
                                                                                          scheme)
        p, f = base.plant, self.friction
        plant = replace(p, J1=p.J1 * self.J1, J2=p.J2 * self.J2, J3=p.J3 * self.J3, K=p.K * self.K,
                        T_c=p.T_c * f, T_s=p.T_s * f, sigma_2=p.sigma_2 * f)
        actuator = replace(base.actuator, dead_zone=self.dead_zone, u_lim=self.u_lim)
        return replace(base, name=f"{scheme}#{self.index}", plant=plant, actuator=actuator)


def variations(runs: int, seed: int, ranges: Ranges = Ranges()) -> list[Variation]:
    """``runs`` rigs drawn from ``ranges``: a pure function of the seed."""
    rng = np.random.default_rng(seed)
    draw = lambda bounds, n=runs: rng.uniform(*bounds, n)  # noqa: E731
    inertia = draw(ranges.inertia, (runs, 3))
    stiffness, dead_zone, u_lim = draw(ranges.stiffness), draw(ranges.dead_zone), draw(ranges.u_lim)
    friction = np.exp(draw(tuple(math.log(b) for b in ranges.friction)))
    return [Variation(i, *map(float, inertia[i]), float(stiffness[i]), float(friction[i]), float(dead_zone[i]),
                      float(u_lim[i])) for i in range(runs)]


def _run_batch(job: tuple[str, list[Variation], float]) -> list[dict[str, object]]:
    """One scheme on a batch of rigs: a metrics row per rig."""
    scheme, batch, duration = job
    nominal = closed_loop.run(batch[0].scenario(scheme).nominal_counterpart(), duration)
    rows = []
    if scheme in SCHEMES:
        runs = closed_loop.run_batch([v.scenario(scheme) for v in batch], duration, advance=tasks.advance)
    else:  # a hosted controller: no batched loop of its own, one run after another
        runs = [closed_loop.run(v.scenario(scheme), duration) for v in batch]
        tasks.advance(closed_loop.batch_steps([v.scenario(scheme) for v in batch], duration) * len(batch))
    for variation, traj in zip(batch, runs, strict=True):
        report = metrics.compute(traj, nominal)
        rows.append({"scheme": scheme, **asdict(variation), **report})
    return rows


def run(runs: int, seed: int = 0, duration: float = scenarios.DEFAULT_DURATION,
        workers: int | None = None, scheduler: str | None = None,
        controllers: tuple[str, ...] = ()) -> list[dict[str, object]]:
    """Both schemes on ``runs`` drawn rigs, as batches on arrays (closed_loop.run_batch), one
    batch per slot: ``workers`` (default: the local cores, or the threads of the Dask cluster at
    ``scheduler``, where the batches then run; aofc_experiments.tasks), and each hosted controller of
    ``controllers`` too (a scheme of its name; its runs one after another). One row per (rig, scheme),
    sorted by rig then scheme."""
    drawn = variations(runs, seed)
    schemes = (*SCHEMES, *(c for c in dict.fromkeys(controllers) if c not in SCHEMES))
    for controller in schemes[len(SCHEMES):]:
        scenarios.with_controller(scenarios.get("proposed"), controller)  # refused before anything runs
    with tasks.runner(scheduler, workers) as where:
        size = math.ceil(runs * len(schemes) / (workers or where.slots))
        jobs = [(scheme, drawn[i:i + size], duration) for scheme in reversed(schemes) for i in range(0, runs, size)]
        batches = where.map(_run_batch, jobs, f"sweep on {where.description}",
                            sum(closed_loop.batch_steps([v.scenario(s) for v in b], d) * (1 if s in SCHEMES else len(b))
                                for s, b, d in jobs))
    results = [row for batch in batches for row in batch]
    return sorted(results, key=lambda r: (r["index"], schemes.index(r["scheme"])))


def _quantiles(values: list[float]) -> tuple[float, float, float]:
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return math.nan, math.nan, math.nan
    return tuple(float(q) for q in np.quantile(finite, (0.5, 0.9, 1.0)))


def summary(rows: list[dict[str, object]]) -> dict[str, dict[str, float]]:
    """Per scheme: the fraction of runs finite and bounded, and the median, 90th percentile
    and maximum of ss_error and rms_model over the bounded runs."""
    result = {}
    for scheme in dict.fromkeys(r["scheme"] for r in rows):
        mine = [r for r in rows if r["scheme"] == scheme]
        bounded = [r for r in mine if r["bounded"]]
        entry = {"runs": len(mine), "finite_fraction": float(np.mean([r["finite"] for r in mine])),
                 "bounded_fraction": len(bounded) / len(mine)}
        for key in ("ss_error", "rms_model"):
            entry[f"{key}_median"], entry[f"{key}_p90"], entry[f"{key}_max"] = _quantiles([r[key] for r in bounded])
        result[scheme] = entry
    return result


def table(stats: dict[str, dict[str, float]]) -> str:
    """The summary as a markdown table."""
    lines = ["| scheme | runs | finite | bounded | ss_error median / p90 / max [rad] | "
             "rms_model median / p90 / max [rad] |", "|---|---:|---:|---:|---:|---:|"]
    for scheme, s in stats.items():
        cells = [" / ".join(markdown_cell(s[f"{key}_{q}"]) for q in ("median", "p90", "max"))
                 for key in ("ss_error", "rms_model")]
        lines.append(f"| {scheme} | {s['runs']} | {100 * s['finite_fraction']:.0f}% | "
                     f"{100 * s['bounded_fraction']:.0f}% | {cells[0]} | {cells[1]} |")
    return "\n".join(lines) + "\n"


def write(rows: list[dict[str, object]], out: Path, seed: int) -> tuple[str, Path]:
    """``sweep.json`` (every run), ``sweep.md`` (the summary) and ``sweep.png`` into ``out``;
    returns the table and the plot's path."""
    from . import plots

    out.mkdir(parents=True, exist_ok=True)
    stats = summary(rows)
    text = table(stats)
    document = {"seed": seed, "ranges": asdict(Ranges()), "bound": BOUND,
                "summary": stats, "runs": rows}
    (out / "sweep.json").write_text(json.dumps(json_safe(document), indent=1) + "\n")
    (out / "sweep.md").write_text(f"Plant sweep, {stats[SCHEMES[0]]['runs']} rigs, seed {seed}\n\n{text}")
    return text, plots.sweep(rows, out / "sweep.png")
