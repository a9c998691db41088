"""Many controllers stepped together on arrays, for sweeps over plants and over open choices.

The arithmetic of :func:`aofc_controller.controller.step`, written for arrays with one entry
per copy (tests/unit/test_controller.py holds the two equal). Each copy has its own parameters
(coefficients, delay d, slope, switches, N̂(0)); only the NN's shape and the period are
shared. One difference: nothing is rejected. A copy whose inputs turn non-finite keeps
computing and its outputs turn non-finite too, so a diverged run shows as such instead of
holding its last command.
"""
from __future__ import annotations

from dataclasses import fields
from types import SimpleNamespace
from typing import NamedTuple, Sequence

import numpy as np
from scipy.special import expit

from .controller import NOW_ITERATIONS, NOW_ROUNDING, Controller
from .params import ControllerParams

SHARED = ("dt", "n_hidden", "n_u_delays", "n_y_delays")
"""What the copies of one batch must have in common: the period and the arrays' shapes."""


class BatchOutput(NamedTuple):
    """Per copy, as in ControllerOutput: u, u_lc, u_dc, u_nn [V], y_m [rad], ê [rad, rad/s]."""

    u: np.ndarray
    u_lc: np.ndarray
    u_dc: np.ndarray
    u_nn: np.ndarray
    y_m: np.ndarray
    e_hat1: np.ndarray
    e_hat2: np.ndarray


def _stacked(buffers: list[tuple[float, ...]]) -> np.ndarray:
    """The copies' past values, most recent first, zero-padded to the longest."""
    out = np.zeros((len(buffers), max(map(len, buffers))))
    for row, values in zip(out, buffers, strict=True):
        row[:len(values)] = values
    return out


class BatchController:
    """One copy per controller, each starting from its ``Controller.initial_state()``;
    ``params``: every ControllerParams field as an array over the copies."""

    def __init__(self, controllers: Sequence[Controller]) -> None:
        first = controllers[0].params
        if any(getattr(c.params, name) != getattr(first, name) for c in controllers for name in SHARED):
            raise ValueError(f"BatchController: the controllers must share {', '.join(SHARED)}")
        self.params = SimpleNamespace(**{f.name: np.array([getattr(c.params, f.name) for c in controllers])
                                         for f in fields(ControllerParams)})
        self.coefficients = [np.array([c.coefficients[g] for c in controllers]).T
                             for g in range(len(controllers[0].coefficients))]
        starts = [c.initial_state() for c in controllers]
        copies = len(controllers)
        zeros = np.zeros(copies)
        self.x_c, self.x_dc = zeros.copy(), zeros.copy()
        self.x_m = (zeros.copy(), zeros.copy())
        self.e_hat = (zeros.copy(), zeros.copy())
        self.u_past = _stacked([s.u_past for s in starts])
        self.y_past = _stacked([s.y_past for s in starts])
        # only the copies with use_nn keep and compute an NN: their indices, weights and constants
        self._nn = np.flatnonzero(self.params.use_nn)
        nn = self._nn
        self.M = np.array([starts[i].M for i in nn]).reshape(len(nn), first.n_hidden)
        self.N = np.array([starts[i].N for i in nn]).reshape(len(nn), first.n_inputs, first.n_hidden)
        p = self.params
        self._slope, self._k = p.sigmoid_slope[nn, None], p.sigma_mod[nn, None]
        self._rate_m, self._rate_n = (first.dt * p.gamma_m[nn])[:, None], (first.dt * p.gamma_n[nn])[:, None, None]
        self._pb = [c[nn] for c in self.coefficients[4]]
        self._kappa, self._g_w, self._g_1, self._g_2 = (c[nn] for c in self.coefficients[5][2:])
        self._correction = p.teaching[nn] == "correction"
        self._e_mod = (p.modification[nn] == "e")[:, None]
        self._input = p.teaching == "input"
        """The copies (all, not only the NN's) whose observer has the input u_nn − u_dc."""
        # η of (22) per NN copy, gathered from the flattened buffers: u[k−1−j·d] (nn_input_u "now":
        # u[k−j·d], the first entry this sample's u, solved in _solve_now), y[k−j·d]
        d, rows = p.delay_samples[nn, None], nn[:, None]
        now = (p.nn_input_u[nn] == "now")[:, None]
        shift = np.maximum(d * np.arange(first.n_u_delays) - now, 0)
        self._u_at = (rows * self.u_past.shape[1] + shift).ravel()
        self._now = np.flatnonzero(now[:, 0])
        """The NN copies (indices among them) whose η holds this sample's u."""
        self._y_at = (rows * self.y_past.shape[1] + d * np.arange(1, first.n_y_delays) - 1).ravel()

    def step(self, y: np.ndarray, y_d: np.ndarray) -> BatchOutput:
        """Advance every copy by one sample."""
        p = self.params
        (ca, cb, cc, cd), (ka, kb, kc, kd), (ma11, ma12, ma21, ma22, mb1, mb2), \
            (oa11, oa12, oa21, oa22, ob1, ob2), _, (oi1, oi2, *_) = self.coefficients
        e_d = y_d - y
        u_lc = cc * self.x_c + cd * e_d
        xm1, xm2 = self.x_m
        y_m = xm1
        e_1 = y_m - y
        u_dc = np.where(p.use_dc, kc * self.x_dc + kd * e_1, 0.0)

        eh1, eh2 = self.e_hat
        u_nn = np.zeros_like(y)
        if len(self._nn):
            nn = self._nn
            u_nn[nn] = self._nn_step(y[nn], self.x_dc[nn], eh1[nn], eh2[nn], u_lc[nn], u_dc[nn], e_1[nn])

        u = u_lc + u_dc - u_nn
        u_h = np.where(p.use_hedge, u - np.clip(u, -p.u_lim_hat, p.u_lim_hat), 0.0)
        v = u_lc - u_h
        out = BatchOutput(u, u_lc, u_dc, u_nn, y_m, eh1, eh2)
        self.x_c = ca * self.x_c + cb * e_d
        self.x_m = (ma11 * xm1 + ma12 * xm2 + mb1 * v, ma21 * xm1 + ma22 * xm2 + mb2 * v)
        self.x_dc = ka * self.x_dc + kb * e_1
        self.e_hat = (oa11 * eh1 + oa12 * eh2 + ob1 * e_1, oa21 * eh1 + oa22 * eh2 + ob2 * e_1)
        if self._input.any():
            known = np.where(self._input, u_nn - u_dc, 0.0)
            self.e_hat = (self.e_hat[0] + oi1 * known, self.e_hat[1] + oi2 * known)
        self.u_past = np.column_stack([u, self.u_past[:, :-1]])
        if self.y_past.shape[1]:
            self.y_past = np.column_stack([y, self.y_past[:, :-1]])
        return out

    def _nn_step(self, y: np.ndarray, x_dc: np.ndarray, eh1: np.ndarray, eh2: np.ndarray,
                 u_lc: np.ndarray, u_dc: np.ndarray, e_1: np.ndarray) -> np.ndarray:
        """u_nn of (23) and the Euler step of (32), for the NN copies (inputs: theirs only)."""
        u_ld = u_lc + u_dc
        count = len(y)
        eta = np.column_stack([np.ones_like(y), self.u_past.ravel()[self._u_at].reshape(count, -1), y,
                               self.y_past.ravel()[self._y_at].reshape(count, -1)])
        if len(self._now):
            eta[self._now, 1] = self._solve_now(eta[self._now], u_ld[self._now])
        M_old, N_old, a, k = self.M, self.N, self._slope, self._k
        s = np.einsum("ci,cih->ch", eta, N_old)
        sig = expit(a * s)
        u_nn = np.einsum("ch,ch->c", M_old, sig)
        pb1, pb2, pb3 = self._pb
        w_hat = self._g_w * (e_1 - eh1) - self._g_1 * eh1 - self._g_2 * eh2
        r = np.where(self._correction, self._kappa * (u_dc + w_hat),
                     pb1 * eh1 + pb2 * eh2 + pb3 * x_dc)[:, None]
        dsig = a * sig * (1.0 - sig)
        leak = np.where(self._e_mod, k * np.abs(r), k)
        self.M = M_old - self._rate_m * ((sig - dsig * s) * r + leak * M_old)
        self.N = N_old - self._rate_n * (eta[:, :, None] * ((r * M_old) * dsig)[:, None, :]
                                         + leak[:, :, None] * N_old)
        return u_nn

    def _solve_now(self, eta: np.ndarray, u_ld: np.ndarray) -> np.ndarray:
        """controller.solve_now for the "now" copies at once (their η, u_lc + u_dc): each copy's u."""
        i = self._now
        M, slope = self.M[i], self._slope[i]
        eta = eta.copy()
        eta[:, 1] = 0.0
        s0, n = np.einsum("ci,cih->ch", eta, self.N[i]), self.N[i][:, 1, :]
        bound = np.abs(M).sum(axis=1)
        lo, hi = u_ld - bound, u_ld + bound
        tolerance = NOW_ROUNDING * (1.0 + np.abs(u_ld) + bound)
        u = np.clip(self.u_past[self._nn[i], 0], lo, hi)
        active = np.ones(len(i), dtype=bool)
        for _ in range(NOW_ITERATIONS):
            sig = expit(slope * (s0 + u[:, None] * n))
            g = u + (M * sig).sum(axis=1) - u_ld
            active &= (np.abs(g) > tolerance) & (lo < hi)
            if not active.any():
                break
            hi = np.where(active & (g > 0.0), u, hi)
            lo = np.where(active & (g <= 0.0), u, lo)
            dg = 1.0 + slope[:, 0] * (M * sig * (1.0 - sig) * n).sum(axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                newton = np.where(dg > 0.0, u - g / dg, np.nan)
            u = np.where(active, np.where((lo < newton) & (newton < hi), newton, 0.5 * (lo + hi)), u)
        return u
