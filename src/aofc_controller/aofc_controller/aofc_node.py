"""aofc_node: one controller step (15) per encoder sample; publishes u and its internals.

lockstep: the step for stamp t runs once both `encoders` and `reference` for t have arrived;
a repeated sample (the plant resends an unanswered one) is answered again with the stored
output. realtime: each encoder sample is answered at once with the latest reference.
Its /diagnostics status (1 Hz) has the rig_common.health timing figures, the rejected inputs,
the NN weight norms and, over the statistics window, the RMS of the model-following error
e_1 = y_m − y and of the NN's teaching signal (its view of Φ − u_nn).
"""
from __future__ import annotations

import math
import time
from collections import deque

import numpy as np
from rclpy.node import Node

from rig_common import messages, topics
from rig_common.diagnostics import Diagnostics
from rig_common.health import ERROR, OK
from rig_common.parameters import DataclassParameters, Spec
from rig_common.runtime import MODE_SPECS, ModeOptions, main as node_main

from . import controller as ctl
from .params import ControllerParams

PENDING_LIMIT = 10_000
"""Lockstep: unpaired samples or references held before the stale ones are dropped
(a bag player may run ~2 s of reference ahead of the graph)."""
STRUCTURE = "sets the controller's structure or initial state: fixed once running"
CONTROLLER_SPECS = {
    "dt": Spec("control period [s] (the paper's 1 kHz)", 1e-5, 1.0, True),
    "c_gain": Spec("K1 of C(s) = K1 (s + b1)/(s + a1) [V/rad], eq. (4)", 0.0, None),
    "c_zero": Spec("b1 of C(s) [1/s]", 0.0, None),
    "c_pole": Spec("a1 of C(s) [1/s]", 0.0, None),
    "model_gain": Spec("K_n of the plant model (36) [rad/(V s^2)]", 0.0, None),
    "model_pole": Spec("c of the plant model (36) [1/s]", 0.0, None),
    "k_gain": Spec("gain of K(s) = k (s + z)/(s + p) [V/rad], eq. (25)", 0.0, None),
    "k_zero": Spec("zero z of K(s) [1/s]", 0.0, None),
    "k_pole": Spec("pole p of K(s) [1/s]", 0.0, None),
    "u_lim_hat": Spec("saturation level of the hedge estimate g_hat(u) [V]", 0.0, None),
    "observer_pole_re": Spec("real part of the error-observer poles (31) [1/s]", None, 0.0),
    "observer_pole_im": Spec("imaginary part of the error-observer poles (31) [1/s]"),
    "n_hidden": Spec(f"hidden neurons of the NN (23); {STRUCTURE}", 1, 1000, True),
    "n_u_delays": Spec(f"delayed u values in eta (22); {STRUCTURE}", 1, 100, True),
    "n_y_delays": Spec(f"delayed y values in eta (22); {STRUCTURE}", 1, 100, True),
    "gamma_m": Spec("adaptation gain Gamma_M of (32)", 0.0, None),
    "gamma_n": Spec("adaptation gain Gamma_N of (32)", 0.0, None),
    "sigma_mod": Spec("sigma-modification constant k of (32)", 0.0, None),
    "delay_samples": Spec(f"NN input delay d in samples (22); {STRUCTURE}", 1, 10000, True),
    "sigmoid_slope": Spec("slope a of the sigmoid 1/(1 + exp(-a x))", 0.0, None),
    "init_weight_scale": Spec(f"N_hat(0) uniform in +-scale; {STRUCTURE}", 0.0, None, True),
    "seed": Spec(f"seed of N_hat(0); {STRUCTURE}", 0, None, True),
    "lyapunov_q": Spec("Q = q I in the Lyapunov equation (28)", 0.0, None),
    "discretization": Spec("discretization of C(s) and K(s): zoh or tustin", read_only=True),
    "use_dc": Spec("add u_dc, the RIC output (off: Fig. 13b)"),
    "use_nn": Spec("add u_nn and adapt the NN (off: Fig. 13a)"),
    "use_hedge": Spec("feed u_h = u - g_hat(u) into the model (13) (off: Fig. 14a)"),
}


class AofcNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("aofc_node", **kwargs)
        self._mode = DataclassParameters(self, ModeOptions(), MODE_SPECS).value
        params = DataclassParameters(self, ControllerParams(), CONTROLLER_SPECS, on_change=self._set_params,
                                     check=ctl.Controller)  # refuses e.g. a K(s) that destabilises (27)
        self._controller = ctl.Controller(params.value)
        self._state = self._controller.initial_state()
        self._samples: dict[int, float] = {}
        self._references: dict[int, float] = {}
        self._y_d: float | None = None
        self._answered: tuple[int, ctl.ControllerOutput] | None = None
        self.counts = {"steps": 0, "malformed": 0, "rejected": 0}
        self._period_ns = round(params.value.dt * 1e9)
        self.diagnostics = Diagnostics(self, "aofc_node: controller", "aofc_controller", self._period_ns,
                                       not self._mode.lockstep, self._status)
        window = max(1, round(self.diagnostics.health.thresholds.window_s / params.value.dt))
        self._errors: deque[tuple[float, float]] = deque(maxlen=window)
        """(e_1, teaching signal) of the latest steps."""

        self._command = messages.JointStateWriter(self, topics.COMMAND, topics.MOTOR, "effort")
        self._internals = messages.JointStateWriter(self, topics.INTERNALS_TOPIC, topics.INTERNALS, "position")
        messages.subscribe(self, topics.ENCODERS, topics.DISKS, "position", self._on_sample, self._reject)
        messages.subscribe(self, topics.REFERENCE, topics.DISKS[2:], "position", self._on_reference, self._reject)

    def _set_params(self, params: ControllerParams) -> None:
        """Gains and switches may change at run time; the state (filters, NN) carries over."""
        self._controller = ctl.Controller(params)

    def _reject(self, reason: str) -> None:
        self.counts["malformed"] += 1
        self.diagnostics.health.note_rejected()
        self.get_logger().warning(f"rejected a message on {reason}", throttle_duration_sec=1.0)

    def _on_sample(self, ns: int, angles: tuple[float, ...]) -> None:
        if not self._mode.lockstep:
            if self._y_d is not None:
                self._step(ns, angles[2], self._y_d)
            return
        if self._answered is not None and ns <= self._answered[0]:
            if ns == self._answered[0]:
                self._publish(ns, self._answered[1])  # a resent sample: the same answer again
            return
        self._samples[ns] = angles[2]
        self._try_step(ns)

    def _on_reference(self, ns: int, y_d: tuple[float]) -> None:
        if not self._mode.lockstep:
            self._y_d = y_d[0]
            return
        if self._answered is None or ns > self._answered[0]:
            self._references[ns] = y_d[0]
            self._try_step(ns)

    def _try_step(self, ns: int) -> None:
        if ns in self._samples and ns in self._references:
            self._step(ns, self._samples.pop(ns), self._references.pop(ns))
            # Stamps are stepped in order, so nothing older than ns waits here in a sound run;
            # prune only what a stray publisher could pile up, not on every sample.
            for store in (self._samples, self._references):
                if len(store) > PENDING_LIMIT:
                    for old in [s for s in store if s < ns]:
                        del store[old]

    def _step(self, ns: int, y: float, y_d: float) -> None:
        self._state, out = ctl.step(self._controller, self._state, y, y_d)
        self.counts["steps"] += 1
        health = self.diagnostics.health
        if out.rejected:
            self.counts["rejected"] += 1
            health.note_rejected()
            self.get_logger().warning("non-finite sample or reference: holding the last command",
                                      throttle_duration_sec=1.0)
        self._answered = (ns, out)
        self._publish(ns, out)
        self._errors.append((out.e_1, out.teaching))
        now = time.monotonic_ns()
        health.note_input(now)  # a sample and its reference: the controller's input is stale when steps stop
        health.note_sample(now)
        if not self._mode.lockstep:  # stamps are wall time: the sample's age when its command goes out
            latency = time.time_ns() - ns
            health.note_latency(latency)
            if latency > self._period_ns:
                health.note_miss()

    def _status(self, now: int) -> tuple[int, list[str], dict[str, str]]:
        state = self._state
        m_norm, n_norm = float(np.linalg.norm(state.M)), float(np.linalg.norm(state.N))
        errors = np.array(self._errors).reshape(-1, 2)
        e_rms, r_rms = (np.sqrt(np.mean(np.square(errors), axis=0)) if len(errors) else (math.nan, math.nan))
        values = {"nn_weight_norm_M": f"{m_norm:.6g}", "nn_weight_norm_N": f"{n_norm:.6g}",
                  "model_error_rms_rad": f"{e_rms:.6g}", "phi_tracking_error_rms": f"{r_rms:.6g}",
                  "rejected_inputs": str(self.counts["rejected"]), "malformed_messages": str(self.counts["malformed"])}
        if not (math.isfinite(m_norm) and math.isfinite(n_norm)):
            return ERROR, ["NN weights are not finite"], values
        return OK, [], values

    def _publish(self, ns: int, out: ctl.ControllerOutput) -> None:
        self._command.publish(ns, [out.u])
        self._internals.publish(ns, [out.u_lc, out.u_dc, out.u_nn, out.y_m, out.e_1, *out.e_hat])


def main(args: list[str] | None = None) -> int:
    return node_main("aofc_node", AofcNode, args)
