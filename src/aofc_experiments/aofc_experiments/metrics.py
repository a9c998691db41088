"""The metrics every run reports, one definition each (docs/results.md, "Metrics").

A metric that the run cannot define (a steady state of a sine, a window past the end of a
short run) is NaN, written as null in JSON: an :class:`Undefined`, which says why.
"""
from __future__ import annotations

import math

import numpy as np

from .trajectory import COLUMNS, Trajectory

KEYS = ("rms_track", "rms_vs_nominal", "rms_model", "ss_error", "overshoot_pct", "extrema_per_half_period",
        "rms_phi", "rms_phi_err", "sat_fraction", "deadzone_fraction", "max_abs_u", "finite")
STEADY_FRACTION = 0.1
"""The last 10% of each half-period counts as steady state."""
EXTREMUM_SWING = 0.01
"""[rad], how far y must fall back from a peak (or rise from a trough) for it to count as a
turn: 1% of the 1-rad command, 25 counts of the 16000-count encoder."""


class Undefined(float):
    """NaN, for a metric the run cannot define, with the reason (what `rig sim` prints after null)."""

    reason: str

    def __new__(cls, reason: str) -> "Undefined":
        value = super().__new__(cls, math.nan)
        value.reason = reason
        return value


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else Undefined("no samples")


def _edges(traj: Trajectory) -> list[tuple[float, float]]:
    """(start, end) [s] of each constant stretch of y_d that follows a jump and begins within
    the run (the last one may be cut short by the end of the run)."""
    ref = traj.scenario.reference
    t_end = traj["t"][-1] + traj.scenario.controller.dt
    if ref.shape == "step":
        return [(ref.start, t_end)]
    h = ref.half_period
    if h is None:
        return []
    n = int(math.ceil((t_end - ref.start) / h - 1e-9))
    return [(ref.start + j * h, min(ref.start + (j + 1) * h, t_end)) for j in range(n)]


def ss_error(traj: Trajectory) -> float:
    """Mean |y_d − y| over the last 10% of every half-period after the first period of a
    square wave (of the run, for a step); NaN for the other shapes or a run too short."""
    t, err = traj["t"], np.abs(traj["y_d"] - traj["y"])
    ref = traj.scenario.reference
    if ref.shape not in ("square", "step"):
        return Undefined(f"a {ref.shape} reference has no steady state")
    stretches = _edges(traj)
    if ref.shape == "square":
        h = ref.half_period
        stretches = [(a, b) for a, b in stretches
                     if a >= ref.start + 2.0 * h - 1e-9 and b >= a + h - 1e-9]
    masks = [(t >= b - STEADY_FRACTION * (b - a) - 1e-9) & (t < b - 1e-9) for a, b in stretches]
    values = [float(np.mean(err[m])) for m in masks if m.any()]
    if not values:
        return Undefined("run shorter than one reference period plus a half-period" if ref.shape == "square"
                         else "run ends before the step")
    return float(np.mean(values))


def overshoot_pct(traj: Trajectory) -> float:
    """Mean over the jumps of y_d of the peak excursion of y beyond the new level, in % of the
    jump (0 when y does not pass the level). The first edge of a square wave, from the
    initial rest, jumps by the amplitude; later edges by twice the amplitude."""
    t, y, yd = traj["t"], traj["y"], traj["y_d"]
    ref = traj.scenario.reference
    values = []
    for a, b in _edges(traj):
        m = (t >= a - 1e-9) & (t < b - 1e-9)
        if not m.any():
            continue
        target = yd[m][0]
        before = yd[t < a - 1e-9]
        previous = before[-1] if len(before) else ref.offset
        jump = target - previous
        if jump == 0.0:
            continue
        excursion = np.max((y[m] - target) * math.copysign(1.0, jump))
        values.append(100.0 * max(0.0, float(excursion)) / abs(jump))
    return float(np.mean(values)) if values else Undefined("no jump of the reference within the run")


def turns(y: np.ndarray, swing: float) -> list[int]:
    """Indices of the extremes of y from which it then moves back by at least ``swing`` (a
    zig-zag filter: smaller wiggles are not turns); the start of y is not a turn."""
    values = y.tolist()
    found: list[int] = []
    direction, hi, lo = 0, 0, 0
    for i, v in enumerate(values):
        if v > values[hi]:
            hi = i
        if v < values[lo]:
            lo = i
        if direction >= 0 and values[hi] - v >= swing:
            if direction > 0:
                found.append(hi)
            direction, lo = -1, i
        elif direction <= 0 and v - values[lo] >= swing:
            if direction < 0:
                found.append(lo)
            direction, hi = 1, i
    return found


def extrema_per_half_period(traj: Trajectory) -> float:
    """Turns of y (:func:`turns` with EXTREMUM_SWING) per half-period of a square wave, counted
    over whole half-periods from the middle of the one after the first period, so that each
    holds one edge of y_d: 1 for a loop that settles on each level (its turn at the next
    edge), more for one that oscillates (Fig. 13b)."""
    t, y = traj["t"], traj["y"]
    ref = traj.scenario.reference
    if ref.shape != "square":
        return Undefined(f"a {ref.shape} reference has no half-periods")
    h = ref.half_period
    start = ref.start + 2.5 * h
    count = math.floor((t[-1] + traj.scenario.controller.dt - start) / h + 1e-9)
    if count < 1:
        return Undefined("run shorter than one reference period plus two half-periods")
    if not np.all(np.isfinite(y)):
        return math.nan
    at = t[turns(y, EXTREMUM_SWING)]
    return int(np.count_nonzero((at >= start - 1e-9) & (at < start + count * h - 1e-9))) / count


def _at(t: np.ndarray, nominal: Trajectory) -> np.ndarray:
    """The nominal output at the run's sample times: the same samples on the same grid, and
    interpolated where a realtime run has lost some (its times are the wall clock's)."""
    return np.interp(t, nominal["t"], nominal["y"])


def compute(traj: Trajectory, nominal: Trajectory | None) -> dict[str, float | bool]:
    """All metrics of a run; ``nominal`` is the nominal loop under the same reference."""
    y, u = traj["y"], traj["u"]
    act = traj.scenario.actuator
    finite = bool(all(np.all(np.isfinite(traj[c])) for c in COLUMNS))
    values = {
        "rms_track": rms(traj["y_d"] - y),
        "rms_vs_nominal": rms(y - _at(traj["t"], nominal)) if nominal is not None else Undefined("no nominal run"),
        "rms_model": rms(traj["y_m"] - y),
        "ss_error": ss_error(traj),
        "overshoot_pct": overshoot_pct(traj),
        "extrema_per_half_period": extrema_per_half_period(traj),
        "rms_phi": rms(traj["phi"]),
        "rms_phi_err": rms(traj["phi"] - traj["u_nn"]),
        "sat_fraction": float(np.mean(np.abs(u) - act.dead_zone > act.u_lim)),
        "deadzone_fraction": float(np.mean(np.abs(u) <= act.dead_zone)),
        "max_abs_u": float(np.max(np.abs(u))),
        "finite": finite,
    }
    return {key: Undefined("a signal of the run is not finite") if _unexplained(value) else value
            for key, value in values.items()}


def _unexplained(value: object) -> bool:
    """A NaN or infinity from the signals themselves, not a metric the run cannot define."""
    return isinstance(value, float) and not math.isfinite(value) and not isinstance(value, Undefined)
