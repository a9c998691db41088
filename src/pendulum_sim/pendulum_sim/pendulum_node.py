"""pendulum_node: owns the plant (33)-(34); publishes encoder samples, /clock and ground truth.

realtime: a 1-kHz wall timer samples the encoders, then integrates one period with the last
applied voltage held (the rig's DAC). lockstep: sample k is published with stamp k·dt on
/clock and `encoders`; the plant integrates only when `motor/applied` answers that stamp.
An unanswered sample is sent again every ``resend_period_s``; after the first answer, one
left unanswered for ``lockstep_timeout_s`` is an error that ends the node (exit status 1).
The plant also subscribes to the command, for the ĝ(u) term of the ground truth Φ (37).
realtime: an applied voltage older than ``input_timeout_ms`` is taken as 0 V (the amplifier is
gone; a real one outputs nothing then). Its /diagnostics status (1 Hz) has the
rig_common.health timing figures: a deadline miss is a sample whose applied voltage had not
come back by the next sample.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from rosgraph_msgs.msg import Clock
from rclpy.node import Node
from rclpy.task import Future

from aofc_controller.params import ControllerParams
from rig_common import messages, topics
from rig_common.diagnostics import Diagnostics
from rig_common.health import ERROR, OK
from rig_common.parameters import DataclassParameters, Spec
from rig_common.runtime import MODE_SPECS, ModeOptions, main as node_main, steady_clock

from . import plant
from .actuator import saturation
from .encoder import EncoderParams, measure
from .plant import PendulumParams, PendulumState

PHYSICAL = "physical constant of eq. (33)-(34)"
PLANT_SPECS = {
    "J1": Spec(f"inertia of disk 1 [kg m^2], {PHYSICAL}; 0.0103, not the printed 0.103 (README)", 0.0, None, True),
    "J2": Spec(f"inertia of disk 2 [kg m^2], {PHYSICAL}", 0.0, None, True),
    "J3": Spec(f"inertia of disk 3 (motor, output) [kg m^2], {PHYSICAL}", 0.0, None, True),
    "K": Spec(f"shaft stiffness [N m/rad], {PHYSICAL}", 0.0, None, True),
    "K_vt": Spec(f"motor gain [N m/V], {PHYSICAL}", 0.0, None, True),
    "T_c": Spec(f"Coulomb level in G(v) [N m], {PHYSICAL}", 0.0, None, True),
    "T_s": Spec(f"stiction torque in G(v) [N m], {PHYSICAL}", 0.0, None, True),
    "v_s": Spec(f"Stribeck velocity [rad/s], {PHYSICAL}", 0.0, None, True),
    "sigma_f": Spec(f"bristle coefficient in the bristle dynamics [N m/rad], {PHYSICAL}", 0.0, None, True),
    "sigma_0": Spec(f"bristle stiffness [N m/rad], {PHYSICAL}", 0.0, None, True),
    "sigma_1": Spec(f"bristle damping [N m s/rad], {PHYSICAL}", 0.0, None, True),
    "sigma_2": Spec(f"viscous damping [N m s/rad], {PHYSICAL}", 0.0, None, True),
    "lugre": Spec("true: LuGre friction (34) on every disk; false: viscous sigma_2 only", read_only=True),
    "dt": Spec("sample period [s]; the paper's 1 kHz", 1e-5, 1.0, True),
    "substeps": Spec("RK4 sub-steps per period (2 passes the convergence test)", 1, 1000, True),
}
ENCODER_SPECS = {
    "counts_per_rev": Spec("encoder resolution [counts/rev] (ECP 205: 16000)", 1, None, True),
    "quantize": Spec("round the angles to whole counts"),
    "noise_std": Spec("standard deviation of additive sensor noise [rad]", 0.0, 1.0),
    "seed": Spec("seed of the noise sequence", 0, None, True),
}


@dataclass(frozen=True)
class TruthParams:
    """The plant model (36) and ĝ(u) against which Φ of (37) is computed; defaults are the
    controller's (aofc_controller.params), so that Φ is the error the controller's NN targets."""

    model_gain: float = ControllerParams.model_gain
    model_pole: float = ControllerParams.model_pole
    u_lim_hat: float = ControllerParams.u_lim_hat

    def __post_init__(self) -> None:
        for name in ("model_gain", "model_pole", "u_lim_hat"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise ValueError(f"truth.{name} must be a finite number > 0, got {getattr(self, name)!r}")


TRUTH_SPECS = {
    "model_gain": Spec("K_n of the plant model (36) used for Phi (37) [rad/(V s^2)]", 0.0, None),
    "model_pole": Spec("c of the plant model (36) used for Phi (37) [1/s]", 0.0, None),
    "u_lim_hat": Spec("saturation level of g_hat(u) used for Phi (37) [V]", 0.0, None),
}


@dataclass(frozen=True)
class RunOptions:
    """max_steps: samples to publish, then stop (0: run until stopped).
    lockstep_timeout_s: wall time an answered run may wait for one answer before failing.
    resend_period_s: wall time after which an unanswered lockstep sample is sent again.
    start_subscribers: sampling starts once `encoders` has this many subscribers (the ground
        truth one fewer; `motor/command`, `motor/applied` and, in lockstep, /clock their peers),
        so that no node misses the first samples.
    input_timeout_ms: realtime: the applied voltage is held at most this long [ms], then taken
        as 0 V. 20: the amplifier watchdog's default timeout, so that plant and amplifier agree."""

    max_steps: int = 0
    lockstep_timeout_s: float = 5.0
    resend_period_s: float = 0.2
    start_subscribers: int = 1
    input_timeout_ms: float = 20.0

    def __post_init__(self) -> None:
        for name in ("max_steps", "start_subscribers"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 0):
                raise ValueError(f"{name} must be an integer >= 0, got {getattr(self, name)!r}")
        for name in ("lockstep_timeout_s", "resend_period_s", "input_timeout_ms"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise ValueError(f"{name} must be a finite number > 0, got {getattr(self, name)!r}")


RUN_SPECS = {
    "max_steps": Spec("samples to publish before stopping (0: until stopped)", 0, None, True),
    "lockstep_timeout_s": Spec("lockstep: wall time [s] to wait for an answer before failing", 0.0, None),
    "resend_period_s": Spec("lockstep: wall time [s] after which an unanswered sample is resent", 0.0, None),
    "start_subscribers": Spec("subscribers of encoders to wait for before the first sample", 0, 1000, True),
    "input_timeout_ms": Spec("realtime: hold the applied voltage at most this long [ms], then take 0 V", 0.0, None),
}


class PendulumNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("pendulum_node", **kwargs)
        self._mode = DataclassParameters(self, ModeOptions(), MODE_SPECS).value
        self._plant = DataclassParameters(self, PendulumParams(), PLANT_SPECS).value
        self._encoder = DataclassParameters(self, EncoderParams(), ENCODER_SPECS, "encoder.",
                                            on_change=self._set_encoder)
        self._truth = DataclassParameters(self, TruthParams(), TRUTH_SPECS, "truth.")
        self._run = DataclassParameters(self, RunOptions(), RUN_SPECS)
        self._period_ns = round(self._plant.dt * 1e9)
        self._x = PendulumState()
        self._k = 0
        self._applied = 0.0
        self._command = 0.0
        self._noise = np.random.default_rng(self._encoder.value.seed)
        self._answer_command: float | None = None
        self._answer_applied: float | None = None
        self._error: str | None = None
        self._sent_at = self._first_sent_at = 0.0
        self._angles = [0.0, 0.0, 0.0]
        self.counts = {"samples": 0, "applied": 0, "rejected_applied": 0, "resent": 0}
        self.done = Future()
        """Completes when the run has published max_steps samples, or failed."""

        self._encoders = messages.JointStateWriter(self, topics.ENCODERS, topics.DISKS, "position")
        self._truth_pub = messages.JointStateWriter(self, topics.GROUND_TRUTH_TOPIC, topics.GROUND_TRUTH, "position")
        self._applied_sub = messages.subscribe(self, topics.APPLIED, topics.MOTOR, "effort", self._on_applied,
                                               self._reject)
        self._command_sub = messages.subscribe(self, topics.COMMAND, topics.MOTOR, "effort", self._on_command,
                                               lambda reason: None)
        self._started = False
        self._applied_at: int | None = None
        """Realtime: monotonic time [ns] the latest applied voltage arrived."""
        self._answered_ns = -1
        """Realtime: the latest sample stamp an applied voltage answered."""
        self._last_sample_ns: int | None = None
        self.diagnostics = Diagnostics(self, "pendulum_node: plant", "ecp205_pendulum", self._period_ns,
                                       not self._mode.lockstep, self._status)
        if self._mode.lockstep:
            self._clock_pub = self.create_publisher(Clock, topics.CLOCK.name, topics.CLOCK.qos)
            self.create_timer(min(0.01, self._run.value.resend_period_s / 2), self._check_answer,
                              clock=steady_clock())
        else:
            self.create_timer(self._plant.dt, self._realtime_tick)

    # -- node state seen by the composition and by node_main
    def finished(self) -> bool:
        limit = self._run.value.max_steps
        return self._error is not None or (limit > 0 and self._k >= limit)

    def exit_code(self) -> int:
        return 1 if self._error is not None else 0

    @property
    def error(self) -> str | None:
        return self._error

    @property
    def steps(self) -> int:
        return self._k

    # -- internals
    def _set_encoder(self, params: EncoderParams) -> None:
        self._noise = np.random.default_rng(params.seed)

    def _sample(self, ns: int) -> None:
        p = self._encoder.value
        w = self._noise.standard_normal(3) if p.noise_std > 0.0 else (0.0, 0.0, 0.0)
        x = self._x
        self._angles = [measure(p, th, p.noise_std * n) for th, n in zip((x.th1, x.th2, x.th3), w)]
        self._encoders.publish(ns, self._angles)
        self.counts["samples"] += 1

    def _send(self, again: bool = False) -> None:
        """Lockstep: /clock and sample k; ``again`` resends the same reading (its noise was drawn)."""
        ns = self._k * self._period_ns
        self._clock_pub.publish(Clock(clock=messages.time_msg(ns)))
        self._sent_at = time.monotonic()
        if again:
            self._encoders.publish(ns, self._angles)
            self.counts["resent"] += 1
        else:
            self._sample(ns)
            self._first_sent_at = self._sent_at
            self.diagnostics.health.note_sample(time.monotonic_ns())

    def _step(self, g: float) -> None:
        """Integrate one period with g(u) held; complete ``done`` after the last sample."""
        self._x = plant.step(self._plant, self._x, g)
        self._k += 1
        if self.finished():
            self.get_logger().info(f"finished: {self.counts}")
            self.done.set_result(True)

    def _graph_is_up(self) -> bool:
        wanted = self._run.value.start_subscribers
        return (self._encoders.subscribers() >= wanted and self._truth_pub.subscribers() >= wanted - 1
                and (not self._mode.lockstep or self._clock_pub.get_subscription_count() >= 1)
                and self._applied_sub.get_publisher_count() >= 1 and self._command_sub.get_publisher_count() >= 1)

    def _check_answer(self) -> None:
        if self.finished():
            return
        if not self._started:
            if self._graph_is_up():
                self._started = True
                self._send()
            else:
                self.get_logger().info("lockstep: waiting for the graph (controller, actuator, reference) to come up",
                                       throttle_duration_sec=5.0)
            return
        now = time.monotonic()
        if self._k > 0 and now - self._first_sent_at > self._run.value.lockstep_timeout_s:
            self._error = (f"lockstep: no applied voltage answered sample {self._k} (t = "
                           f"{self._k * self._plant.dt:.3f} s) within {self._run.value.lockstep_timeout_s} s; "
                           "is every node of the graph running?")
            self.get_logger().error(self._error)
            self.done.set_result(False)
            return
        if now - self._sent_at > self._run.value.resend_period_s:
            self._send(again=True)

    def _on_command(self, ns: int, u: tuple[float]) -> None:
        if not self._mode.lockstep:
            self._command = u[0]
        elif ns == self._k * self._period_ns:
            self._answer_command = u[0]
            self._advance()

    def _reject(self, reason: str) -> None:
        self.counts["rejected_applied"] += 1
        self.diagnostics.health.note_rejected()
        self.get_logger().warning(f"ignored an applied voltage on {reason}", throttle_duration_sec=1.0)

    def _on_applied(self, ns: int, g: tuple[float]) -> None:
        if not math.isfinite(g[0]):
            return self._reject(f"{topics.APPLIED.name}: non-finite value {g[0]!r}")
        now = time.monotonic_ns()
        self.diagnostics.health.note_input(now)
        if not self._mode.lockstep:
            self._applied = g[0]
            self._applied_at = now
            self.counts["applied"] += 1
            if ns > self._answered_ns:
                self._answered_ns = ns
                self.diagnostics.health.note_latency(time.time_ns() - ns)  # stamps are wall time
        elif ns == self._k * self._period_ns:  # else: a repeated answer to a sample already answered
            self._answer_applied = g[0]
            self._advance()

    def _advance(self) -> None:
        """Lockstep: once sample k has both its command (for Φ's ĝ(u)) and its applied voltage,
        publish the ground truth, integrate one period and send sample k + 1. Waiting for both
        makes a command lost at start-up a resend, not a missing ground-truth sample."""
        u, g = self._answer_command, self._answer_applied
        if u is None or g is None or self.finished():
            return
        self._answer_command = self._answer_applied = None
        self.counts["applied"] += 1
        self._truth_pub.publish(self._k * self._period_ns, self._truth_values(self._x, g, u))
        self._step(g)
        if not self.finished():
            self._send()

    def _truth_values(self, x: PendulumState, g: float, u: float) -> list[float]:
        t = self._truth.value
        phi = plant.modelling_error(self._plant, x, g, saturation(u, t.u_lim_hat), t.model_gain, t.model_pole)
        return [phi, x.th1, x.th2, x.th3, x.w1, x.w2, x.w3, x.z1, x.z2, x.z3]

    def _realtime_tick(self) -> None:
        if self.finished():
            return
        if not self._started:
            self._started = self._graph_is_up()
            if not self._started:
                return
        now = time.monotonic_ns()
        health = self.diagnostics.health
        if self._last_sample_ns is not None and self._answered_ns < self._last_sample_ns:
            health.note_miss()  # the previous sample's voltage has not come back
        if self._input_timed_out(now):
            self._applied = 0.0
        ns = self.get_clock().now().nanoseconds
        self._sample(ns)
        self._last_sample_ns = ns
        health.note_sample(now)
        self._truth_pub.publish(ns, self._truth_values(self._x, self._applied, self._command))
        self._step(self._applied)

    def _input_timed_out(self, now: int) -> bool:
        return self._applied_at is not None and now - self._applied_at > self._run.value.input_timeout_ms * 1e6

    def _status(self, now: int) -> tuple[int, list[str], dict[str, str]]:
        values = {"steps": str(self._k), "resent": str(self.counts["resent"]),
                  "rejected_applied": str(self.counts["rejected_applied"])}
        if not self._mode.lockstep and self._input_timed_out(now):
            values["input"] = "timed out: 0 V applied"
            return ERROR, [f"no applied voltage for over {self._run.value.input_timeout_ms:g} ms: 0 V applied"], values
        values["input"] = "ok"
        return OK, [], values


def main(args: list[str] | None = None) -> int:
    return node_main("pendulum_node", PendulumNode, args)
