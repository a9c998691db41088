"""Many copies of one controller stepped together on arrays, for sweeps over plant variations.

The arithmetic of :func:`aofc_controller.controller.step`, written for arrays with one entry
per copy (tests/test_controller.py holds the two equal). One difference: nothing is
rejected. A copy whose inputs turn non-finite keeps computing and its outputs turn
non-finite too, so a diverged run shows as such instead of holding its last command.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.special import expit

from .controller import Controller


class BatchOutput(NamedTuple):
    """Per copy, as in ControllerOutput: u, u_lc, u_dc, u_nn [V], y_m [rad], ê [rad, rad/s]."""

    u: np.ndarray
    u_lc: np.ndarray
    u_dc: np.ndarray
    u_nn: np.ndarray
    y_m: np.ndarray
    e_hat1: np.ndarray
    e_hat2: np.ndarray


class BatchController:
    """``copies`` controllers with the same parameters, each starting from the same
    ``Controller.initial_state()``."""

    def __init__(self, ctrl: Controller, copies: int) -> None:
        self.ctrl = ctrl
        start = ctrl.initial_state()
        zeros = np.zeros(copies)
        self.x_c, self.x_dc = zeros.copy(), zeros.copy()
        self.x_m = (zeros.copy(), zeros.copy())
        self.e_hat = (zeros.copy(), zeros.copy())
        self.u_past = np.zeros((copies, len(start.u_past)))
        self.y_past = np.zeros((copies, len(start.y_past)))
        self.M = np.tile(start.M, (copies, 1))
        self.N = np.tile(start.N, (copies, 1, 1))

    def step(self, y: np.ndarray, y_d: np.ndarray) -> BatchOutput:
        """Advance every copy by one sample."""
        p = self.ctrl.params
        (ca, cb, cc, cd), (ka, kb, kc, kd), (ma11, ma12, ma21, ma22, mb1, mb2), \
            (oa11, oa12, oa21, oa22, ob1, ob2), (pb1, pb2, pb3) = self.ctrl.coefficients
        e_d = y_d - y
        u_lc = cc * self.x_c + cd * e_d
        xm1, xm2 = self.x_m
        y_m = xm1
        e_1 = y_m - y
        u_dc = kc * self.x_dc + kd * e_1 if p.use_dc else np.zeros_like(y)

        eh1, eh2 = self.e_hat
        if p.use_nn:
            d = p.delay_samples
            eta = np.column_stack([np.ones_like(y), self.u_past[:, ::d], y, self.y_past[:, d - 1::d]])
            s = np.einsum("ci,cih->ch", eta, self.N)
            sig = expit(p.sigmoid_slope * s)
            u_nn = np.einsum("ch,ch->c", self.M, sig)
            r = (pb1 * eh1 + pb2 * eh2 + pb3 * self.x_dc)[:, None]
            dsig = p.sigmoid_slope * sig * (1.0 - sig)
            M_old = self.M
            self.M = M_old - (p.dt * p.gamma_m) * ((sig - dsig * s) * r + p.sigma_mod * M_old)
            self.N = self.N - (p.dt * p.gamma_n) * (eta[:, :, None] * ((r * M_old) * dsig)[:, None, :]
                                                    + p.sigma_mod * self.N)
        else:
            u_nn = np.zeros_like(y)

        u = u_lc + u_dc - u_nn
        u_h = u - np.clip(u, -p.u_lim_hat, p.u_lim_hat) if p.use_hedge else 0.0
        v = u_lc - u_h
        out = BatchOutput(u, u_lc, u_dc, u_nn, y_m, eh1, eh2)
        self.x_c = ca * self.x_c + cb * e_d
        self.x_m = (ma11 * xm1 + ma12 * xm2 + mb1 * v, ma21 * xm1 + ma22 * xm2 + mb2 * v)
        self.x_dc = ka * self.x_dc + kb * e_1
        self.e_hat = (oa11 * eh1 + oa12 * eh2 + ob1 * e_1, oa21 * eh1 + oa22 * eh2 + ob2 * e_1)
        self.u_past = np.column_stack([u, self.u_past[:, :-1]])
        if self.y_past.shape[1]:
            self.y_past = np.column_stack([y, self.y_past[:, :-1]])
        return out
