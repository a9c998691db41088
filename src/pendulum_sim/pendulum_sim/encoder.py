"""Optical encoders of the ECP Model 205: quantization and additive sensor noise (w of Fig. 2)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class EncoderParams:
    """Angle measurement of each disk.

    counts_per_rev: encoder resolution [counts/rev]; 16000 on the ECP 205 (manual).
    quantize: round angles to whole counts (off by default: the paper's simulation has
        no quantization).
    noise_std: standard deviation of additive Gaussian noise [rad]; 0 disables.
    seed: seed of the noise sequence, so that a run is reproducible.
    """

    counts_per_rev: int = 16000
    quantize: bool = False
    noise_std: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not (isinstance(self.counts_per_rev, int) and self.counts_per_rev > 0):
            raise ValueError(f"EncoderParams.counts_per_rev must be an integer > 0, got {self.counts_per_rev!r}")
        if not (math.isfinite(self.noise_std) and self.noise_std >= 0.0):
            raise ValueError(f"EncoderParams.noise_std must be a finite number >= 0, got {self.noise_std!r}")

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
