"""The emulated rig without ROS: the pendulum (33)-(34), its encoders, and the voltage its
amplifier applies, held from when it is written until the next (the rig's DAC).
pendulum_node forwards to it."""
from __future__ import annotations

import numpy as np

from . import plant
from .encoder import EncoderParams, measure
from .plant import PendulumParams, PendulumState


class Rig:
    """Lockstep: sample k reads the encoders from the state x[k]; :meth:`step` integrates one
    period with ``applied`` held, to x[k+1]. Realtime: :meth:`apply_at` switches the voltage at
    the moment it arrives and :meth:`advance_to` integrates up to a sample's time, so that a
    voltage acts from when it is written, not from the next sample."""

    def __init__(self, params: PendulumParams, encoder: EncoderParams) -> None:
        self.params = params
        self.x = PendulumState()
        self.k = 0
        """Lockstep: periods integrated so far."""
        self.t = 0.0
        """Realtime: the time the state ``x`` is at [s]."""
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

    def advance_to(self, t: float) -> None:
        """Integrate up to time ``t`` [s] with the voltage held (nothing if ``t`` is not later)."""
        if t > self.t:
            self.x = plant.advance(self.params, self.x, self.applied, t - self.t)
            self.t = t

    def apply_at(self, t: float, applied: float) -> None:
        """The voltage ``applied`` [V] is written at time ``t`` [s] (or now, if ``t`` has passed)."""
        self.advance_to(t)
        self.applied = applied
