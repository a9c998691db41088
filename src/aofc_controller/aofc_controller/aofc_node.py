"""aofc_node: one controller step (15) per encoder sample; publishes u and its internals.

lockstep: the step for stamp t runs once both `encoders` and `reference` for t have arrived
(rig_common.lockstep.Receiver); a repeated sample (the plant resends an unanswered one) is
answered again with the stored output. realtime: each encoder sample is answered at once with
the latest reference. Its /diagnostics status (1 Hz) has the rig_common.health timing figures,
the rejected inputs, the NN weight norms and, over the statistics window, the RMS of the
model-following error e_1 = y_m − y and of the NN's teaching signal (its view of Φ − u_nn).
"""
from __future__ import annotations

import math
import time

import numpy as np

from rig_common import topics
from rig_common.executable import main as node_main
from rig_common.health import ERROR, OK, Ring
from rig_common.lockstep import Ready, Receiver, Repeat
from rig_common.node import Group, ModeOptions, RigNode, Status

from . import controller as ctl
from .params import ControllerParams


class AofcNode(RigNode):
    PARAMETERS = (Group(ModeOptions), Group(ControllerParams))
    DIAGNOSTIC = ("controller", "aofc_controller")

    def __init__(self, **kwargs) -> None:
        super().__init__("aofc_node", **kwargs)
        self.controller: ctl.Controller = self.prepared(ControllerParams)
        """The controller's design; its parameters are those in force."""
        self._state = self.controller.initial_state()
        self._lockstep = Receiver[ctl.ControllerOutput](("sample", "reference"))
        self._y_d: float | None = None
        self.counts.update(steps=0, rejected=0)
        window = max(1, round(self.health.thresholds.window_s / self.sample_period_s()))
        self._e_1, self._teaching = Ring("d", window), Ring("d", window)
        """e_1 and the teaching signal of the latest steps."""

        self._command = self.writer(topics.COMMAND)
        self._internals = self.writer(topics.INTERNALS_TOPIC, observed_only=True)
        if self.lockstep:
            on_sample, on_reference = self._on_sample_lockstep, self._on_reference_lockstep
        else:
            on_sample, on_reference = self._on_sample_realtime, self._on_reference_realtime
        self._samples = self.subscribe(topics.ENCODERS, on_sample)
        self.subscribe(topics.REFERENCE, on_reference)

    def sample_period_s(self) -> float:
        return self.params(ControllerParams).dt

    def prepare_parameters(self, value) -> ctl.Controller | None:
        """The redesign (discretizations, the Lyapunov equation (28)), which refuses e.g. a K(s)
        that destabilises (27)."""
        return ctl.Controller(value) if isinstance(value, ControllerParams) else None

    def parameters_changed(self, value, prepared) -> None:
        """Gains and switches may change at run time; the state (filters, NN) carries over."""
        if isinstance(value, ControllerParams):
            self.controller = prepared

    # -- lockstep
    def _on_sample_lockstep(self, ns: int, angles: tuple[float, ...]) -> None:
        if self.outputs_ready():  # else the plant resends it
            self._handle(ns, self._lockstep.receive(ns, angles[2], "sample"))

    def _on_reference_lockstep(self, ns: int, y_d: tuple[float]) -> None:
        self._handle(ns, self._lockstep.receive(ns, y_d[0], "reference"))

    def _handle(self, ns: int, action) -> None:
        if isinstance(action, Repeat):
            self._publish(ns, *action.answer)  # a resent sample: the same answer again
        elif isinstance(action, Ready):
            y, y_d = action.values
            self._lockstep.answered(ns, (self._advance(*self._answer(ns, y, y_d)), y_d))

    # -- realtime
    def _on_sample_realtime(self, ns: int, angles: tuple[float, ...]) -> None:
        if self._y_d is not None and self.outputs_ready():
            answer = self._answer(ns, angles[2], self._y_d)
            self.health.note_answer(time.time_ns() - ns)  # stamps are wall time: the sample's age as u goes out
            self._advance(*answer)

    def _on_reference_realtime(self, ns: int, y_d: tuple[float]) -> None:
        self._y_d = y_d[0]

    def _answer(self, ns: int, y: float, y_d: float) -> tuple[ctl.ControllerOutput, ctl.Update]:
        """One step's u, published at once: the NN's update (:meth:`_advance`) is off the loop's
        serial path."""
        self.sample_starts(ns)
        out, update = ctl.output(self.controller, self._state, y, y_d)
        self._publish(ns, out, y_d)
        return out, update

    def _advance(self, out: ctl.ControllerOutput, update: ctl.Update) -> ctl.ControllerOutput:
        self._state = ctl.advance(self.controller, self._state, out, update)
        self.counts["steps"] += 1
        if out.rejected:
            self.counts["rejected"] += 1
            self.health.note_rejected()
            self.log_soon("warning", "non-finite sample or reference: holding the last command", throttle_s=1.0)
        if self.counts["steps"] == 1:  # said once the answer is out
            self.loop_closed(f"first sample on {self._samples.topic_name} answered")
        self._e_1.append(out.e_1)
        self._teaching.append(out.teaching)
        self.note_handled()  # a sample and its reference: the controller's input is stale when steps stop
        return out

    def _publish(self, ns: int, out: ctl.ControllerOutput, y_d: float) -> None:
        self._command.publish(ns, [out.u])
        self._internals.publish(ns, [out.u_lc, out.u_dc, out.u_nn, out.y_m, out.e_1, *out.e_hat, y_d])

    def status(self, now: int) -> Status:
        state = self._state
        m_norm, n_norm = float(np.linalg.norm(state.M)), float(np.linalg.norm(state.N))
        e_rms, r_rms = (_rms(ring.values()) for ring in (self._e_1, self._teaching))
        values = {"nn_weight_norm_M": f"{m_norm:.6g}", "nn_weight_norm_N": f"{n_norm:.6g}",
                  "model_error_rms_rad": f"{e_rms:.6g}", "phi_tracking_error_rms": f"{r_rms:.6g}",
                  "rejected_inputs": str(self.counts["rejected"])}
        if not (math.isfinite(m_norm) and math.isfinite(n_norm)):
            return ERROR, ["NN weights are not finite"], values
        return OK, [], values


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else math.nan


def main(args: list[str] | None = None) -> int:
    return node_main("aofc_node", AofcNode, args)
