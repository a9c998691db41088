"""A node's /diagnostics: its Health (rig_common.health) as one diagnostic_msgs status, at 1 Hz
of wall time (steady clock) in both modes; a node publishes at once on an event (a watchdog trip)."""
from __future__ import annotations

import time
from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from . import topics
from .health import LEVEL_NAMES, Health
from .runtime import steady_clock

PERIOD_S = 1.0
"""Wall time between two statuses."""
Status = tuple[int, list[str], dict[str, str]]
"""(level, reasons, values) of a status, or of a node's own part of it."""
Extra = Callable[[int], Status]
"""A node's own part of its status at monotonic time ``now`` [ns]."""


class Diagnostics:
    """Publishes ``node``'s status: its ``health`` and its own part, ``extra``."""

    def __init__(self, node: Node, name: str, hardware_id: str, health: Health, extra: Extra | None = None) -> None:
        self._node, self._name, self._hardware_id, self._extra = node, name, hardware_id, extra
        self.health = health
        self._publisher = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name, topics.DIAGNOSTICS.qos)
        self.timer = node.create_timer(PERIOD_S, self.publish, clock=steady_clock())

    def status(self) -> DiagnosticStatus:
        now = time.monotonic_ns()
        level, reasons, values = self.health.report(now)
        if self._extra is not None:
            own_level, own_reasons, own_values = self._extra(now)
            level, reasons, values = max(level, own_level), own_reasons + reasons, {**values, **own_values}
        values["level"] = LEVEL_NAMES[level]
        return DiagnosticStatus(level=bytes([level]), name=self._name, hardware_id=self._hardware_id,
                                message="; ".join(reasons) if reasons else "running",
                                values=[KeyValue(key=k, value=v) for k, v in values.items()])

    def publish(self) -> None:
        array = DiagnosticArray(status=[self.status()])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._publisher.publish(array)
