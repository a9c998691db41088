"""A node's /diagnostics: its Health (rig_common.health) as one diagnostic_msgs status a second
of the node's time, as ROS's diagnostic_updater follows the node's clock. Simulated time while it
runs: a loop node's own samples in lockstep, /clock under use_sim_time (the recorder, the live
view's bridge), so that a run's statuses are the same however fast the machine; wall time
(steady clock) otherwise, and while simulated time stands still longer than peers.QUIET_S. A node
publishes at once on an event (a watchdog trip)."""
from __future__ import annotations

import os
import time
from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import JumpThreshold
from rclpy.duration import Duration
from rclpy.node import Node

from . import topics
from .health import LEVEL_NAMES, Health
from .peers import QUIET_S
from .runtime import steady_clock

PROCESS_KEY = "process"
"""A status's value naming the node's process (its pid and its start, wall time): another value
under the same status name is a new process of the node, a restart (rig_bag.restarts)."""
PROCESS = f"pid {os.getpid()} started {time.time():.3f}"
PERIOD_S = 1.0
"""[s] of the node's time between two statuses."""
PERIOD_NS = round(PERIOD_S * 1e9)
Status = tuple[int, list[str], dict[str, str]]
"""(level, reasons, values) of a status, or of a node's own part of it."""
Extra = Callable[[int], Status]
"""A node's own part of its status at monotonic time ``now`` [ns]."""


def next_period_sample(sim_ns: int, period_ns: int) -> int:
    """The count of samples (sample k stamped k·``period_ns``, counted from 1) whose latest is the
    first in a later period of PERIOD_S than ``sim_ns``'s."""
    return -(-(sim_ns // PERIOD_NS + 1) * PERIOD_NS // period_ns) + 1


class Diagnostics:
    """Publishes ``node``'s status: its ``health`` and its own part, ``extra``."""

    def __init__(self, node: Node, name: str, hardware_id: str, health: Health, extra: Extra | None = None) -> None:
        self._node, self._name, self._hardware_id, self._extra = node, name, hardware_id, extra
        self.health = health
        self._publisher = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name, topics.DIAGNOSTICS.qos)
        self._period = 0
        """Simulated time: which period of PERIOD_S the latest status came in."""
        self._moved: float | None = None
        """When simulated time last moved, or the node was first spun (monotonic [s])."""
        self._lockstep = getattr(node, "lockstep", False)  # a loop node (rig_common.node.RigNode) in lockstep
        simulated = self._lockstep or node.get_parameter("use_sim_time").value
        self._due = 1
        """Lockstep: the count of samples at which :meth:`at` is next called (its next period)."""
        if self._lockstep:  # its sample k is at k periods
            health.on_sample = self._sampled
        elif simulated and not getattr(node, "TELLS_SIMULATED_TIME", False):
            # not a timer on the ROS clock: rclpy's EventsExecutor, behind /clock, runs one once per
            # tick queued, each run a period later than the last (seen: 16 statuses, then none)
            clock = node.get_clock()
            self._jumps = clock.create_jump_callback(
                JumpThreshold(min_forward=Duration(nanoseconds=1), min_backward=Duration(nanoseconds=-1)),
                post_callback=lambda _: self.at(clock.now().nanoseconds))
        self.timer = node.create_timer(PERIOD_S, self._still if simulated else self.publish, clock=steady_clock())

    def at(self, sim_ns: int) -> None:
        """Simulated time is ``sim_ns``: a status if that is in another period than the latest status
        (called by a node that follows /clock itself: ``TELLS_SIMULATED_TIME``)."""
        self._moved = time.monotonic()
        period = sim_ns // PERIOD_NS
        if period != self._period:
            self._period = period
            self.publish_soon()

    def _sampled(self, samples: int) -> None:
        """Lockstep: the node has handled ``samples`` samples, the latest stamped (samples − 1)
        periods; :meth:`at` once a period of PERIOD_S, not once a sample (when time moved last is
        the health's latest sample)."""
        if samples >= self._due:
            period_ns = self.health.period_ns
            sim_ns = (samples - 1) * period_ns
            self.at(sim_ns)
            self._due = next_period_sample(sim_ns, period_ns)

    def _still(self) -> None:
        """Simulated time standing still for over QUIET_S (the run not started, over, or stalled): a
        status a second of wall time, as the node's log says what it waits for. Counted from the
        first tick, not from the node's making: a process spins its nodes once it has made them all
        (seen: a 2-s run's reference and recorder, counted from their making at a quarter of this
        machine's speed, one status more each in the bag)."""
        now = time.monotonic()
        if self._moved is None:
            self._moved = now
        elif now - self._last_moved() > QUIET_S:
            self.publish()

    def _last_moved(self) -> float:
        """When simulated time last moved (monotonic [s]): a lockstep node's latest sample, or
        :attr:`_moved`."""
        sampled = self.health.last_sample if self._lockstep else None
        return self._moved if sampled is None else max(self._moved, sampled / 1e9)

    def status(self) -> DiagnosticStatus:
        now = time.monotonic_ns()
        level, reasons, values = self.health.report(now)
        if self._extra is not None:
            own_level, own_reasons, own_values = self._extra(now)
            level, reasons, values = max(level, own_level), own_reasons + reasons, {**values, **own_values}
        values["level"], values[PROCESS_KEY] = LEVEL_NAMES[level], PROCESS
        return DiagnosticStatus(level=bytes([level]), name=self._name, hardware_id=self._hardware_id,
                                message="; ".join(reasons) if reasons else "running",
                                values=[KeyValue(key=k, value=v) for k, v in values.items()])

    def publish_soon(self) -> None:
        """:meth:`publish` on the node's side thread (rig_common.side), off the loop's; at once on
        a node without one."""
        side = getattr(self._node, "side", None)
        if side is None:
            return self.publish()
        side.call_soon(self.publish)

    def publish(self) -> None:
        array = DiagnosticArray(status=[self.status()])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._publisher.publish(array)
