"""reference_node: publishes y_d(t) on `reference`.

lockstep: one message per /clock tick, stamped with that tick, y_d(t) at t = the tick's
time; realtime: a 1-kHz wall timer, t measured from the first tick, which comes once
`reference` has ``start_subscribers`` readers (so that none misses the start).
Its /diagnostics status (1 Hz) has the rig_common.health timing figures: a deadline miss is
a realtime tick more than two periods after the previous one (a sample skipped).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from rig_common import messages, topics
from rig_common.diagnostics import Diagnostics
from rig_common.parameters import DataclassParameters, Spec
from rig_common.runtime import MODE_SPECS, ModeOptions, main as node_main

from .reference import SHAPES, ReferenceParams, reference

REFERENCE_SPECS = {
    "shape": Spec(f"one of {', '.join(SHAPES)}"),
    "amplitude": Spec("peak deviation from the offset [rad] (Section V: 1; Fig. 14: 3)", -100.0, 100.0),
    "frequency": Spec("square/sine frequency, chirp start [Hz] (Section V: 0.2)", 0.0, 500.0),
    "frequency_end": Spec("chirp end frequency [Hz]", 0.0, 500.0),
    "chirp_duration": Spec("chirp sweep duration [s]", 0.0, None),
    "offset": Spec("offset added to every shape [rad]", -100.0, 100.0),
    "start": Spec("time before which y_d = offset [s]", 0.0, None),
}
PERIOD_S = 0.001
"""Realtime publication period [s]: the loop's 1 kHz."""


@dataclass(frozen=True)
class StartOptions:
    """start_subscribers: realtime publishing starts once `reference` has this many readers."""

    start_subscribers: int = 1

    def __post_init__(self) -> None:
        if not (isinstance(self.start_subscribers, int) and self.start_subscribers >= 0):
            raise ValueError(f"start_subscribers must be an integer >= 0, got {self.start_subscribers!r}")


START_SPECS = {"start_subscribers": Spec("realtime: readers of reference to wait for before the first message",
                                         0, 1000, True)}


class ReferenceNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("reference_node", **kwargs)
        self._mode = DataclassParameters(self, ModeOptions(), MODE_SPECS).value
        self._params = DataclassParameters(self, ReferenceParams(), REFERENCE_SPECS)
        self._start = DataclassParameters(self, StartOptions(), START_SPECS).value
        self._pub = messages.JointStateWriter(self, topics.REFERENCE, topics.DISKS[2:], "position")
        self._t0_ns: int | None = None
        self.count = 0
        self._last_tick: int | None = None
        self.diagnostics = Diagnostics(self, "reference_node: reference", "reference_gen", round(PERIOD_S * 1e9),
                                       not self._mode.lockstep)
        if self._mode.lockstep:
            self.create_subscription(Clock, topics.CLOCK.name, self._on_clock, topics.CLOCK.qos)
        else:
            self.create_timer(PERIOD_S, self._on_timer)

    def _publish(self, stamp_ns: int, t_ns: int) -> None:
        y_d = reference(self._params.value, t_ns / messages.NS_PER_S)
        self._pub.publish(stamp_ns, [y_d])
        self.count += 1
        now = time.monotonic_ns()
        health = self.diagnostics.health
        if not self._mode.lockstep and self._last_tick is not None and now - self._last_tick > 2 * health.period_ns:
            health.note_miss()
        self._last_tick = now
        health.note_sample(now)

    def _on_clock(self, msg: Clock) -> None:
        self.diagnostics.health.note_input(time.monotonic_ns())
        ns = msg.clock.sec * messages.NS_PER_S + msg.clock.nanosec
        self._publish(ns, ns)

    def _on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds
        if self._t0_ns is None:
            if self._pub.subscribers() < self._start.start_subscribers:
                return
            self._t0_ns = now
        self._publish(now, now - self._t0_ns)


def main(args: list[str] | None = None) -> int:
    return node_main("reference_node", ReferenceNode, args)
