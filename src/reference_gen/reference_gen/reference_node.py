"""reference_node: publishes y_d(t) on `reference`.

lockstep: y_d(t) stamped t, one tick ahead: y_d is known in advance, so each /clock tick k is
answered with the reference of tick k+1 (the interval learnt from the ticks), and the controller
has it when sample k+1 arrives, off the loop's serial path. A tick whose reference was not sent
ahead (the first, or a resent one) is answered with its own as well.
realtime: a timer at the loop's 1 kHz, t measured from the first tick, which comes once
`reference` has ``start_subscribers`` readers (so that none misses the start; in lockstep the
same wait drops the ticks before, which the plant sends again).
Its /diagnostics status (1 Hz) has the rig_common.health timing figures: a deadline miss is
a realtime tick more than two periods after the previous one (a sample skipped).
"""
from __future__ import annotations

import time

from rosgraph_msgs.msg import Clock

from rig_common import cdr, handoff, topics
from rig_common.executable import main as node_main
from rig_common.node import Group, ModeOptions, RigNode
from rig_common.peers import PUBLISHER

from .reference import ReferenceParams, reference


class ReferenceNode(RigNode):
    PARAMETERS = (Group(ModeOptions), Group(ReferenceParams))
    DIAGNOSTIC = ("reference", "reference_gen")

    def __init__(self, **kwargs) -> None:
        super().__init__("reference_node", **kwargs)
        self._pub = self.writer(topics.REFERENCE)
        self._t0_ns: int | None = None
        self._published_at: int | None = None
        """Realtime: monotonic time [ns] of the latest message, for the skipped-sample check."""
        self._clock_tick: int | None = None
        """Lockstep: the latest /clock tick [ns]."""
        self._ahead: int | None = None
        """Lockstep: the stamp [ns] last sent ahead of its tick."""
        if self.lockstep:
            handoff.subscribe(self, Clock, topics.CLOCK.name, self._on_clock, topics.CLOCK.qos, cdr.CLOCK_KIND,
                              self._on_tick)
            self.peers.expect(topics.CLOCK, PUBLISHER)
        else:
            self.create_timer(self.sample_period_s(), self._on_timer)

    def _publish(self, stamp_ns: int, t_ns: int) -> None:
        self.sample_starts(stamp_ns)
        y_d = reference(self.params(ReferenceParams), t_ns / cdr.NS_PER_S)
        self._pub.publish(stamp_ns, [y_d])
        now = time.monotonic_ns()
        last = self._published_at
        if not self.lockstep and last is not None and now - last > 2 * self.health.period_ns:
            self.health.note_miss()  # a sample skipped
        self._published_at = now
        self.health.note_sample(now)
        if self.health.counts["samples"] == 1:
            self.loop_closed(f"first reference sent on {self.resolve_topic_name(topics.REFERENCE.name)}")

    def _on_clock(self, raw: bytes) -> None:
        ns = cdr.read_clock(raw)
        if ns is None:
            return self.reject(f"{topics.CLOCK.name}: not a rosgraph_msgs/Clock")
        self._on_tick(ns)

    def _on_tick(self, ns: int) -> None:
        """The /clock tick ``ns`` [ns]."""
        if not self.outputs_ready():
            return  # the plant sends the tick again with its resent sample
        self.health.note_input(time.monotonic_ns())
        if ns != self._ahead:
            self._publish(ns, ns)
        if self._clock_tick is not None and ns > self._clock_tick:
            self._ahead = 2 * ns - self._clock_tick
            self._publish(self._ahead, self._ahead)
        self._clock_tick = ns

    def _on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds
        if self._t0_ns is None:
            if not self.outputs_ready():
                return
            self._t0_ns = now
        self._publish(now, now - self._t0_ns)


def main(args: list[str] | None = None) -> int:
    return node_main("reference_node", ReferenceNode, args)
