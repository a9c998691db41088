"""Optical encoders of the ECP Model 205: quantization and additive sensor noise (w of Fig. 2)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig_common.schema import param, parameter_set


@dataclass(frozen=True)
@parameter_set
class EncoderParams:
    """Angle measurement of each disk. quantize is off by default: the paper's simulation has
    no quantization."""

    counts_per_rev: int = param(16000, "encoder resolution (ECP 205: 16000, manual)", "counts/rev", gt=0,
                                read_only=True)
    quantize: bool = param(False, "round the angles to whole counts")
    noise_std: float = param(0.0, "standard deviation of additive Gaussian sensor noise (w of Fig. 2); 0: none",
                             "rad", ge=0.0, le=1.0)
    seed: int = param(0, "seed of the noise sequence, so that a run is reproducible", ge=0, read_only=True)

    @property
    def resolution(self) -> float:
        """One count [rad]."""
        return 2.0 * math.pi / self.counts_per_rev

    @property
    def ideal(self) -> bool:
        return not self.quantize and self.noise_std == 0.0

    def noise(self, samples: int, channels: int = 3) -> np.ndarray:
        """The noise sequence [rad], shape (samples, channels): a pure function of the seed."""
        if self.noise_std == 0.0:
            return np.zeros((samples, channels))
        return self.noise_std * np.random.default_rng(self.seed).standard_normal((samples, channels))


def measure(p: EncoderParams, angle: float, noise: float = 0.0) -> float:
    """The reading [rad]: the true angle [rad] rounded to whole counts (if enabled), plus noise [rad].

    A non-finite angle or noise sample is refused with ValueError: an encoder has no NaN
    reading, and the plant's steps never produce a non-finite state."""
    if not (math.isfinite(angle) and math.isfinite(noise)):
        raise ValueError(f"encoder: cannot measure a non-finite angle {angle!r} with noise {noise!r}")
    if p.quantize:
        q = p.resolution
        angle = q * math.floor(angle / q + 0.5)
    return angle + noise
