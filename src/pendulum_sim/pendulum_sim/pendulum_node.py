"""pendulum_node: owns the plant (33)-(34); publishes encoder samples, its physical state and,
in lockstep, /clock.

realtime: a 1-kHz wall timer samples the encoders; the plant integrates on the wall clock with
each applied voltage held from the moment it arrives (the rig's DAC outputs a value when it is
written) until the next; an applied voltage older than ``input_timeout_ms`` is taken as 0 V from
then on (the amplifier is gone; a real one outputs nothing then). lockstep: sample k is
published with stamp k·dt on /clock and `encoders`, and the plant integrates once
`motor/applied` answers that stamp (rig_common.lockstep.Sender: resend, timeout).
Its /diagnostics status (1 Hz) has the rig_common.health timing figures: a deadline miss is a
sample, from the loop's closing on, whose applied voltage was not back within a period of its
being taken (rig_common.health.AnswerTimes: the same count as the run's figures).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

from rosgraph_msgs.msg import Clock

from rig_common import cdr, handoff, topics
from rig_common.executable import main as node_main
from rig_common.health import ERROR, OK, AnswerTimes
from rig_common.lockstep import PACE_MAX, Due, Pace, Sender
from rig_common.node import Group, ModeOptions, RigNode, Status
from rig_common.peers import SUBSCRIBER
from rig_common.runtime import steady_clock
from rig_common.schema import param, parameter_set

from .encoder import EncoderParams
from .plant import PendulumParams
from .rig import Rig
from .timing_file import TimingFile


@dataclass(frozen=True)
@parameter_set
class RunOptions:
    """How long the plant runs and how it waits. Before the first sample, `encoders` (and the
    ground truth, one fewer) must have start_subscribers readers (rig_common.peers.StartupOptions)
    and `motor/applied` a publisher, so that no node misses it (/clock is not waited for: its
    reader, the reference node, may be a bag being played instead; a tick it missed comes again
    with the resent sample). real_time_factor = 0: a lockstep run's results do not depend on its
    pace, so by default it goes as fast as it can. input_timeout_ms = 20: the amplifier watchdog's default timeout, so
    that plant and amplifier agree."""

    max_steps: int = param(0, "samples to publish before stopping (0: until stopped); realtime: counted from the "
                           "loop's closing (the first applied voltage)", ge=0, read_only=True)
    lockstep_timeout_s: float = param(5.0, "lockstep: wall time to wait for an answer before failing", "s",
                                      gt=0.0)
    resend_period_s: float = param(0.2, "lockstep: wall time after which an unanswered sample is resent", "s",
                                   gt=0.0)
    real_time_factor: float = param(0.0, "lockstep: simulated seconds per wall second at most, e.g. 1 to watch a "
                                    "run live at the rig's own pace (0: as fast as the graph goes)", ge=0.0,
                                    le=PACE_MAX)
    input_timeout_ms: float = param(20.0, "realtime: hold the applied voltage at most this long, then take 0 V",
                                    "ms", gt=0.0)
    timing_file: str = param("", "realtime: keep every sample's stamp and answer latency and write them here "
                             "(.npz: stamp_ns, latency_us, -1: unanswered) when the node ends (empty: neither)",
                             read_only=True)


class PendulumNode(RigNode):
    PARAMETERS = (Group(ModeOptions), Group(PendulumParams), Group(EncoderParams, "encoder."), Group(RunOptions))
    DIAGNOSTIC = ("plant", "ecp205_pendulum")

    def __init__(self, **kwargs) -> None:
        super().__init__("pendulum_node", **kwargs)
        plant = self.params(PendulumParams)
        self.rig = Rig(plant, self.params(EncoderParams))
        """The pendulum and its encoders, without ROS."""
        self._period_ns = round(plant.dt * 1e9)
        run = self.params(RunOptions)
        self._max_steps = run.max_steps  # read-only
        self._sender = Sender(round(run.resend_period_s * 1e9), round(run.lockstep_timeout_s * 1e9))
        self._pace = Pace(self._period_ns, run.real_time_factor)
        self._started = False
        self._held = False
        """Lockstep: the next sample waits for its time (real_time_factor)."""
        self._applied_at: int | None = None
        """Realtime: monotonic time [ns] the latest applied voltage arrived."""
        self._timing_file = TimingFile(run.timing_file) if run.timing_file and not self.lockstep else None
        self.answer_times = AnswerTimes(self._period_ns, keep=bool(run.timing_file),
                                        sink=None if self._timing_file is None else self._timing_file.put)
        """Realtime: when each sample's voltage came back: the loop's timing, measured where the
        plant sees it."""
        self._t0_ns: int | None = None
        """Realtime: monotonic time [ns] of the first sample, the plant's time 0."""
        self.counts.update(samples=0, applied=0)  # samples published, applied voltages taken

        self._encoders = self.writer(topics.ENCODERS)
        self._truth = self.writer(topics.GROUND_TRUTH_TOPIC, observed_only=True)
        on_applied = self._on_applied_lockstep if self.lockstep else self._on_applied_realtime
        self._applied_sub = self.subscribe(topics.APPLIED, on_applied)
        if self.lockstep:
            self._clock_pub = handoff.HANDOFF.outlet(self, self.create_publisher(Clock, topics.CLOCK.name,
                                                                                 topics.CLOCK.qos),
                                                     cdr.CLOCK_KIND, cdr.encode_clock)
            self.peers.expect(topics.CLOCK, SUBSCRIBER)
            self.create_timer(min(0.01, run.resend_period_s / 2), self._lockstep_tick, clock=steady_clock())
        else:
            self.create_timer(plant.dt, self._realtime_tick)

    def sample_period_s(self) -> float:
        return self.params(PendulumParams).dt

    def parameters_changed(self, value, prepared) -> None:
        if isinstance(value, EncoderParams):
            self.rig.set_encoder(value)
        elif isinstance(value, RunOptions):
            self._sender.resend_after_ns = round(value.resend_period_s * 1e9)
            self._sender.timeout_ns = round(value.lockstep_timeout_s * 1e9)
            self._pace.set_factor(value.real_time_factor)

    @property
    def steps(self) -> int:
        """Periods integrated so far."""
        return self.rig.k

    @property
    def resends(self) -> int:
        """Lockstep: samples sent again so far, unanswered after resend_period_s."""
        return self._sender.resends

    def finished(self) -> bool:
        """The run is over: failed, or max_steps periods integrated (lockstep) or sampled (realtime)."""
        limit = self._max_steps
        if self.lockstep:
            done = self.rig.k
        else:  # from the loop's closing: the samples sent before were not the loop's
            closed_at = self.answer_times.first_answered
            done = 0 if closed_at is None else self.counts["samples"] - closed_at
        return self.error is not None or (limit > 0 and done >= limit)

    def _graph_is_up(self) -> bool:
        return self.outputs_ready() and self._applied_sub.get_publisher_count() >= 1

    def _publish_sample(self, ns: int, again: bool = False) -> None:
        """Sample the encoders and publish the reading and the state it was taken from
        (``again``: the same reading once more, its noise was drawn)."""
        if again:
            self._encoders.publish(ns, self.rig.angles)
            return
        self._encoders.publish(ns, self.rig.sample())
        self._truth.publish(ns, self.rig.state)
        self.counts["samples"] += 1

    # -- lockstep
    def _send(self, again: bool = False) -> None:
        ns = self.rig.k * self._period_ns
        if not again:
            self.sample_starts(ns)
        self._publish_sample(ns, again)  # the controller's input first: the reference is a tick ahead
        self._clock_pub.publish(ns)
        if not again:
            now = time.monotonic_ns()
            self._sender.sent(ns, now)
            self.health.note_sample(now)

    def _lockstep_tick(self) -> None:
        if self.finished():
            return
        if not self._started:
            self._started = self._graph_is_up()
            if self._started:
                self._next()  # until the loop closes, self.peers names what it waits for
            return
        if self._held:
            return self._next()
        due = self._sender.due(time.monotonic_ns())
        if due is Due.TIMEOUT:
            k = self.rig.k
            self.finish(f"lockstep: no applied voltage answered sample {k} (t = {k * self._period_ns / 1e9:.3f} s) "
                        f"within {self.params(RunOptions).lockstep_timeout_s} s; is every node of the graph running?")
        elif due is Due.RESEND:
            self._send(again=True)

    def _on_applied_lockstep(self, ns: int, g: tuple[float]) -> None:
        if not math.isfinite(g[0]):
            return self.reject(f"{topics.APPLIED.name}: non-finite value {g[0]!r}")
        self.health.note_input(time.monotonic_ns())
        if self.finished() or not self._sender.answer(ns):
            return  # a repeated answer to a sample already answered
        self._count_applied()
        self.rig.step(g[0])
        if self.finished():
            self.finish()
        else:
            self._next()

    def _next(self) -> None:
        """Send the next sample now, or leave it to the lockstep timer while the pace holds it."""
        self._held = not self._pace.due(self.rig.k, time.monotonic_ns())
        if not self._held:
            self._send()

    def _count_applied(self) -> None:
        self.counts["applied"] += 1
        if self.counts["applied"] == 1:
            self.loop_closed(f"first applied voltage received on {self._applied_sub.topic_name}")

    # -- realtime
    def _on_applied_realtime(self, ns: int, g: tuple[float]) -> None:
        if not math.isfinite(g[0]):
            return self.reject(f"{topics.APPLIED.name}: non-finite value {g[0]!r}")
        now = time.monotonic_ns()
        self.health.note_input(now)
        self.rig.apply_at(self._plant_time(now), g[0])  # the DAC outputs a value when it is written
        self._applied_at = now
        self._count_applied()
        latency = self.answer_times.answer(ns, now)
        if latency is not None:
            self.health.note_latency(latency)
            self._count_misses()

    def _count_misses(self) -> None:
        """The misses the plant's record has judged since the last call, into its health."""
        new = self.answer_times.deadline_misses - self.health.counts["deadline_misses"]
        if new > 0:
            self.health.note_miss(new)

    def _realtime_tick(self) -> None:
        now = time.monotonic_ns()
        if self.finished():  # the run is over once its last sample is judged (answered, or a period old)
            if not self.done.done() and self.answer_times.judge(now):
                self._count_misses()
                self.finish()
            return
        if not self._started:
            self._started = self._graph_is_up()
            if not self._started:
                return
            self._t0_ns = now
        if self._input_timed_out(now):
            self.rig.apply_at(self._plant_time(self._applied_at + self._input_timeout_ns()), 0.0)
        self.rig.advance_to(self._plant_time(now))
        ns = self.get_clock().now().nanoseconds
        self.sample_starts(ns)
        self._publish_sample(ns)
        self.answer_times.sample(ns, now)
        self._count_misses()
        self.health.note_sample(now)

    def _plant_time(self, now: int) -> float:
        """Realtime: the plant's time [s] at monotonic time ``now`` [ns] (0 at the first sample)."""
        return 0.0 if self._t0_ns is None else (now - self._t0_ns) / 1e9

    def _input_timeout_ns(self) -> float:
        return self.params(RunOptions).input_timeout_ms * 1e6

    def _input_timed_out(self, now: int) -> bool:
        return self._applied_at is not None and now - self._applied_at > self._input_timeout_ns()

    def destroy_node(self) -> None:
        if self._timing_file is not None:
            self.answer_times.close()
            self._timing_file.close()
            self._timing_file = None
        super().destroy_node()

    def status(self, now: int) -> Status:
        values = {"steps": str(self.steps), "resent": str(self.resends)}
        if not self.lockstep and self._input_timed_out(now):
            values["input"] = "timed out: 0 V applied"
            timeout = self.params(RunOptions).input_timeout_ms
            return ERROR, [f"no applied voltage for over {timeout:g} ms: 0 V applied"], values
        values["input"] = "ok"
        return OK, [], values


def main(args: list[str] | None = None) -> int:
    return node_main("pendulum_node", PendulumNode, args)
