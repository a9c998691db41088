"""The emulated rig without ROS: the pendulum (33)-(34), its encoders, and the voltage its
amplifier applies, held between samples (the rig's DAC). pendulum_node forwards to it."""
from __future__ import annotations

import numpy as np

from . import plant
from .encoder import EncoderParams, measure
from .plant import PendulumParams, PendulumState


class Rig:
    """Sample k reads the encoders from the state x[k]; :meth:`step` integrates one period with
    ``applied`` held, to x[k+1]."""

    def __init__(self, params: PendulumParams, encoder: EncoderParams) -> None:
        self.params = params
        self.x = PendulumState()
        self.k = 0
        """Periods integrated so far."""
        self.applied = 0.0
        """The voltage g(u) held [V]."""
        self.angles = [0.0, 0.0, 0.0]
        """The latest encoder reading [rad]."""
        self.set_encoder(encoder)

    def set_encoder(self, encoder: EncoderParams) -> None:
        """New encoder parameters; the noise sequence restarts from their seed."""
        self.encoder = encoder
        self._noise = np.random.default_rng(encoder.seed)

    def sample(self) -> list[float]:
        """Read the encoders (quantization and noise of ``encoder``) [rad]."""
        p, x = self.encoder, self.x
        w = self._noise.standard_normal(3) if p.noise_std > 0.0 else (0.0, 0.0, 0.0)
        self.angles = [measure(p, th, p.noise_std * n) for th, n in zip((x.th1, x.th2, x.th3), w, strict=True)]
        return self.angles

    @property
    def state(self) -> list[float]:
        """The physical state, in the order of the ground-truth topic: angles [rad], rates
        [rad/s], bristle deflections [rad]."""
        return list(self.x)

    def step(self, applied: float) -> None:
        """Integrate one period with ``applied`` [V] held."""
        self.applied = applied
        self.x = plant.step(self.params, self.x, applied)
        self.k += 1
