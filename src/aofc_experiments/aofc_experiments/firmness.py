"""How firm a run's numbers are: whether they depend on rounding (a chaotic or diverging loop),
and if so their spread, so that a table can say which digits mean something.

Rounding differs between machines (the same `no_dc` gave ss_error 7.351 on one and 4.579 on
another); a nudge of the reference by NUDGE_RAD, far below any physical effect, stands in for it.
A converging run moves by about as much as the nudge (≤ 5e-11 relative, measured on every
Section V scenario); a chaotic one by O(1) (no_dc: 0.84). FIRM_REL sits between the two.
"""
from __future__ import annotations

import pickle
import sys
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from . import closed_loop, metrics
from .scenarios import Scenario

NUDGE_RAD = 1e-12
"""[rad] added to the reference's offset: a few roundings of a 1-rad signal."""
NUDGES = 5
"""Nudged runs (k · NUDGE_RAD, k = 1..NUDGES) whose range gives a rounding-dependent run's spread."""
FIRM_REL = 1e-6
"""A run is firm when one nudge moves each of KEYS by at most this fraction of itself."""
KEYS = ("ss_error", "rms_track", "rms_vs_nominal", "rms_model", "rms_phi_err", "max_abs_u")
"""The continuous metrics compared (counts of samples or turns step by one sample, whatever the loop)."""


@dataclass(frozen=True)
class Firmness:
    firm: bool
    spread: dict[str, tuple[float, float]]
    """Per key of KEYS, (min, max) over the run and its NUDGES nudged copies (empty when firm)."""


def _nudged(scenario: Scenario, k: int) -> Scenario:
    ref = scenario.reference
    return replace(scenario, reference=replace(ref, offset=ref.offset + k * NUDGE_RAD))


def probe(scenario: Scenario, report: dict[str, object], duration: float | None = None,
          progress: Callable[[int], None] | None = None) -> Firmness:
    """Whether ``scenario``, whose run of ``duration`` [s] (default: the scenario's) gave ``report``
    (NaN as NaN or None), is firm, from headless runs of its nudged copies; ``progress(steps)``
    is called every closed_loop.ADVANCE_EVERY steps of them with the steps done so far."""
    nominal = None if scenario.nominal else closed_loop.run(scenario.nominal_counterpart(), duration)
    done = [0]

    def step(*_) -> None:
        done[0] += 1
        if done[0] % closed_loop.ADVANCE_EVERY == 0:
            progress(done[0])

    def measure(k: int) -> dict[str, float]:
        with np.errstate(over="ignore", invalid="ignore"):
            traj = closed_loop.run(_nudged(scenario, k), duration, observe=None if progress is None else step)
            return metrics.compute(traj, traj if nominal is None else nominal)

    def value(r: dict[str, object], key: str) -> float:
        return float("nan") if r[key] is None else float(r[key])

    def same(a: float, b: float) -> bool:
        if np.isfinite(a) or np.isfinite(b):
            return bool(abs(a - b) <= FIRM_REL * abs(a))
        return True  # both undefined

    first = measure(1)
    if all(same(value(report, k), value(first, k)) for k in KEYS):
        return Firmness(True, {})
    runs = [report, first, *(measure(k) for k in range(2, NUDGES + 1))]
    spread = {}
    for key in KEYS:
        finite = [v for v in (value(r, key) for r in runs) if np.isfinite(v)]
        spread[key] = (min(finite), max(finite)) if finite else (float("nan"), float("nan"))
    return Firmness(False, spread)


def main() -> None:
    """``python -m aofc_experiments.firmness``: :func:`probe` of the pickled (scenario, report,
    duration) on stdin, its (firm, spread) pickled to stdout (plain values: this module is __main__
    here, its Firmness would not unpickle elsewhere). `rig paper` checks each run so, in a process of
    its own, while the next scenario runs."""
    scenario, report, duration = pickle.load(sys.stdin.buffer)
    found = probe(scenario, report, duration)
    pickle.dump((found.firm, found.spread), sys.stdout.buffer)


if __name__ == "__main__":
    main()
