"""Reference commands y_d(t) [rad]: pure functions of time.

The paper's command (Section V) is "a square wave of 1 rad at 0.2 Hz". We read 1 rad as the
amplitude: y_d alternates between ``offset + amplitude`` and ``offset − amplitude``, starting
high. Under this reading the 1-rad run saturates the actuator only briefly at the edges
(u_lc jumps by 2·K1 = 1.34 V) while the 3-rad run of Fig. 14 holds it in saturation for
hundreds of milliseconds, which is what makes hedging matter there, as the paper describes.
(The unipolar reading, 0 → 1 rad, leaves the 3-rad run so briefly saturated that hedging
changes nothing measurable.)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

SHAPES = ("square", "step", "sine", "chirp")


@dataclass(frozen=True)
class ReferenceParams:
    """y_d(t).

    shape: "square" (Section V), "step", "sine" or "chirp".
    amplitude: [rad], the peak deviation from ``offset`` (a square wave jumps by 2·amplitude).
    frequency: [Hz] of square and sine (0.2 Hz in Section V); the start of a chirp.
    frequency_end: [Hz], the end of a chirp (linear sweep over ``chirp_duration``).
    chirp_duration: [s] of the sweep; after it the chirp holds its final frequency.
    offset: [rad] added to every shape.
    start: [s] before which y_d = offset.
    """

    shape: str = "square"
    amplitude: float = 1.0
    frequency: float = 0.2
    frequency_end: float = 5.0
    chirp_duration: float = 20.0
    offset: float = 0.0
    start: float = 0.0

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise ValueError(f"ReferenceParams.shape must be one of {SHAPES}, got {self.shape!r}")
        for name in ("amplitude", "offset", "start"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"ReferenceParams.{name} must be finite, got {getattr(self, name)!r}")
        for name in ("frequency", "frequency_end", "chirp_duration"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"ReferenceParams.{name} must be a finite number > 0, got {value!r}")

    @property
    def half_period(self) -> float | None:
        """[s] between the edges of a square wave; None for the other shapes."""
        return 0.5 / self.frequency if self.shape == "square" else None


def reference(p: ReferenceParams, t: float) -> float:
    """y_d(t) [rad] at time t [s]."""
    tau = t - p.start
    if not tau >= 0.0:  # also catches NaN
        return p.offset
    if p.shape == "square":
        phase = (tau * p.frequency) % 1.0
        return p.offset + (p.amplitude if phase < 0.5 else -p.amplitude)
    if p.shape == "step":
        return p.offset + p.amplitude
    if p.shape == "sine":
        return p.offset + p.amplitude * math.sin(2.0 * math.pi * p.frequency * tau)
    sweep = min(tau, p.chirp_duration)
    rate = (p.frequency_end - p.frequency) / p.chirp_duration
    phase = 2.0 * math.pi * (p.frequency * sweep + 0.5 * rate * sweep * sweep)
    phase += 2.0 * math.pi * p.frequency_end * (tau - sweep)
    return p.offset + p.amplitude * math.sin(phase)
