"""The metrics every run reports, one definition each (docs/results.md, "Metrics").

A metric that the run cannot define (a steady state of a sine, a window past the end of a
short run) is NaN, written as null in JSON: an :class:`Undefined`, which says why.
"""
from __future__ import annotations

import math

import numpy as np

from rig_controllers import registry

from .trajectory import COLUMNS, PAPER_INTERNALS, Trajectory

PHI_TRACKING_KEYS = ("phi_ratio_low", "phi_ratio_high", "phi_ratio_off_edges",
                     "comp_ratio_low", "comp_ratio_high", "comp_ratio_off_edges", "comp_ratio")
"""The ratios of :func:`phi_tracking`, in the order it gives them."""
KEYS = ("rms_track", "rms_vs_nominal", "rms_model", "ss_error", "overshoot_pct", "extrema_per_half_period",
        "rms_phi", "rms_phi_err", *PHI_TRACKING_KEYS, "sat_fraction", "deadzone_fraction", "max_abs_u", "finite",
        "bounded")
STEADY_FRACTION = 0.1
"""The last 10% of each half-period counts as steady state."""
EXTREMUM_SWING = 0.01
"""[rad], how far y must fall back from a peak (or rise from a trough) for it to count as a
turn: 1% of the 1-rad command, 25 counts of the 16000-count encoder."""
BAND_SPLIT_RAD_S = 5.0
"""[rad/s] where the Φ-tracking ratios split the spectrum: the bandwidth of the collapsed NN of the
printed gains (a fixed filter of Φ, 4.8 rad/s; docs/study.md), above which most of Φ's energy lies."""
EDGE_WINDOW_S = 0.02
"""[s] after each edge of y_d that the ``_off_edges`` ratios leave out: the spike of Φ there, where
∂Φ/∂u ≈ 2 (condition (18) fails), has decayed within 20 ms."""


class Undefined(float):
    """NaN, for a metric the run cannot define, with the reason (what `rig sim` prints after null)."""

    reason: str

    def __new__(cls, reason: str) -> "Undefined":
        value = super().__new__(cls, math.nan)
        value.reason = reason
        return value


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else Undefined("no samples")


def edges(traj: Trajectory) -> list[tuple[float, float]]:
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
    stretches = edges(traj)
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
    for a, b in edges(traj):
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


def band(x: np.ndarray, dt: float, low: bool) -> np.ndarray:
    """The part of ``x`` below (``low``) or at and above BAND_SPLIT_RAD_S, split by the DFT of the
    whole run: zero-phase, so that the parts add up to ``x``."""
    spectrum = np.fft.rfft(x)
    below = 2.0 * math.pi * np.fft.rfftfreq(len(x), dt) < BAND_SPLIT_RAD_S
    return np.fft.irfft(np.where(below == low, spectrum, 0.0), len(x))


def off_edges(traj: Trajectory) -> np.ndarray:
    """The samples that are not within EDGE_WINDOW_S after an edge of y_d."""
    t = traj["t"]
    keep = np.ones(len(t), dtype=bool)
    for start, _ in edges(traj):
        keep &= ~((t >= start - 1e-9) & (t < start + EDGE_WINDOW_S - 1e-9))
    return keep


NO_PART = 1e-9
"""A band of Φ whose RMS is below this fraction of RMS(Φ) has nothing to track (the DFT's rounding)."""


def ratio(phi: np.ndarray, estimate: np.ndarray, whole: np.ndarray | None = None) -> float:
    """RMS(Φ − estimate)/RMS(Φ): 0 for an estimate that tracks Φ exactly, 1 for none at all;
    undefined where Φ (a part of ``whole``, the run's Φ) is next to nothing."""
    size = rms(phi)
    if not size > NO_PART * rms(phi if whole is None else whole):
        return Undefined("Φ has no part there") if math.isfinite(size) else math.nan
    return rms(phi - estimate) / size


def phi_tracking(traj: Trajectory) -> dict[str, float]:
    """Where Φ is tracked (Fig. 12b), by u_nn (``phi_``) and by the whole compensation of (16),
    u_nn − u_dc (``comp_``): the ratio below and above BAND_SPLIT_RAD_S, and over the run without
    the EDGE_WINDOW_S after each edge; ``comp_ratio`` over the whole run (for u_nn that is
    rms_phi_err/rms_phi)."""
    phi, dt, calm = traj["phi"], traj.scenario.controller.dt, off_edges(traj)
    compensation = traj["u_nn"] - traj["u_dc"]
    values: dict[str, float] = {}
    for name, estimate in (("phi", traj["u_nn"]), ("comp", compensation)):
        for part, low in (("_low", True), ("_high", False)):
            values[f"{name}_ratio{part}"] = ratio(band(phi, dt, low), band(estimate, dt, low), phi)
        values[f"{name}_ratio_off_edges"] = ratio(phi[calm], estimate[calm])
    return {**values, "comp_ratio": ratio(phi, compensation)}


BOUND = 10.0
"""A run stays bounded when max |y| ≤ BOUND × the reference amplitude (10 rad for the 1-rad
square wave: ten times the command, far beyond any overshoot of a loop that still works); one
that is finite and not bounded diverged."""


def bounded(traj: Trajectory) -> bool:
    """The run is finite and max |y| ≤ BOUND × its reference's amplitude."""
    y = traj["y"]
    limit = BOUND * traj.scenario.reference.amplitude
    return bool(np.all(np.isfinite(y)) and np.max(np.abs(y), initial=0.0) <= limit)


def compute(traj: Trajectory, nominal: Trajectory | None) -> dict[str, float | bool]:
    """All metrics of a run; ``nominal`` is the nominal loop under the same reference."""
    y, u = traj["y"], traj["u"]
    act = traj.scenario.actuator
    missing = absent(traj)
    finite = bool(all(np.all(np.isfinite(traj[c])) for c in COLUMNS if c not in missing))
    values = {
        "rms_track": rms(traj["y_d"] - y),
        "rms_vs_nominal": rms(y - _at(traj["t"], nominal)) if nominal is not None else Undefined("no nominal run"),
        "rms_model": rms(traj["y_m"] - y),
        "ss_error": ss_error(traj),
        "overshoot_pct": overshoot_pct(traj),
        "extrema_per_half_period": extrema_per_half_period(traj),
        "rms_phi": rms(traj["phi"]),
        "rms_phi_err": rms(traj["phi"] - traj["u_nn"]),
        **phi_tracking(traj),
        "sat_fraction": float(np.mean(np.abs(u) - act.dead_zone > act.u_lim)),
        "deadzone_fraction": float(np.mean(np.abs(u) <= act.dead_zone)),
        "max_abs_u": float(np.max(np.abs(u))),
        "finite": finite,
        "bounded": finite and bounded(traj),
    }
    for key, needs in NEEDS.items():
        lacking = [c for c in needs if c in missing]
        if lacking:
            values[key] = Undefined(f"controller {traj.scenario.hosted.name} has no {', '.join(lacking)}")
    return {key: Undefined("a signal of the run is not finite") if _unexplained(value) else value
            for key, value in values.items()}


NEEDS = {"rms_model": ("y_m",), "rms_phi_err": ("u_nn",),
         **{key: ("u_nn",) if key.startswith("phi_") else ("u_nn", "u_dc") for key in PHI_TRACKING_KEYS}}
"""The metrics that read internals of the paper's controller: undefined for a controller without them."""


def absent(traj: Trajectory) -> set[str]:
    """The columns of PAPER_INTERNALS the run's controller does not have (NaN by design)."""
    hosted = traj.scenario.hosted
    return set() if hosted is None else set(PAPER_INTERNALS) - set(registry.find(hosted.name).INTERNALS)


def phi_ratio(report: dict[str, object]) -> float | None:
    """rms_phi_err/rms_phi of a computed report (Fig. 12b's claim), None where either is undefined
    (a study.json's None) or rms_phi is zero."""
    err, phi = report["rms_phi_err"], report["rms_phi"]
    return err / phi if err is not None and phi else None


def _unexplained(value: object) -> bool:
    """A NaN or infinity from the signals themselves, not a metric the run cannot define."""
    return isinstance(value, float) and not math.isfinite(value) and not isinstance(value, Undefined)
