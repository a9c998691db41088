"""Why u_nn does not track Φ under the printed gains (Fig. 12b), measured on one proposed run:

1. Once N̂ has decayed (findings, 1) the NN is a fixed linear filter of Φ: u_nn = T(z) Φ through
   the error dynamics (16), K(s), the observer (31) and the teaching signal Êᵀ P b̄, with every
   hidden unit at σ(0). :func:`collapsed_filter` builds T(z) from the controller's own discrete
   matrices; :func:`harmonics` measures u_nn/Φ at the square wave's harmonics.
2. Its bandwidth (:func:`bandwidth`, about 5 rad/s) lies below most of Φ's energy
   (:func:`energy_above`), much of which is the spike after each edge (:func:`edge_share`),
   where ∂Φ/∂u ≈ 2 (condition (18) fails; findings, 3).
3. The observer's rate estimate ê_2 trails e_2 = ẏ_m − ẏ (:func:`observer_lag`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from aofc_controller.controller import Controller
from aofc_controller.params import ControllerParams

from .metrics import band, edges, off_edges, rms
from .trajectory import Trajectory

SIGMA_0 = 0.5
"""σ(0): what every hidden unit outputs once N̂ ≈ 0."""
HARMONICS = (1, 3, 5, 7, 9, 11, 13, 15, 21, 31)
"""The square wave's odd harmonics at which T(z) is compared with the run (1.26 to 39 rad/s for
its 5-s period): all carry a few hundredths of a volt of Φ or more."""


def collapsed_filter(p: ControllerParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, b, c) of z⁺ = A z + b Φ, u_nn = c z at the period dt, z = [e_1, e_2, x_dc, ê_1, ê_2, S]:
    (16) ZOH with w = −u_dc + u_nn − Φ, u_dc = K(e_1), K(s)'s and the observer's discrete steps,
    and S = Σ M̂_j with σ = SIGMA_0 in (32): S⁺ = S − dt Γ_M (n SIGMA_0 Êᵀ P b̄ + k S), u_nn = SIGMA_0 S
    (the step order of aofc_controller.controller: u_nn and r from the state at k)."""
    ctrl = Controller(p)
    d, (ka, kb, kc, kd) = ctrl.design, ctrl.coefficients[1]
    model, observer = d.model.A, d.observer.A
    b_m, l_o = d.model.B[:, 0], d.observer.B[:, 0]
    a = np.zeros((6, 6))
    a[0:2, 0:2] = model
    a[0:2, 0] -= b_m * kd
    a[0:2, 2] -= b_m * kc
    a[0:2, 5] += b_m * SIGMA_0
    a[2, 2], a[2, 0] = ka, kb
    a[3:5, 3:5], a[3:5, 0] = observer, l_o
    rate = p.dt * p.gamma_m
    a[5, 5] = 1.0 - rate * p.sigma_mod
    a[5, [3, 4, 2]] = -rate * p.n_hidden * SIGMA_0 * d.p_b
    b = np.zeros(6)
    b[0:2] = -b_m
    c = np.zeros(6)
    c[5] = SIGMA_0
    return a, b, c


def response(p: ControllerParams, omega: np.ndarray) -> np.ndarray:
    """T(e^{jω dt}) of :func:`collapsed_filter` at ``omega`` [rad/s]."""
    a, b, c = collapsed_filter(p)
    eye = np.eye(len(b))
    return np.array([c @ np.linalg.solve(np.exp(1j * w * p.dt) * eye - a, b) for w in np.atleast_1d(omega)])


def bandwidth(p: ControllerParams) -> float:
    """[rad/s] where |T| first falls below |T(0)|/√2, searched up to the Nyquist frequency."""
    grid = np.geomspace(1e-2, math.pi / p.dt, 2000)
    level = abs(response(p, 0.0)[0]) / math.sqrt(2.0)
    below = np.flatnonzero(np.abs(response(p, grid)) < level)
    if not len(below) or below[0] == 0:
        return math.inf if not len(below) else float(grid[0])
    i = below[0]
    return float(brentq(lambda w: abs(response(p, w)[0]) - level, grid[i - 1], grid[i]))


@dataclass(frozen=True)
class Harmonics:
    """u_nn/Φ of a run at the square wave's odd harmonics (HARMONICS), from ``start_s`` on."""

    omega: np.ndarray
    """[rad/s]."""
    measured: np.ndarray
    """The ratio of the DFT bins of u_nn and Φ (complex)."""
    phi: np.ndarray
    """|Φ| at each harmonic [V] (the amplitude of that sinusoid)."""


def harmonics(traj: Trajectory, start_s: float) -> Harmonics:
    """The run's u_nn/Φ from ``start_s`` over whole periods of its square wave."""
    period = 2.0 * traj.scenario.reference.half_period
    t, dt = traj["t"], traj.scenario.controller.dt
    periods = math.floor((t[-1] + dt - start_s) / period + 1e-9)
    keep = (t >= start_s - 1e-9) & (t < start_s + periods * period - 1e-9)
    phi, u_nn = np.fft.rfft(traj["phi"][keep]), np.fft.rfft(traj["u_nn"][keep])
    bins = np.array([h * periods for h in HARMONICS])
    return Harmonics(2.0 * math.pi * np.array(HARMONICS) / period, u_nn[bins] / phi[bins],
                     2.0 * np.abs(phi[bins]) / np.count_nonzero(keep))


def energy_above(traj: Trajectory) -> float:
    """The share of Φ's energy (its mean square) at and above BAND_SPLIT_RAD_S."""
    phi = traj["phi"]
    return float(np.mean(band(phi, traj.scenario.controller.dt, False) ** 2) / np.mean(phi ** 2))


def edge_share(traj: Trajectory) -> float:
    """The share of Φ's energy in the EDGE_WINDOW_S after each edge of y_d."""
    phi = traj["phi"]
    return float(np.sum(phi[~off_edges(traj)] ** 2) / np.sum(phi ** 2))


def edge_slope(traj: Trajectory) -> float:
    """The median over the edges of y_d of ΔΦ/Δg: the jump of Φ at the edge's sample over the jump
    of the applied voltage g(u), what ∂φ/∂u of (18) predicts (findings.condition)."""
    k = [int(round(start / traj.scenario.controller.dt)) for start, _ in edges(traj)]
    k = [i for i in k if 0 < i < len(traj)]
    phi, g = traj["phi"], traj["g_u"]
    return float(np.median([(phi[i] - phi[i - 1]) / (g[i] - g[i - 1]) for i in k if g[i] != g[i - 1]]))


@dataclass(frozen=True)
class ObserverLag:
    """ê_2 against e_2 = ẏ_m − ẏ (the central difference of e_1 = y_m − y)."""

    lag_s: float
    """The shift of ê_2 that best matches e_2 [s]."""
    error: float
    """rms(ê_2 − e_2)/rms(e_2)."""
    error_shifted: float
    """The same with ê_2 shifted back by lag_s."""


def observer_lag(traj: Trajectory, start_s: float, most_s: float = 0.05) -> ObserverLag:
    """:class:`ObserverLag` from ``start_s`` on, for shifts up to ``most_s`` [s]."""
    dt = traj.scenario.controller.dt
    e_1 = traj["y_m"] - traj["y"]
    e_2 = np.gradient(e_1, dt)
    first, most = int(round(start_s / dt)), int(round(most_s / dt))
    truth = e_2[first:len(e_2) - most]

    def error(shift: int) -> float:
        return rms(traj["e_hat2"][first + shift:len(e_2) - most + shift] - truth) / rms(truth)
    errors = [error(s) for s in range(most + 1)]
    best = int(np.argmin(errors))
    return ObserverLag(best * dt, errors[0], errors[best])

