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

from rig_common.schema import param, parameter_set

SHAPES = ("square", "step", "sine", "chirp")


@dataclass(frozen=True)
@parameter_set
class ReferenceParams:
    """y_d(t): a square wave jumps by 2·amplitude; a chirp sweeps linearly from ``frequency``
    to ``frequency_end`` over ``chirp_duration``, then holds its final frequency."""

    shape: str = param("square", "reference shape (Section V: square)", choices=SHAPES)
    amplitude: float = param(1.0, "peak deviation from the offset (Section V: 1; Fig. 14: 3)", "rad",
                             ge=-100.0, le=100.0)
    frequency: float = param(0.2, "square/sine frequency, chirp start (Section V: 0.2)", "Hz", gt=0.0, le=500.0)
    frequency_end: float = param(5.0, "chirp end frequency", "Hz", gt=0.0, le=500.0)
    chirp_duration: float = param(20.0, "chirp sweep duration", "s", gt=0.0)
    offset: float = param(0.0, "offset added to every shape", "rad", ge=-100.0, le=100.0)
    start: float = param(0.0, "time before which y_d = offset", "s", ge=0.0)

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
