"""The claims of Section V that `rig study` judges: each a named boolean over one reading's
metrics per scenario, its threshold a named constant here, and the durations of the runs
they are judged on."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, TypeVar

LONG, SHORT = 40.0, 20.0
"""[s] of the 1-rad runs (Figs. 11-13: long enough for no_dc to diverge or settle into its
oscillation) and of the 3-rad runs (Fig. 14)."""
LONG_RUNS, SHORT_RUNS = ("proposed", "no_nn", "no_dc"), ("large_ch", "large_no_ch")
RUNS = ("baseline",) + LONG_RUNS + SHORT_RUNS

SS_IMPROVEMENT = 3.0
"""ss_improvement: baseline ss_error ≥ this × proposed ss_error (Fig. 11)."""
NEAR_NOMINAL_RAD = 0.1
"""near_nominal: proposed rms_vs_nominal ≤ this [rad] (Fig. 11b)."""
NN_TRACKS_PHI = 0.7
"""nn_tracks_phi: proposed rms_phi_err ≤ this × rms_phi (Fig. 12b)."""
NO_NN_MODEL_GAP = 2.0
"""no_nn_model_gap: no_nn rms_model ≥ this × proposed rms_model (Fig. 13a)."""
BOUND_Y_RAD, BOUND_U_V = 10.0, 10.0
"""no_dc_bounded_oscillatory: max |y| ≤ BOUND_Y_RAD and max |u| ≤ BOUND_U_V over LONG (Fig. 13b)."""
OSCILLATION_RATIO = 2.0
"""no_dc_bounded_oscillatory: no_dc has at least this × proposed's extrema_per_half_period."""
HEDGE_NEEDED = 5.0
"""hedge_needed: large_no_ch rms_model ≥ this × large_ch rms_model (Fig. 14)."""
CH_TRACKS_MODEL_RAD = 0.15
"""ch_tracks_model: large_ch rms_model ≤ this [rad] (Fig. 14b)."""

Reports = dict[str, dict[str, object]]
T = TypeVar("T")


def _bounded(r: dict[str, object]) -> bool:
    return bool(r["finite"]) and r["max_abs_y"] <= BOUND_Y_RAD and r["max_abs_u"] <= BOUND_U_V


@dataclass(frozen=True)
class Claim:
    """A claim: ``holds`` judges it; ``margin`` says how near it is to holding, as the ratio of the
    rule's two sides (1 on the threshold, above 1 where it holds; the study's refinement starts
    from the readings nearest a claim they miss)."""

    name: str
    figure: str
    rule: str
    holds: Callable[[Reports], bool]
    margin: Callable[[Reports], float]


def _no_dc_margin(m: Reports) -> float:
    r, p = m["no_dc"], m["proposed"]
    if not r["finite"]:
        return 0.0
    return min(BOUND_Y_RAD / r["max_abs_y"], BOUND_U_V / r["max_abs_u"],
               r["extrema_per_half_period"] / (OSCILLATION_RATIO * p["extrema_per_half_period"]))


CLAIMS = (
    Claim("ss_improvement", "Fig. 11", f"baseline ss_error ≥ {SS_IMPROVEMENT:g} × proposed",
          lambda m: m["baseline"]["ss_error"] >= SS_IMPROVEMENT * m["proposed"]["ss_error"],
          lambda m: m["baseline"]["ss_error"] / (SS_IMPROVEMENT * m["proposed"]["ss_error"])),
    Claim("near_nominal", "Fig. 11b", f"proposed rms_vs_nominal ≤ {NEAR_NOMINAL_RAD:g} rad",
          lambda m: m["proposed"]["rms_vs_nominal"] <= NEAR_NOMINAL_RAD,
          lambda m: NEAR_NOMINAL_RAD / m["proposed"]["rms_vs_nominal"]),
    Claim("nn_tracks_phi", "Fig. 12b", f"proposed rms_phi_err ≤ {NN_TRACKS_PHI:g} × rms_phi",
          lambda m: m["proposed"]["rms_phi_err"] <= NN_TRACKS_PHI * m["proposed"]["rms_phi"],
          lambda m: NN_TRACKS_PHI * m["proposed"]["rms_phi"] / m["proposed"]["rms_phi_err"]),
    Claim("no_nn_model_gap", "Fig. 13a", f"no_nn rms_model ≥ {NO_NN_MODEL_GAP:g} × proposed",
          lambda m: m["no_nn"]["rms_model"] >= NO_NN_MODEL_GAP * m["proposed"]["rms_model"],
          lambda m: m["no_nn"]["rms_model"] / (NO_NN_MODEL_GAP * m["proposed"]["rms_model"])),
    Claim("no_dc_bounded_oscillatory", "Fig. 13b",
          f"no_dc max |y| ≤ {BOUND_Y_RAD:g} rad and max |u| ≤ {BOUND_U_V:g} V over {LONG:g} s, and "
          f"extrema_per_half_period ≥ {OSCILLATION_RATIO:g} × proposed",
          lambda m: _bounded(m["no_dc"]) and m["no_dc"]["extrema_per_half_period"]
          >= OSCILLATION_RATIO * m["proposed"]["extrema_per_half_period"],
          _no_dc_margin),
    Claim("hedge_needed", "Fig. 14", f"large_no_ch rms_model ≥ {HEDGE_NEEDED:g} × large_ch",
          lambda m: m["large_no_ch"]["rms_model"] >= HEDGE_NEEDED * m["large_ch"]["rms_model"],
          lambda m: m["large_no_ch"]["rms_model"] / (HEDGE_NEEDED * m["large_ch"]["rms_model"])),
    Claim("ch_tracks_model", "Fig. 14b", f"large_ch rms_model ≤ {CH_TRACKS_MODEL_RAD:g} rad",
          lambda m: m["large_ch"]["rms_model"] <= CH_TRACKS_MODEL_RAD,
          lambda m: CH_TRACKS_MODEL_RAD / m["large_ch"]["rms_model"]),
)
NAMES = tuple(c.name for c in CLAIMS)


def nearness(reports: Reports, missed: list[str]) -> float:
    """How near one reading is to holding the claims it misses: the smallest margin among them
    (0 where a metric is undefined or infinite)."""
    margins = []
    for c in CLAIMS:
        if c.name in missed:
            try:
                value = float(c.margin(reports))
            except (TypeError, ZeroDivisionError):  # a metric None (undefined) or zero
                value = 0.0
            margins.append(value if math.isfinite(value) else 0.0)
    return min(margins, default=math.inf)


def first_held(claim: str, default: dict[str, bool], others: list[tuple[float, T, dict[str, bool]]]) \
        -> tuple[float, T | None] | None:
    """Where ``claim`` holds nearest the printed values: (0.0, None) if under the printed values
    (``default``: the default reading's claims), else the smallest (departure, key) of ``others``
    ((departure, key, claims) per reading) that holds it; None if none does."""
    if default[claim]:
        return 0.0, None
    return min(((departure, key) for departure, key, held in others if held[claim]), default=None,
               key=lambda pair: pair[0])


def judge(reports: Reports) -> dict[str, bool]:
    """Each claim of CLAIMS on one reading's metrics (per scenario of RUNS); a claim on an
    undefined (NaN) metric does not hold."""
    return {c.name: bool(c.holds(reports)) for c in CLAIMS}
