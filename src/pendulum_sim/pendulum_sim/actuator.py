"""Motor amplifier nonlinearity g(u), Fig. 8: dead zone ±0.1 V, then saturation at 1.2 V.

Optional elements, for testing the paper's claim that the scheme handles "dead zone,
backlash, hysteresis and saturation": a slew-rate limit, backlash (play operator) and
Prandtl–Ishlinskii hysteresis. The signal path is

    u → rate limit → backlash → hysteresis → dead zone → saturation → g(u)

Elements with memory keep it in :class:`ActuatorState`; :func:`apply` is pure.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rig_common.schema import param, parameter_set

HARDWARE = "amplifier characteristic (hardware)"


@dataclass(frozen=True)
@parameter_set
class ActuatorParams:
    """Amplifier characteristic g(u) [V → V], Section V / Fig. 8, plus elements not in the paper.

    The dead zone has the continuous form g = u − sgn(u)·u_d outside the band (slope 1), so
    that g is Lipschitz as the fixed-point condition (18) needs; ĝ(u) of the hedge uses the
    same u_lim. Backlash is a play operator (the output holds while the input reverses
    through a band of 2·backlash). Hysteresis is a Prandtl–Ishlinskii operator of
    ``hysteresis_plays`` equally weighted play operators with thresholds evenly spread over
    [0, hysteresis]: slope 1 far from a reversal, so the loop is a pure hysteresis, not a gain
    change. hysteresis_plays = 5: the branches are then piecewise linear with 5 slopes, close
    to a smooth loop at 5 cheap operations per sample.
    """

    dead_zone: float = param(0.1, f"dead-zone half-width u_d (Fig. 8: 0.1; 0: none), {HARDWARE}", "V",
                             ge=0.0, le=10.0, read_only=True)
    u_lim: float = param(1.2, f"output saturation u_lim (Fig. 8: 1.2), {HARDWARE}", "V", gt=0.0, le=100.0,
                         read_only=True)
    rate_limit: float = param(0.0, f"slew-rate limit of the input, 0 = off (not in the paper), {HARDWARE}",
                              "V/s", ge=0.0, read_only=True)
    backlash: float = param(0.0, f"backlash half-width, 0 = off (not in the paper), {HARDWARE}", "V",
                            ge=0.0, le=10.0, read_only=True)
    hysteresis: float = param(0.0, f"largest Prandtl-Ishlinskii threshold, 0 = off (not in the paper), "
                              f"{HARDWARE}", "V", ge=0.0, le=10.0, read_only=True)
    hysteresis_plays: int = param(5, "play operators in the hysteresis", ge=1, le=100, read_only=True)
    dt: float = param(0.001, "period between samples (for the rate limit)", "s", ge=1e-5, le=1.0, read_only=True)

    def __post_init__(self) -> None:
        if self.u_lim <= self.dead_zone:
            raise ValueError(f"ActuatorParams.u_lim must be a finite number > dead_zone ({self.dead_zone!r}), "
                             f"got {self.u_lim!r}")

    @property
    def has_memory(self) -> bool:
        return self.rate_limit > 0.0 or self.backlash > 0.0 or self.hysteresis > 0.0

    def thresholds(self) -> tuple[float, ...]:
        n = self.hysteresis_plays
        return tuple(self.hysteresis * (i + 1) / n for i in range(n))


class ActuatorState(NamedTuple):
    """Memory of the optional elements: last rate-limited input, backlash output and
    the outputs of the hysteresis play operators [V]."""

    slewed: float = 0.0
    backlash_out: float = 0.0
    plays: tuple[float, ...] = ()


class ActuatorOutput(NamedTuple):
    applied: float
    """g(u) [V]."""
    rejected: bool
    """True when u was not finite; then g(u) = 0 and the memory is unchanged."""


def dead_zone_saturation(u: float, dead_zone: float, u_lim: float) -> float:
    """The static characteristic of Fig. 8 [V]."""
    magnitude = abs(u) - dead_zone
    if magnitude <= 0.0:
        return 0.0
    return math.copysign(min(magnitude, u_lim), u)


def dead_zone_saturation_array(u: np.ndarray, dead_zone: np.ndarray, u_lim: np.ndarray) -> np.ndarray:
    """:func:`dead_zone_saturation` for arrays (one amplifier per entry), for batched runs."""
    return np.sign(u) * np.clip(np.abs(u) - dead_zone, 0.0, u_lim)


def saturation(u: float, limit: float) -> float:
    """ĝ(u) of Section III-B: u clipped to ±limit [V]."""
    return limit if u > limit else (-limit if u < -limit else u)


def _play(u: float, previous: float, width: float) -> float:
    return min(max(previous, u - width), u + width)


def apply(p: ActuatorParams, state: ActuatorState, u: float) -> tuple[ActuatorState, ActuatorOutput]:
    """One sample of the amplifier: returns the new memory and g(u)."""
    if not math.isfinite(u):
        return state, ActuatorOutput(0.0, True)
    if not p.has_memory:
        return state, ActuatorOutput(dead_zone_saturation(u, p.dead_zone, p.u_lim), False)
    v = u
    slewed = state.slewed
    if p.rate_limit > 0.0:
        step_max = p.rate_limit * p.dt
        v = slewed = min(max(u, slewed - step_max), slewed + step_max)
    backlash_out = state.backlash_out
    if p.backlash > 0.0:
        v = backlash_out = _play(v, backlash_out, p.backlash)
    plays = state.plays
    if p.hysteresis > 0.0:
        previous = plays or (0.0,) * p.hysteresis_plays
        plays = tuple(_play(v, y, r) for y, r in zip(previous, p.thresholds(), strict=True))
        v = sum(plays) / len(plays)
    applied = dead_zone_saturation(v, p.dead_zone, p.u_lim)
    return ActuatorState(slewed, backlash_out, plays), ActuatorOutput(applied, False)
