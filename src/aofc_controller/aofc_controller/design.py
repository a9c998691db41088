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


def observer_input(p: ControllerParams) -> StateSpace:
    """The observer of :func:`error_observer` with the known part of (16)'s input as a second
    input, [e_1, u_nn − u_dc] (teaching "input"): B = [L, b_m]."""
    observer, model = error_observer(p), plant_model(p)
    return StateSpace(observer.A, np.hstack([observer.B, model.B]), observer.C, np.zeros((2, 2)))


def teaching_gain(p: ControllerParams) -> float:
    """κ = −b̄ᵀ P Ā⁻¹ b̄ > 0: for a constant d_eq, E of (26) settles at Ā⁻¹ b̄ d_eq and the teaching
    signal Eᵀ P b̄ at −κ d_eq (teaching "correction" uses −κ d̂_eq)."""
    a_bar, b_bar = error_dynamics(p)
    return float(-(b_bar.T @ lyapunov_p(p) @ np.linalg.solve(a_bar, b_bar))[0, 0])


def input_estimate(p: ControllerParams) -> tuple[float, float, float]:
    """(g_w, g_1, g_2) of ŵ = g_w (e_1 − ê_1) − g_1 ê_1 − g_2 ê_2: the input w of (16),
    ė = A_m e + b_m w, which the observer (31) drops, read from its correction term at the period.

    With the model e⁺ = A e + b w and the observer ê⁺ = A_o ê + l e_1 both discretized by ZOH at
    dt, the observer's error ẽ = e − ê obeys ẽ⁺ = A_o ẽ + D e + b w with D = A − A_o − l c_mᵀ (of
    order dt²: e_1 is not constant over a period). At rest, with e = ê + ẽ, ẽ = M (D ê + b w) with
    M = (I − A + l c_mᵀ)⁻¹; its first entry, e_1 − ê_1, solved for w gives the gains: exact for a
    constant w, and a lag of the observer's own (about 13 ms at the printed poles) otherwise. The
    continuous reading, b_mᵀ L (e_1 − ê_1)/(b_mᵀ b_m), is off by about 0.5 V per rad/s of e_2."""
    model = plant_model(p).discretize(p.dt, "zoh")
    observer = error_observer(p).discretize(p.dt, "zoh")
    a, b, c, gain = model.A, model.B[:, 0], model.C[0], observer.B[:, 0]
    d = a - observer.A - np.outer(gain, c)
    m = np.linalg.inv(np.eye(2) - a + np.outer(gain, c))
    g_w = 1.0 / float(c @ m @ b)
    g_1, g_2 = (float(v) for v in g_w * (c @ m @ d))
    return g_w, g_1, g_2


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
    """Error observer (31) with input e_1, ZOH (teaching "input": inputs e_1 and u_nn − u_dc)."""
    p_b: np.ndarray
    """P b̄ of (32): the teaching signal is Êᵀ P b̄."""
    correction: tuple[float, float, float, float]
    """(κ of :func:`teaching_gain`, g_w, g_1, g_2 of :func:`input_estimate`): teaching "correction"
    is −κ d̂_eq = κ (u_dc + ŵ), with ŵ = g_w (e_1 − ê_1) − g_1 ê_1 − g_2 ê_2."""

    @classmethod
    def from_params(cls, p: ControllerParams) -> "Design":
        """ValueError if ``p`` breaks a rule of :func:`check`."""
        check(p)
        _, b_bar = error_dynamics(p)
        observer = observer_input(p) if p.teaching == "input" else error_observer(p)
        return cls(
            lead_c=lead(p.c_gain, p.c_zero, p.c_pole).discretize(p.dt, p.discretization),
            lead_k=lead(p.k_gain, p.k_zero, p.k_pole).discretize(p.dt, p.discretization),
            model=plant_model(p).discretize(p.dt, "zoh"),
            observer=observer.discretize(p.dt, "zoh"),
            p_b=(lyapunov_p(p) @ b_bar).ravel(),
            correction=(teaching_gain(p), *input_estimate(p)),
        )
