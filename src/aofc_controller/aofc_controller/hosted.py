"""The paper's controller as a rig_controllers.interface.HostedController (``aofc``), and its
K(s) loop without the NN (``dob``): the plain disturbance observer beside it.

Both step :mod:`aofc_controller.controller` itself: the same arithmetic, so the same numbers.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from rig_controllers.interface import HostedController, Output

from rig_common.schema import param, parameter_set, spec

from . import controller as ctl
from .params import ControllerParams


class Aofc(HostedController):
    """u = u_lc + u_dc − u_nn of (15) (aofc_controller.controller), with its internals and status."""

    Params = ControllerParams
    INTERNALS = ("u_lc", "u_dc", "u_nn", "y_m", "e_1", "e_hat1", "e_hat2")
    WINDOWED = ("model_error_rms_rad", "phi_tracking_error_rms")
    """The RMS of e_1 = y_m − y and of the NN's teaching signal (its view of Φ − u_nn)."""

    def __init__(self, params: ControllerParams) -> None:
        super().__init__(params)
        self.law = ctl.Controller(params)

    def initial_state(self) -> ctl.ControllerState:
        return self.law.initial_state()

    def output(self, state: ctl.ControllerState, y: float, y_d: float):
        out, update = ctl.output(self.law, state, y, y_d)
        return Output(out.u, self.internals(out), out.rejected), (out, update)

    @staticmethod
    def internals(out: ctl.ControllerOutput) -> tuple[float, ...]:
        """The values of INTERNALS in this sample's output."""
        return (out.u_lc, out.u_dc, out.u_nn, out.y_m, out.e_1, *out.e_hat)

    def advance(self, state: ctl.ControllerState, out: Output, update) -> ctl.ControllerState:
        return ctl.advance(self.law, state, *update)

    def windowed(self, state: ctl.ControllerState) -> tuple[float, float]:
        return state.last.e_1, state.last.teaching

    def status(self, state: ctl.ControllerState) -> tuple[list[str], dict[str, str]]:
        m_norm, n_norm = float(np.linalg.norm(state.M)), float(np.linalg.norm(state.N))
        values = {"nn_weight_norm_M": f"{m_norm:.6g}", "nn_weight_norm_N": f"{n_norm:.6g}"}
        return ([] if np.isfinite(m_norm) and np.isfinite(n_norm) else ["NN weights are not finite"]), values


def _same(name: str):
    """A field declared as ControllerParams declares ``name`` (one declaration of each fact)."""
    field = {f.name: f for f in dataclasses.fields(ControllerParams)}[name]
    p = spec(ControllerParams, name)
    rules = {key: getattr(p, key) for key in ("ge", "gt", "le", "lt") if getattr(p, key) is not None}
    rules.update({key: getattr(p, key) for key in ("choices", "read_only") if getattr(p, key)})
    return param(field.default, p.description, p.unit, **rules)


@dataclass(frozen=True)
@parameter_set
class DobParams:
    """The paper's loop without its NN: the lead C(s) of (4), the hedged plant model (13) and the RIC
    K(s) of (25) on e_1 = y_m − y. K(s) with the model is a disturbance observer: the loop P_n K/(1 +
    P_n K) = Q(s) of (7) is its Q-filter, and u_dc its estimate of the input disturbance. The printed
    gains (ControllerParams's defaults, declared there): this is the paper's own design, so
    `rig compare aofc dob` measures what the NN adds, nothing else."""

    dt: float = _same("dt")
    c_gain: float = _same("c_gain")
    c_zero: float = _same("c_zero")
    c_pole: float = _same("c_pole")
    model_gain: float = _same("model_gain")
    model_pole: float = _same("model_pole")
    k_gain: float = _same("k_gain")
    k_zero: float = _same("k_zero")
    k_pole: float = _same("k_pole")
    u_lim_hat: float = _same("u_lim_hat")
    discretization: str = _same("discretization")
    use_hedge: bool = _same("use_hedge")

    def paper(self) -> ControllerParams:
        """The same loop as the paper's controller with use_nn off."""
        return ControllerParams(use_nn=False, **dataclasses.asdict(self))


class Dob(Aofc):
    """:class:`DobParams`: the paper's controller with use_nn off; internals without the NN's."""

    Params = DobParams
    INTERNALS = ("u_lc", "u_dc", "y_m", "e_1")
    WINDOWED = ("model_error_rms_rad",)

    def __init__(self, params: DobParams) -> None:
        HostedController.__init__(self, params)
        self.law = ctl.Controller(params.paper())

    @staticmethod
    def internals(out: ctl.ControllerOutput) -> tuple[float, ...]:
        return (out.u_lc, out.u_dc, out.y_m, out.e_1)

    def windowed(self, state: ctl.ControllerState) -> tuple[float]:
        return (state.last.e_1,)

    def status(self, state: ctl.ControllerState) -> tuple[list[str], dict[str, str]]:
        return [], {}
