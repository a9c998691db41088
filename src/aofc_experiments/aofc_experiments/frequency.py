"""Frequency responses for Figs. 9 and 10: the equations, and the emulated rig measured.

The measurement drives the simulated amplifier and pendulum with a periodic Schroeder
multisine (Schroeder 1970; Pintelon & Schoukens, *System Identification*, ch. 2), waits for
the transient to die out, and divides the output's DFT by the applied voltage's at the
excited harmonics. For a nonlinear plant (the friction (34)) this is the best linear
approximation at that excitation level.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from aofc_controller.design import q_filter
from aofc_controller.params import ControllerParams
from pendulum_sim import actuator as act, plant
from pendulum_sim.plant import EQ35, PendulumParams
from rig_common.schema import param, parameter_set


def polynomial_response(num: np.ndarray, den: np.ndarray, w: np.ndarray) -> np.ndarray:
    """num(jω)/den(jω)."""
    s = 1j * np.asarray(w, dtype=float)
    return np.polyval(num, s) / np.polyval(den, s)


def eq35(w: np.ndarray) -> np.ndarray:
    """The paper's 6th-order model (35) as printed [rad/V]."""
    return polynomial_response(*EQ35.polynomials(), w)


def plant_model(p: ControllerParams, w: np.ndarray) -> np.ndarray:
    """The plant model (36), K_n / (s (s + c)) [rad/V]."""
    return polynomial_response([p.model_gain], [1.0, p.model_pole, 0.0], w)


def linearized(p: PendulumParams, w: np.ndarray) -> np.ndarray:
    """(33) linearized (viscous friction only, g(u) = u), C (jωI − A)⁻¹ B [rad/V]."""
    a, b, c = p.linearization()
    eye = np.eye(a.shape[0])
    return np.array([(c @ np.linalg.solve(1j * wk * eye - a, b))[0, 0] for wk in np.asarray(w, dtype=float)])


def q_and_complement(p: ControllerParams, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Q(jω) of (7) and 1 − Q(jω)."""
    q = polynomial_response(*q_filter(p), w)
    return q, 1.0 - q


@dataclass(frozen=True)
@parameter_set
class Excitation:
    """The multisine of the measurement. The defaults, and why: 1 V peak is inside the 1.2 V
    saturation and large against the friction (0.2 V of Coulomb level per disk), so the rig
    moves freely; a 25.6-s period puts the lowest harmonic at 0.245 rad/s, below the 0.5 rad/s
    where the plot starts; the harmonics span both flexible modes of (35) (16 and 27.7 rad/s)
    by a factor of about 3; of five periods the last two are analysed, because the slowest
    transient of the linear rig (−0.087 ± 14.8j) decays by e^-6.7 in the three skipped."""

    amplitude: float = param(1.0, "peak of the input voltage", "V", gt=0.0)
    period_samples: int = param(25600, "samples per period", ge=1)
    w_min: float = param(0.5, "lowest excited frequency (log-spaced harmonics of the period)", "rad/s", gt=0.0)
    w_max: float = param(80.0, "highest excited frequency", "rad/s", gt=0.0)
    tones: int = param(36, "excited harmonics", ge=1)
    periods: int = param(5, "periods simulated", ge=1)
    analysed: int = param(2, "periods analysed (the last ones)", ge=1)
    dt: float = param(0.001, "sample period, the rig's 1 ms", "s", gt=0.0)

    @property
    def base_frequency(self) -> float:
        return 2.0 * np.pi / (self.period_samples * self.dt)

    def harmonics(self) -> np.ndarray:
        w0 = self.base_frequency
        return np.unique(np.round(np.geomspace(self.w_min / w0, self.w_max / w0, self.tones)).astype(int))

    def signal(self) -> np.ndarray:
        """One period of the input [V], peak ``amplitude``, Schroeder phases (low crest factor)."""
        h = self.harmonics()
        k = np.arange(1, len(h) + 1)
        phases = -np.pi * k * (k - 1) / len(h)
        t = np.arange(self.period_samples) * self.dt
        u = np.cos(np.outer(t, h * self.base_frequency) + phases).sum(axis=1)
        return self.amplitude * u / np.max(np.abs(u))


def measure(p: PendulumParams, a: act.ActuatorParams, excitation: Excitation = Excitation()
            ) -> tuple[np.ndarray, np.ndarray]:
    """(ω [rad/s], θ3/g(u) [rad/V]) of the simulated rig: the multisine through the amplifier
    (its dead zone off, as the issue asks, so that g(u) = u inside the saturation) into the
    pendulum, with the same step functions the graph runs."""
    amp = replace(a, dead_zone=0.0)
    period = excitation.signal()
    n = excitation.periods * excitation.period_samples
    y, g = np.empty(n), np.empty(n)
    x, a_state = plant.PendulumState(), act.ActuatorState()
    for k in range(n):
        a_state, out = act.apply(amp, a_state, float(period[k % excitation.period_samples]))
        g[k], y[k] = out.applied, x.th3
        x = plant.step(p, x, out.applied)
    m = excitation.analysed * excitation.period_samples
    y, g = y[-m:], g[-m:]
    drift = (x.th3 - y[0]) / m  # the free integrator's drift per sample; the periodic part adds none
    y = y - drift * np.arange(m)
    bins = excitation.analysed * excitation.harmonics()
    response = np.fft.rfft(y)[bins] / np.fft.rfft(g)[bins]
    return excitation.harmonics() * excitation.base_frequency, response
