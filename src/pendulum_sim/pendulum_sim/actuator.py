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


@dataclass(frozen=True)
class ActuatorParams:
    """Amplifier characteristic g(u) [V → V].

    dead_zone: half-width u_d of the dead zone [V], Section V / Fig. 8 (0 disables).
        Continuous form g = u − sgn(u)·u_d outside the band (slope 1), so that g is
        Lipschitz as the fixed-point condition (18) needs.
    u_lim: output saturation u_lim [V], Section V / Fig. 8; ĝ(u) of the hedge uses the same level.
    rate_limit: slew limit [V/s] of the amplifier's input; 0 disables. Not in the paper.
    backlash: half-width of a play operator [V] (output holds while the input reverses
        through a band of 2·backlash); 0 disables. Not in the paper.
    hysteresis: largest threshold [V] of a Prandtl–Ishlinskii operator made of
        ``hysteresis_plays`` equally weighted play operators with thresholds evenly spread
        over [0, hysteresis]; it has slope 1 far from a reversal, so the loop is a pure
        hysteresis, not a gain change; 0 disables. Not in the paper.
    hysteresis_plays: number of play operators in the Prandtl–Ishlinskii sum. 5: the loop's
        branches are then piecewise linear with 5 slopes, close to a smooth loop at 5 cheap
        operations per sample.
    dt: period between calls [s] (for the rate limit).
    """

    dead_zone: float = 0.1
    u_lim: float = 1.2
    rate_limit: float = 0.0
    backlash: float = 0.0
    hysteresis: float = 0.0
    hysteresis_plays: int = 5
    dt: float = 0.001

    def __post_init__(self) -> None:
        for name in ("dead_zone", "rate_limit", "backlash", "hysteresis"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"ActuatorParams.{name} must be a finite number >= 0, got {value!r}")
        if not (math.isfinite(self.u_lim) and self.u_lim > self.dead_zone):
            raise ValueError(f"ActuatorParams.u_lim must be a finite number > dead_zone ({self.dead_zone!r}), "
                             f"got {self.u_lim!r}")
        if not (isinstance(self.hysteresis_plays, int) and self.hysteresis_plays >= 1):
            raise ValueError(
                f"ActuatorParams.hysteresis_plays must be an integer >= 1, got {self.hysteresis_plays!r}")
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"ActuatorParams.dt must be a finite number > 0, got {self.dt!r}")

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
        plays = tuple(_play(v, y, r) for y, r in zip(previous, p.thresholds()))
        v = sum(plays) / len(plays)
    applied = dead_zone_saturation(v, p.dead_zone, p.u_lim)
    return ActuatorState(slewed, backlash_out, plays), ActuatorOutput(applied, False)
