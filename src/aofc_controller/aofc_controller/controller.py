"""One sample of the augmented adaptive output-feedback controller, u = u_lc + u_dc − u_nn (15).

Order within a sample k (inputs y[k], y_d[k]):
  u_lc = C(e_d)                          lead compensator (4), e_d = y_d − y
  y_m  = c_mᵀ ξ_m[k]                      hedged plant model (13)
  e_1  = y_m − y;  u_dc = K(e_1)          RIC compensator (25)
  u_nn = M̂ᵀ σ(N̂ᵀ η)                       NN (23), η of (22) with u delayed by one sample
  u    = u_lc + u_dc − u_nn               (15)
    (nn_input_u "now": η holds u[k] itself, and u and u_nn are solved together: :func:`solve_now`)
  u_h  = u − ĝ(u)                         control hedge (13)
then every state advances to k + 1: the filters by their discretization, the NN weights by
an Euler step of (32) with teaching signal Ê = [ê; x_dc] from the observer (31)
(or a departure from it: ControllerParams.teaching and .modification).
:func:`output` computes the first part, :func:`advance` the second, :func:`step` both.

Scalar arithmetic for the 1- and 2-state filters; numpy only for the NN.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.special import expit

from .design import Design
from .params import ControllerParams


class ControllerOutput(NamedTuple):
    u: float
    """Motor voltage command [V], eq. (15)."""
    u_lc: float
    """Baseline lead-compensator output [V], eq. (4)."""
    u_dc: float
    """RIC output [V], eq. (25) (0 when use_dc is off)."""
    u_nn: float
    """NN output [V], eq. (23) (0 when use_nn is off)."""
    y_m: float
    """Hedged plant-model output [rad], eq. (13)."""
    e_1: float
    """y_m − y [rad]."""
    e_hat: tuple[float, float]
    """Error-observer state ê [rad, rad/s], eq. (31)."""
    rejected: bool = False
    """True when the inputs (or the result) were not finite: the state was not advanced and the
    previous command is held."""
    teaching: float = 0.0
    """The NN's teaching signal Êᵀ P b̄ of (32) [rad-equivalent] (teaching "correction": −κ d̂_eq): how
    far u_nn is from the modelling error Φ as the error observer sees it (0 when use_nn is off)."""


class ControllerState(NamedTuple):
    x_c: float
    """C(s) state."""
    x_m: tuple[float, float]
    """Plant-model state ξ_m [rad, rad/s]."""
    x_dc: float
    """K(s) state."""
    e_hat: tuple[float, float]
    """Observer state ê."""
    u_past: tuple[float, ...]
    """u[k−1], u[k−2], ... [V] (most recent first)."""
    y_past: tuple[float, ...]
    """y[k−1], y[k−2], ... [rad] (most recent first)."""
    M: np.ndarray
    """Output weights M̂, shape (n_hidden,)."""
    N: np.ndarray
    """Input weights N̂, shape (n_inputs, n_hidden)."""
    last: ControllerOutput
    """The previous output (held when an input is rejected)."""


def _floats(*arrays: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for a in arrays for v in a.ravel())


@dataclass(frozen=True)
class Controller:
    """Parameters plus everything derived from them once (discrete filters, P b̄)."""

    params: ControllerParams = field(default_factory=ControllerParams)
    design: Design = field(init=False, repr=False)
    switches: tuple[bool, bool, bool, bool] = field(init=False, repr=False)
    """(η holds u[k] (nn_input_u "now"), teaching "correction", teaching "input", e-modification),
    decided once here rather than by comparing strings every sample."""
    coefficients: tuple = field(init=False, repr=False)
    """The design as plain floats, for the scalar arithmetic of :func:`step`: C(s), K(s), the model,
    the observer (A, its e_1 column), P b̄, and (the observer's u_nn − u_dc column, Design.correction)."""

    def __post_init__(self) -> None:
        d = Design.from_params(self.params)
        known_input = d.observer.B[:, 1] if d.observer.B.shape[1] > 1 else np.zeros(2)
        object.__setattr__(self, "design", d)
        p = self.params
        object.__setattr__(self, "switches", (p.nn_input_u == "now", p.teaching == "correction",
                                              p.teaching == "input", p.modification == "e"))
        object.__setattr__(self, "coefficients", (
            _floats(d.lead_c.A, d.lead_c.B, d.lead_c.C, d.lead_c.D),
            _floats(d.lead_k.A, d.lead_k.B, d.lead_k.C, d.lead_k.D),
            _floats(d.model.A, d.model.B),
            _floats(d.observer.A, d.observer.B[:, 0]),
            _floats(d.p_b),
            _floats(known_input) + d.correction))

    def initial_state(self) -> ControllerState:
        p = self.params
        rng = np.random.default_rng(p.seed)
        n = rng.uniform(-p.init_weight_scale, p.init_weight_scale, (p.n_inputs, p.n_hidden))
        d = p.delay_samples
        zero = ControllerOutput(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0))
        return ControllerState(
            x_c=0.0, x_m=(0.0, 0.0), x_dc=0.0, e_hat=(0.0, 0.0),
            u_past=(0.0,) * ((p.n_u_delays - 1) * d + 1), y_past=(0.0,) * ((p.n_y_delays - 1) * d),
            M=np.zeros(p.n_hidden), N=n, last=zero)


def nn_input(p: ControllerParams, state: ControllerState, y: float, u: float = 0.0) -> np.ndarray:
    """η of (22): [1, u[k−1], u[k−1−d], ..., y[k], y[k−d], ...]; with nn_input_u "now",
    [1, u, u[k−d], u[k−2d], ..., y[k], ...] for this sample's ``u``."""
    d = p.delay_samples
    u_past, y_past = state.u_past, state.y_past
    held = u_past[::d] if p.nn_input_u == "previous" else (u, *u_past[d - 1::d][:p.n_u_delays - 1])
    return np.array([1.0, *held, y, *y_past[d - 1::d]])


NOW_ITERATIONS = 100
"""At most this many steps of :func:`solve_now` (bisection alone needs about 60 for a bracket of
a few volts to shrink to rounding)."""
NOW_ROUNDING = 4 * np.finfo(float).eps
"""|g(u)| at which :func:`solve_now` stops, relative to 1 + |a| + Σ|M̂_j| (the size of the terms
g adds up): a few roundings."""


def solve_now(p: ControllerParams, state: ControllerState, y: float, a: float
              ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, int]:
    """(15) with η of (22) holding u itself: the root of g(u) = u + M̂ᵀσ(a_s N̂ᵀη(u)) − a, where
    a = u_lc + u_dc; returns u, η(u), N̂ᵀη(u), σ, and the steps taken.

    η is affine in u (its second entry), so N̂ᵀη(u) = s_0 + u n with n the second row of N̂; g is
    smooth, and since |u_nn| ≤ Σ|M̂_j| its root lies in [a − Σ|M̂_j|, a + Σ|M̂_j|]. Newton's
    method from u[k−1] (the command of the sample before), with g'(u) = 1 + a_s Σ M̂_j σ_j(1 − σ_j) n_j,
    kept inside that bracket, which each step narrows by g's sign: a Newton step that leaves the
    bracket (or meets g' ≤ 0) is replaced by bisection, so it converges whatever the weights,
    quadratically once close (tests/unit/test_controller.py: residual ≤ 1e-12). Where g has
    several roots (g' < 0 somewhere) it finds one in the bracket, from the previous command."""
    eta = nn_input(p, state, y, 0.0)
    s0, n = eta @ state.N, state.N[1]
    M, slope = state.M, p.sigmoid_slope
    bound = float(np.abs(M).sum())
    lo, hi = a - bound, a + bound
    tolerance = NOW_ROUNDING * (1.0 + abs(a) + bound)
    u = min(max(state.u_past[0], lo), hi)
    steps = 0
    while steps < NOW_ITERATIONS:
        sig = expit(slope * (s0 + u * n))
        g = u + float(M @ sig) - a
        if abs(g) <= tolerance or hi <= lo:
            break
        if g > 0.0:
            hi = u
        else:
            lo = u
        dg = 1.0 + slope * float(M @ (sig * (1.0 - sig) * n))
        newton = u - g / dg if dg > 0.0 else math.nan
        u = newton if lo < newton < hi else 0.5 * (lo + hi)
        steps += 1
    eta[1] = u
    s = s0 + u * n
    return u, eta, s, expit(slope * s), steps


class Update(NamedTuple):
    """What :func:`advance` needs of the sample :func:`output` computed, besides the state."""

    y: float
    e_d: float
    e_1: float
    v: float
    """The hedged model's input u_lc − u_h (13)."""
    u: float
    r: float
    """The teaching signal (ControllerOutput.teaching)."""
    known: float
    """u_nn − u_dc, the known part of the input of (16) (the observer's with teaching "input")."""
    eta: np.ndarray | None
    """η of (22) and the hidden layer's input and output (None when use_nn is off)."""
    s: np.ndarray | None
    sig: np.ndarray | None


def output(ctrl: Controller, state: ControllerState, y: float, y_d: float
           ) -> tuple[ControllerOutput, Update | None]:
    """This sample's outputs, and what advancing the state needs (None: the inputs or the result
    were not finite, the previous command is held and the state stays as it is). A node publishes
    u before it calls :func:`advance`, so that the NN's update is off the loop's serial path."""
    if not (math.isfinite(y) and math.isfinite(y_d)):
        return state.last._replace(rejected=True), None
    p = ctrl.params
    (_, _, cc, cd), (_, _, kc, kd), _, _, (pb1, pb2, pb3), (_, _, kappa, g_w, g_1, g_2) = ctrl.coefficients

    e_d = y_d - y
    u_lc = cc * state.x_c + cd * e_d
    y_m = state.x_m[0]  # c_mᵀ ξ_m with c_m = [1, 0] (2); the ZOH model has no feedthrough
    e_1 = y_m - y
    u_dc = kc * state.x_dc + kd * e_1 if p.use_dc else 0.0

    now, correction, _, _ = ctrl.switches
    if p.use_nn and now:
        _, eta, s, sig, _ = solve_now(p, state, y, u_lc + u_dc)
        u_nn = float(state.M @ sig)
    elif p.use_nn:
        eta = nn_input(p, state, y)
        s = eta @ state.N
        sig = expit(p.sigmoid_slope * s)
        u_nn = float(state.M @ sig)
    else:
        eta = s = sig = None
        u_nn = 0.0

    u = u_lc + u_dc - u_nn
    lim = p.u_lim_hat
    u_h = (u - (lim if u > lim else (-lim if u < -lim else u))) if p.use_hedge else 0.0
    v = u_lc - u_h

    eh1, eh2 = state.e_hat
    if not p.use_nn:
        r = 0.0
    elif correction:
        r = kappa * (u_dc + g_w * (e_1 - eh1) - g_1 * eh1 - g_2 * eh2)
    else:
        r = pb1 * eh1 + pb2 * eh2 + pb3 * state.x_dc
    if not math.isfinite(u):
        return state.last._replace(rejected=True), None
    out = ControllerOutput(u, u_lc, u_dc, u_nn, y_m, e_1, (eh1, eh2), False, r)
    return out, Update(y, e_d, e_1, v, u, r, u_nn - u_dc, eta, s, sig)


def advance(ctrl: Controller, state: ControllerState, out: ControllerOutput, update: Update | None
            ) -> ControllerState:
    """The state at k + 1 after the sample whose :func:`output` was ``out`` and ``update``: the
    filters by their discretization, the NN weights by an Euler step of (32)."""
    if update is None:
        return state
    p = ctrl.params
    (ca, cb, _, _), (ka, kb, _, _), (ma11, ma12, ma21, ma22, mb1, mb2), \
        (oa11, oa12, oa21, oa22, ob1, ob2), _, (oi1, oi2, *_) = ctrl.coefficients
    y, e_d, e_1, v, u, r, known, eta, s, sig = update
    M, N = state.M, state.N
    _, _, observes_input, e_modified = ctrl.switches
    if p.use_nn:
        dsig = p.sigmoid_slope * sig * (1.0 - sig)
        dt = p.dt
        leak = p.sigma_mod * abs(r) if e_modified else p.sigma_mod
        M = M - (dt * p.gamma_m) * ((sig - dsig * s) * r + leak * M)
        N = N - (dt * p.gamma_n) * (eta[:, None] * ((r * state.M) * dsig) + leak * N)
    xm1, xm2 = state.x_m
    eh1, eh2 = state.e_hat
    eh1, eh2 = oa11 * eh1 + oa12 * eh2 + ob1 * e_1, oa21 * eh1 + oa22 * eh2 + ob2 * e_1
    if observes_input:
        eh1, eh2 = eh1 + oi1 * known, eh2 + oi2 * known
    return ControllerState(
        x_c=ca * state.x_c + cb * e_d,
        x_m=(ma11 * xm1 + ma12 * xm2 + mb1 * v, ma21 * xm1 + ma22 * xm2 + mb2 * v),
        x_dc=ka * state.x_dc + kb * e_1,
        e_hat=(eh1, eh2),
        u_past=(u,) + state.u_past[:-1],
        y_past=((y,) + state.y_past[:-1]) if state.y_past else (),
        M=M, N=N, last=out)


def step(ctrl: Controller, state: ControllerState, y: float, y_d: float
         ) -> tuple[ControllerState, ControllerOutput]:
    """Advance the controller by one sample; returns the new state and this sample's outputs."""
    out, update = output(ctrl, state, y, y_d)
    return advance(ctrl, state, out, update), out
