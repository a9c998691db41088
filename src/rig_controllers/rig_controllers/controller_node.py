"""controller_node: hosts any registered controller (``-p controller:=NAME``, rig_controllers.registry)
and runs it one sample per encoder message; publishes u and the controller's internals.

lockstep: the step for stamp t runs once both `encoders` and `reference` for t have arrived
(rig_common.lockstep.Receiver); a repeated sample (the plant resends an unanswered one) is
answered again with the stored output. realtime: each encoder sample is answered at once with
the latest reference. It declares the hosted controller's parameter dataclass as its parameters;
a change is judged and the controller redesigned away from the loop and taken at a sample boundary
(rig_common.parameter_changes), the state carrying over. Its /diagnostics status (1 Hz) has the
rig_common.health timing figures, the rejected inputs, and the controller's own values
(HostedController.status, and the RMS of its WINDOWED values over the statistics window).
An answer that is not finite leaves as 0 V (interface.host_output), counted and logged.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import partial

import numpy as np

from rig_common import side, topics
from rig_common.executable import main as node_main
from rig_common.health import ERROR, OK, Ring
from rig_common.lockstep import Ready, Receiver, Repeat
from rig_common.node import Group, ModeOptions, RigNode, Status
from rig_common.parameters import ParameterError
from rig_common.redesign import Redesigner
from rig_common.schema import param, parameter_set

from . import registry
from .interface import HostedController, Output, host_advance, host_output


@dataclass(frozen=True)
@parameter_set
class ControllerChoice:
    """Which controller the node hosts (docs/controllers.md)."""

    controller: str = param(registry.PAPER, "the hosted controller: a name registered under the entry-point group "
                            "rig.controllers (`rig controller list`) or module:Class; its parameters are the "
                            "node's", read_only=True)


def design(hosted: type[HostedController], name: str, value, build=None) -> HostedController | None:
    """The hosted controller built for ``value`` when it is the controller's parameters (by ``build(hosted,
    value)``, e.g. in a worker process; default: here), or a ValueError that names the controller."""
    if not isinstance(value, hosted.Params):
        return None
    try:
        return hosted(value) if build is None else build(hosted, value)
    except (ValueError, TypeError) as error:
        raise ValueError(f"controller {name!r} refuses its parameters: {error}") from None


class ControllerNode(RigNode):
    PARAMETERS = (Group(ModeOptions), Group(ControllerChoice))
    DIAGNOSTIC = ("controller", "rig_controllers")
    NAME = "controller_node"
    DEFAULT = registry.PAPER
    """The controller whose parameters the node's class lists (its config file, --help)."""
    hosted: type[HostedController] | None = None
    """The hosted controller's class, once the ``controller`` parameter is declared."""

    _redesigner: Redesigner | None = None
    """Realtime: where a run-time set's redesign is built, away from the loop's interpreter (rig_common.redesign)."""

    _HOSTED_AT = len(PARAMETERS)
    """Where parameter_groups() puts the hosted controller's group: after the controller's choice."""

    @classmethod
    def parameter_groups(cls) -> tuple[Group, ...]:
        groups = super().parameter_groups()
        return (*groups[:cls._HOSTED_AT], Group(registry.find(cls.DEFAULT).Params), *groups[cls._HOSTED_AT:])

    def hosted_group(self, group: Group) -> Group:
        if group.cls is not self.parameter_groups()[self._HOSTED_AT].cls:
            return group
        name = self.params(ControllerChoice).controller
        try:
            self.hosted = registry.find(name)
        except registry.UnknownController as error:
            raise ParameterError(str(error)) from None
        return Group(self.hosted.Params)

    def __init__(self, **kwargs) -> None:
        super().__init__(self.NAME, **kwargs)
        self.controller: HostedController = self.prepared(self.hosted.Params)
        """The controller's design; its parameters are those in force."""
        self._state = self.controller.initial_state()
        self._lockstep = Receiver[Output](("sample", "reference"))
        self._y_d: float | None = None
        self.counts.update(steps=0, rejected=0)
        window = max(1, round(self.health.thresholds.window_s / self.sample_period_s()))
        self._windowed = [Ring("d", window) for _ in self.hosted.WINDOWED]

        self._command = self.writer(topics.COMMAND)
        self._internals = self.writer(topics.internals_topic(self.hosted.INTERNALS), observed_only=True)
        if self.lockstep:
            on_sample, on_reference = self._on_sample_lockstep, self._on_reference_lockstep
        else:
            on_sample, on_reference = self._on_sample_realtime, self._on_reference_realtime
        self._samples = self.subscribe(topics.ENCODERS, on_sample)
        self.subscribe(topics.REFERENCE, on_reference)
        if not self.lockstep:
            self._redesigner = Redesigner(self.get_logger().warning)

    def sample_period_s(self) -> float:
        return self.params(self.hosted.Params).dt

    def prepare_parameters(self, value) -> HostedController | None:
        """The redesign, which may refuse the values (a K(s) that destabilises (27), say); a
        realtime run-time set's in a worker process (the side thread's: rig_common.redesign)."""
        if self.hosted is None:
            return None
        build = self._redesigner.build if self._redesigner is not None and side.on_side_thread() else None
        return design(self.hosted, self.params(ControllerChoice).controller, value, build)

    def parameter_preparer(self):
        return partial(design, self.hosted, self.params(ControllerChoice).controller)

    def parameters_changed(self, value, prepared) -> None:
        """Gains and switches may change at run time; the state carries over."""
        if isinstance(value, self.hosted.Params):
            self.controller = prepared

    # -- lockstep
    def _on_sample_lockstep(self, ns: int, angles: tuple[float, ...]) -> None:
        if self.outputs_ready():  # else the plant resends it
            self._handle(ns, self._lockstep.receive(ns, angles[2], "sample"))

    def _on_reference_lockstep(self, ns: int, y_d: tuple[float]) -> None:
        self._handle(ns, self._lockstep.receive(ns, y_d[0], "reference"))

    def _handle(self, ns: int, action) -> None:
        if action is None:  # an input held for its pair, or one already answered
            return
        if isinstance(action, Ready):
            y, y_d = action.values
            self._lockstep.answered(ns, (self._advance(y, y_d, *self._answer(ns, y, y_d)), y_d))
        elif isinstance(action, Repeat):
            self._publish(ns, *action.answer)  # a resent sample: the same answer again

    # -- realtime
    def _on_sample_realtime(self, ns: int, angles: tuple[float, ...]) -> None:
        if self._y_d is not None and self.outputs_ready():
            y, y_d = angles[2], self._y_d
            answer = self._answer(ns, y, y_d)
            self.health.note_answer(time.time_ns() - ns)  # stamps are wall time: the sample's age as u goes out
            self._advance(y, y_d, *answer)

    def _on_reference_realtime(self, ns: int, y_d: tuple[float]) -> None:
        self._y_d = y_d[0]

    def _answer(self, ns: int, y: float, y_d: float) -> tuple[Output, object]:
        """One step's u, published at once: advancing the state (:meth:`_advance`) is off the loop's
        serial path."""
        self.sample_starts(ns)
        out, update = host_output(self.controller, self._state, y, y_d)
        self._publish(ns, out, y_d)
        return out, update

    def _advance(self, y: float, y_d: float, out: Output, update) -> Output:
        self._state = host_advance(self.controller, self._state, out, update)
        self.counts["steps"] += 1
        if out.rejected:
            self.counts["rejected"] += 1
            self.health.note_rejected()
            if math.isfinite(y) and math.isfinite(y_d):
                self.log_soon("warning", f"controller {self.params(ControllerChoice).controller!r} gave a non-finite "
                              "answer: 0 V sent, its state held", throttle_s=1.0)
            else:
                self.log_soon("warning", "non-finite sample or reference: holding the last command", throttle_s=1.0)
        if self.counts["steps"] == 1:  # said once the answer is out
            self.loop_closed(f"first sample on {self._samples.topic_name} answered")
        for ring, value in zip(self._windowed, self.controller.windowed(self._state), strict=True):
            ring.append(value)
        self.note_handled()  # a sample and its reference: the controller's input is stale when steps stop
        return out

    def _publish(self, ns: int, out: Output, y_d: float) -> None:
        self._command.publish(ns, [out.u])
        self._internals.publish(ns, [*out.internals, y_d])

    def destroy_node(self) -> None:
        if self._redesigner is not None:
            self._redesigner.close()
        super().destroy_node()

    def status(self, now: int) -> Status:
        errors, values = self.controller.status(self._state)
        values = {**values, **{key: f"{_rms(ring.values()):.6g}" for key, ring in zip(self.hosted.WINDOWED,
                                                                                        self._windowed, strict=True)},
                  "rejected_inputs": str(self.counts["rejected"])}
        return (ERROR if errors else OK), errors, values


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else math.nan


def main(args: list[str] | None = None) -> int:
    return node_main(ControllerNode.NAME, ControllerNode, args)
