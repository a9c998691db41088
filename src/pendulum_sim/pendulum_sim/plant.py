"""Three-disk torsional pendulum (ECP Model 205), eq. (33), with LuGre friction (34).

State ``x = (θ1, θ2, θ3, ω1, ω2, ω3, z1, z2, z3)``: disk angles [rad], rates [rad/s]
and the LuGre bristle deflections [rad]. Disk 3 (the bottom one) carries the motor
and is the measured output y = θ3. Input: the applied voltage g(u) [V], held over
one control period (zero-order hold, like the rig's DAC).

The step is classical RK4 with ``substeps`` equal sub-steps per period; the number
is the one the convergence test in ``tests/unit/test_plant.py`` justifies.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from functools import cached_property
from types import SimpleNamespace
from typing import NamedTuple

import numpy as np

from rig_common.schema import param, parameter_set

J_PRINTED = 0.103
"""kg·m², the inertia printed in Section V."""
J_IMPLIED = 0.0103
"""kg·m², the inertia the paper's own (35)/(36) imply: K_vt/(3J) = K_n = 13.49 and
σ2/J = c = 0.175 only hold for J ≈ 0.0103 (see docs/model.md, "Inertia")."""

PHYSICAL = "eq. (33)-(34)"


@dataclass(frozen=True)
@parameter_set
class PendulumParams:
    """Physical constants of eq. (33)–(34). Defaults: Section V, except J.

    J1, J2, J3 default to ``J_IMPLIED`` = 0.0103, not the printed 0.103 (a factor-10 typo: with
    0.103 the modes of (33) fall to 4.7 and 8.1 rad/s, far from the 16 and 27.7 rad/s of (35));
    ``PendulumParams.as_printed()`` selects 0.103. The printed σ_f ≠ σ0 makes the steady-state
    friction (σ0/σ_f)·G(v) + σ2·v, half of T_c at speed (see :func:`steady_friction`).
    substeps: 2 (h = 0.5 ms): halving the step then changes θ3 by < 4e-7 rad over 5 s in every
    scenario (6e-9 in the proposed one), inside the 1e-6 rad criterion of tests/unit/test_plant.py.
    One sub-step passes for the proposed scheme (1.5e-8) but not for the baseline (1.1e-6),
    whose stick-slip events the step must resolve.
    """

    J1: float = param(J_IMPLIED, f"inertia of disk 1, {PHYSICAL}; 0.0103, not the printed 0.103 (docs/model.md)",
                      "kg m^2", gt=0.0, read_only=True)
    J2: float = param(J_IMPLIED, f"inertia of disk 2, {PHYSICAL}", "kg m^2", gt=0.0, read_only=True)
    J3: float = param(J_IMPLIED, f"inertia of disk 3 (motor, output), {PHYSICAL}", "kg m^2", gt=0.0,
                      read_only=True)
    K: float = param(2.2625, f"shaft stiffness (printed as kg m^2/s^2), {PHYSICAL}", "N m/rad", gt=0.0,
                     read_only=True)
    K_vt: float = param(0.42, f"motor gain, voltage to torque, {PHYSICAL}", "N m/V", gt=0.0, read_only=True)
    T_c: float = param(0.075, "Coulomb level in G(v), eq. (34)", "N m", gt=0.0, read_only=True)
    T_s: float = param(0.083, "stiction torque in G(v), eq. (34)", "N m", gt=0.0, read_only=True)
    v_s: float = param(0.0001, "Stribeck velocity, eq. (34)", "rad/s", gt=0.0, read_only=True)
    sigma_f: float = param(4.0, "bristle coefficient in the bristle dynamics, eq. (34) as printed", "N m/rad",
                           gt=0.0, read_only=True)
    sigma_0: float = param(2.0, "bristle stiffness in the friction torque, eq. (34)", "N m/rad", ge=0.0,
                           read_only=True)
    sigma_1: float = param(0.1, "bristle damping, eq. (34)", "N m s/rad", ge=0.0, read_only=True)
    sigma_2: float = param(0.0018, "viscous damping, eq. (34)", "N m s/rad", ge=0.0, read_only=True)
    lugre: bool = param(True, "true: LuGre friction (34) on every disk; false: viscous sigma_2 only (the linear "
                        "plant behind (35))", read_only=True)
    dt: float = param(0.001, "control period over which the applied voltage is held; the paper's 1 kHz", "s",
                      ge=1e-5, le=1.0, read_only=True)
    substeps: int = param(2, "RK4 sub-steps per period (2 passes the convergence test)", ge=1, le=1000,
                          read_only=True)

    @classmethod
    def as_printed(cls, **overrides: float) -> "PendulumParams":
        """The plant with the inertia exactly as printed, J_i = 0.103 kg·m²."""
        return replace(cls(J1=J_PRINTED, J2=J_PRINTED, J3=J_PRINTED), **overrides)

    def __getstate__(self) -> dict:
        """Pickled (for a worker process) without the cached functions below, closures made again
        on first use there."""
        return {name: value for name, value in self.__dict__.items() if name not in _MADE}

    @cached_property
    def derivative(self):
        """The right-hand side f(x, g) of (33)–(34), specialised to these constants."""
        return _make_derivative(self)

    @cached_property
    def friction(self):
        """f_ci of (34) for one disk: ``friction(rate, bristle)`` → (ż_i, f_ci) [rad/s, N·m]."""
        return _make_friction(self)

    def linearization(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C) of (33) with f_ci = σ2·ω only and g(u) = u, states (θ, ω), output θ3."""
        K, s2 = self.K, self.sigma_2
        inv_j = np.diag([1.0 / self.J1, 1.0 / self.J2, 1.0 / self.J3])
        stiffness = K * np.array([[1.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]])
        a = np.zeros((6, 6))
        a[:3, 3:] = np.eye(3)
        a[3:, :3] = -inv_j @ stiffness
        a[3:, 3:] = -s2 * inv_j
        b = np.zeros((6, 1))
        b[5, 0] = self.K_vt / self.J3
        c = np.zeros((1, 6))
        c[0, 2] = 1.0
        return a, b, c



@dataclass(frozen=True)
class PrintedTransferFunction:
    """The paper's transfer function (35) from g(u) [V] to θ3 [rad], as printed in Section V:
    K_a (s² + 2ζ_z1 ω_z1 s + ω_z1²)(s² + 2ζ_z2 ω_z2 s + ω_z2²) / (s (s + c) Π (s² + 2ζ_p ω_p s + ω_p²)).

    gain: K_a [rad/(V·s²)]; pole: c [1/s]; zeros, poles: (ζ, ω [rad/s]) of each pair.
    """

    gain: float = 40.46
    pole: float = 0.1786
    zeros: tuple[tuple[float, float], ...] = ((0.009, 9.87), (0.0035, 25.8))
    poles: tuple[tuple[float, float], ...] = ((0.00559, 16.0), (0.00323, 27.7))

    def polynomials(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator, highest power first."""
        num = self.gain * np.polymul(*[[1.0, 2.0 * z * w, w * w] for z, w in self.zeros])
        den = np.polymul([1.0, self.pole, 0.0], np.polymul(*[[1.0, 2.0 * z * w, w * w] for z, w in self.poles]))
        return num, den


EQ35 = PrintedTransferFunction()


class PendulumState(NamedTuple):
    """Plant state: angles [rad], rates [rad/s], bristle deflections [rad]."""

    th1: float = 0.0
    th2: float = 0.0
    th3: float = 0.0
    w1: float = 0.0
    w2: float = 0.0
    w3: float = 0.0
    z1: float = 0.0
    z2: float = 0.0
    z3: float = 0.0


_MADE = ("derivative", "friction")
"""PendulumParams' cached functions of its constants."""


def _make_friction(p, exp=math.exp):
    """f(rate, bristle) → (ż, f_c) of (34) for the constants of ``p``: floats (a PendulumParams,
    with math.exp), or arrays of one value per pendulum (a BatchPlant's, with numpy.exp). The one
    place the friction law is written."""
    tc, dts, inv_vs2 = p.T_c, p.T_s - p.T_c, 1.0 / (p.v_s * p.v_s)
    sf, s0, s1, s2 = p.sigma_f, p.sigma_0, p.sigma_1, p.sigma_2

    if not p.lugre:
        def viscous(w, z):
            return 0.0, s2 * w
        return viscous

    def lugre(w, z):
        # z' = ω − σ_f|ω| z / G(ω), G(ω) = T_c + (T_s − T_c) e^(−ω²/ω_s²), f = σ0 z + σ1 z' + σ2 ω   (34)
        zd = w - sf * abs(w) * z / (tc + dts * exp(-w * w * inv_vs2))
        return zd, s0 * z + s1 * zd + s2 * w
    return lugre


def _make_derivative(p, exp=math.exp):
    """f(x, torque) of (33)–(34) for the constants of ``p`` (see :func:`_make_friction`)."""
    K = p.K
    ij1, ij2, ij3 = 1.0 / p.J1, 1.0 / p.J2, 1.0 / p.J3
    friction = _make_friction(p, exp)

    def derivative(th1, th2, th3, w1, w2, w3, z1, z2, z3, torque_in):
        zd1, f1 = friction(w1, z1)
        zd2, f2 = friction(w2, z2)
        zd3, f3 = friction(w3, z3)
        a1 = (K * (th2 - th1) - f1) * ij1
        a2 = (K * (th1 - 2.0 * th2 + th3) - f2) * ij2
        a3 = (K * (th2 - th3) - f3 + torque_in) * ij3
        return w1, w2, w3, a1, a2, a3, zd1, zd2, zd3

    return derivative


def _rk4(f, x, torque, h: float, substeps: int) -> tuple:
    """``substeps`` classical RK4 steps of size h of x' = f(x, torque) (never in place, so that
    arrays of a BatchPlant's state are not shared with the previous state)."""
    h2 = 0.5 * h
    h6 = h / 6.0
    x0, x1, x2, x3, x4, x5, x6, x7, x8 = x
    for _ in range(substeps):
        k1 = f(x0, x1, x2, x3, x4, x5, x6, x7, x8, torque)
        k2 = f(x0 + h2 * k1[0], x1 + h2 * k1[1], x2 + h2 * k1[2], x3 + h2 * k1[3], x4 + h2 * k1[4],
               x5 + h2 * k1[5], x6 + h2 * k1[6], x7 + h2 * k1[7], x8 + h2 * k1[8], torque)
        k3 = f(x0 + h2 * k2[0], x1 + h2 * k2[1], x2 + h2 * k2[2], x3 + h2 * k2[3], x4 + h2 * k2[4],
               x5 + h2 * k2[5], x6 + h2 * k2[6], x7 + h2 * k2[7], x8 + h2 * k2[8], torque)
        k4 = f(x0 + h * k3[0], x1 + h * k3[1], x2 + h * k3[2], x3 + h * k3[3], x4 + h * k3[4],
               x5 + h * k3[5], x6 + h * k3[6], x7 + h * k3[7], x8 + h * k3[8], torque)
        x0 = x0 + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
        x1 = x1 + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
        x2 = x2 + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
        x3 = x3 + h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
        x4 = x4 + h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
        x5 = x5 + h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
        x6 = x6 + h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
        x7 = x7 + h6 * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7])
        x8 = x8 + h6 * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8])
    return x0, x1, x2, x3, x4, x5, x6, x7, x8


def step(p: PendulumParams, x: PendulumState, voltage: float) -> PendulumState:
    """Integrate (33)–(34) over one period ``p.dt`` with the applied voltage held.

    A non-finite voltage is applied as 0 V, as an amplifier can output no NaN."""
    torque = p.K_vt * voltage if math.isfinite(voltage) else 0.0
    return PendulumState(*_rk4(p.derivative, x, torque, p.dt / p.substeps, p.substeps))


def advance(p: PendulumParams, x: PendulumState, voltage: float, duration: float) -> PendulumState:
    """Integrate (33)–(34) over ``duration`` [s] (any length ≥ 0) with the applied voltage held:
    RK4 in equal sub-steps no longer than those of :func:`step` (dt/substeps). The realtime plant
    integrates this way between the moments its input changes, as a DAC holds each value from
    when it is written. A non-finite voltage is applied as 0 V."""
    if not duration > 0.0:
        return x
    n = max(1, math.ceil(duration * p.substeps / p.dt - 1e-9))
    torque = p.K_vt * voltage if math.isfinite(voltage) else 0.0
    return PendulumState(*_rk4(p.derivative, x, torque, duration / n, n))


class BatchPlant:
    """Many pendulums stepped together, each state variable an array with one entry per
    pendulum: the same (33)–(34) and RK4 as :func:`step`, for sweeps over plant variations.
    The pendulums may differ in every constant but ``lugre``, ``dt`` and ``substeps``."""

    def __init__(self, params: list[PendulumParams]) -> None:
        first = params[0]
        if any((p.lugre, p.dt, p.substeps) != (first.lugre, first.dt, first.substeps) for p in params):
            raise ValueError("BatchPlant: the pendulums must share lugre, dt and substeps")
        self.params = SimpleNamespace(**{f.name: np.array([getattr(p, f.name) for p in params])
                                         for f in fields(PendulumParams)})
        self.params.lugre = first.lugre
        self.params.friction = _make_friction(self.params, exp=np.exp)
        self._derivative = _make_derivative(self.params, exp=np.exp)
        self._h, self._substeps = first.dt / first.substeps, first.substeps

    def initial_state(self) -> PendulumState:
        return PendulumState(*np.zeros((9, len(self.params.K))))

    def step(self, x: PendulumState, voltage: np.ndarray) -> PendulumState:
        """One period for every pendulum; a non-finite voltage is applied as 0 V."""
        torque = self.params.K_vt * np.where(np.isfinite(voltage), voltage, 0.0)
        return PendulumState(*_rk4(self._derivative, x, torque, self._h, self._substeps))


def steady_friction(p: PendulumParams, rate: float) -> float:
    """Friction torque at constant rate once the bristles settle (ż = 0) [N·m]:
    (σ0/σ_f)·G(v)·sgn(v) + σ2·v for the friction (34) as printed."""
    # ż is affine in z, ż = v − a·z (a = σ_f|v|/G(v); 0 at rest or without LuGre): two
    # evaluations give the settled z = v/a
    a = p.friction(rate, 0.0)[0] - p.friction(rate, 1.0)[0]
    return p.friction(rate, rate / a if a else 0.0)[1]
