"""Continuous-time design of Sections III–IV and its discretization at the control period.

Everything here is computed once from :class:`ControllerParams`; the controller step only
uses the resulting numbers.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_lyapunov
from scipy.signal import cont2discrete

from .params import ControllerParams


@dataclass(frozen=True)
class StateSpace:
    """A (discrete or continuous) state-space model x⁺ = A x + B v, y = C x + D v."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def discretize(self, dt: float, method: str) -> "StateSpace":
        scipy_method = {"zoh": "zoh", "tustin": "bilinear"}[method]
        ad, bd, cd, dd, _ = cont2discrete((self.A, self.B, self.C, self.D), dt, method=scipy_method)
        return StateSpace(ad, bd, cd, dd)


def lead(gain: float, zero: float, pole: float) -> StateSpace:
    """gain·(s + zero)/(s + pole) realised as A = −pole, B = 1, C = gain·(zero − pole), D = gain.

    This is the realization of C(s) in (4) and of K(s) in (25): its state x_dc enters Ē of (26)."""
    return StateSpace(np.array([[-pole]]), np.array([[1.0]]),
                      np.array([[gain * (zero - pole)]]), np.array([[gain]]))


def plant_model(p: ControllerParams) -> StateSpace:
    """P_n(s) = K_n/(s(s + c)) of (36) in the normal form (2)–(3): A_m, b_m, c_m."""
    return StateSpace(np.array([[0.0, 1.0], [0.0, -p.model_pole]]), np.array([[0.0], [p.model_gain]]),
                      np.array([[1.0, 0.0]]), np.zeros((1, 1)))


def observer_gain(p: ControllerParams) -> np.ndarray:
    """L of (31) placing the eigenvalues of A_m − L c_mᵀ at ``observer_poles``.

    For A_m = [[0, 1], [0, −c]], c_m = [1, 0]: det(sI − A_m + L c_mᵀ) = s² + (c + l1) s + (c l1 + l2),
    to equal (s − re)² + im² = s² + a1 s + a0."""
    re, im = p.observer_pole_re, p.observer_pole_im
    a1, a0 = -2.0 * re, re * re + im * im
    l1 = a1 - p.model_pole
    l2 = a0 - p.model_pole * l1
    return np.array([l1, l2])


def error_observer(p: ControllerParams) -> StateSpace:
    """The reduced error observer (31) with input e_1 and output ê: A_m − L c_mᵀ, L."""
    model = plant_model(p)
    gain = observer_gain(p).reshape(2, 1)
    return StateSpace(model.A - gain @ model.C, gain, np.eye(2), np.zeros((2, 1)))


def error_dynamics(p: ControllerParams) -> tuple[np.ndarray, np.ndarray]:
    """Ā and b̄ of (27), for E = [e; x_dc] with K(s) realised by :func:`lead`."""
    m, k = plant_model(p), lead(p.k_gain, p.k_zero, p.k_pole)
    a_bar = np.block([[m.A - m.B @ k.D @ m.C, -m.B @ k.C],
                      [k.B @ m.C, k.A]])
    b_bar = np.vstack([m.B, np.zeros((1, 1))])
    return a_bar, b_bar


def check(p: ControllerParams) -> None:
    """ValueError naming the first rule of the design that ``p`` breaks, rules the paper implies
    across parameters (each field's own range is ControllerParams's):

    - C(s) = K1 (s + b1)/(s + a1) of (4) is a lead compensator (Section V): its zero b1 below
      its pole a1. With b1 = a1 they cancel and C(s) is a bare gain; with b1 > a1 it is a lag.
    - u_lim_hat, the saturation level of ĝ(u) in the hedge u_h = u − ĝ(u) of (13) (Section
      III-B), estimates the amplifier's u_lim, which lies above its dead zone u_d (Fig. 8): at
      or below u_d (dead_zone_hat), every command that moves the motor at all is taken as
      saturated and hedged out of the model.
    - Ā of (27) is Hurwitz: the premise of (28), whose P > 0 shapes the teaching signal of (32).
    """
    if not p.c_zero < p.c_pole:
        raise ValueError(f"ControllerParams: C(s) of (4) must be a lead compensator, c_zero ({p.c_zero:g}) "
                         f"below c_pole ({p.c_pole:g})")
    if not p.u_lim_hat > p.dead_zone_hat:
        raise ValueError(f"ControllerParams: u_lim_hat ({p.u_lim_hat:g} V) of the hedge estimate g_hat(u) must "
                         f"exceed the amplifier's dead zone dead_zone_hat ({p.dead_zone_hat:g} V)")
    eigenvalues = np.linalg.eigvals(error_dynamics(p)[0])
    if np.any(eigenvalues.real >= 0.0):
        listed = ", ".join(f"{e:.4g}" for e in eigenvalues)
        raise ValueError(f"ControllerParams: Ā of (27) is not Hurwitz (eigenvalues {listed}); "
                         "check k_gain, k_zero, k_pole against the plant model")


def lyapunov_p(p: ControllerParams) -> np.ndarray:
    """P > 0 solving Āᵀ P + P Ā + Q = 0, eq. (28), with Q = diag(q1, q2, q3) (for ``p`` that
    passes :func:`check`)."""
    a_bar, _ = error_dynamics(p)
    return solve_continuous_lyapunov(a_bar.T, -np.diag(p.lyapunov_q))


def q_filter(p: ControllerParams) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of Q(s) = P_n K / (1 + P_n K), eq. (7), highest power first."""
    num_pk = p.model_gain * p.k_gain * np.array([1.0, p.k_zero])
    den_pk = np.polymul([1.0, p.model_pole, 0.0], [1.0, p.k_pole])
    return num_pk, np.polyadd(den_pk, num_pk)


@dataclass(frozen=True)
class Design:
    """The discrete filters and the adaptation constants used by the controller step."""

    lead_c: StateSpace
    """C(s) of (4), discretized."""
    lead_k: StateSpace
    """K(s) of (25), discretized."""
    model: StateSpace
    """Plant model (13) with input u_lc − u_h, ZOH."""
    observer: StateSpace
    """Error observer (31) with input e_1, ZOH."""
    p_b: np.ndarray
    """P b̄ of (32): the teaching signal is Êᵀ P b̄."""

    @classmethod
    def from_params(cls, p: ControllerParams) -> "Design":
        """ValueError if ``p`` breaks a rule of :func:`check`."""
        check(p)
        _, b_bar = error_dynamics(p)
        return cls(
            lead_c=lead(p.c_gain, p.c_zero, p.c_pole).discretize(p.dt, p.discretization),
            lead_k=lead(p.k_gain, p.k_zero, p.k_pole).discretize(p.dt, p.discretization),
            model=plant_model(p).discretize(p.dt, "zoh"),
            observer=error_observer(p).discretize(p.dt, "zoh"),
            p_b=(lyapunov_p(p) @ b_bar).ravel(),
        )
