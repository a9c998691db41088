"""A node's /diagnostics: its Health (rig_common.health) as one diagnostic_msgs status, at 1 Hz
of wall time (steady clock) in both modes; a node publishes at once on an event (a watchdog trip)."""
from __future__ import annotations

import time
from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from . import topics
from .health import LEVEL_NAMES, Health, HealthThresholds
from .parameters import DataclassParameters, Spec
from .runtime import steady_clock

HEALTH_SPECS = {
    "period_warn_us": Spec("realtime: WARN when the p99 interval between samples exceeds this [us]", 0.0, None),
    "period_error_us": Spec("realtime: ERROR when the p99 interval between samples exceeds this [us]", 0.0, None),
    "latency_warn_us": Spec("realtime: WARN when the p99 sample stamp -> answer latency exceeds this [us]",
                            0.0, None),
    "latency_error_us": Spec("realtime: ERROR when the p99 sample stamp -> answer latency exceeds this [us]",
                             0.0, None),
    "miss_warn": Spec("realtime: WARN above this fraction of samples missing their deadline", 0.0, 1.0),
    "miss_error": Spec("realtime: ERROR above this fraction of samples missing their deadline", 0.0, 1.0),
    "stale_ms": Spec("ERROR (stale input) when no input came for this long [ms]", 0.0, None),
    "window_s": Spec("the statistics cover this much of the latest samples [s]", 0.0, 3600.0, True),
}
PERIOD_S = 1.0
"""Wall time between two statuses."""
Extra = Callable[[int], tuple[int, list[str], dict[str, str]]]
"""A node's own part of its status at monotonic time ``now`` [ns]: (level, reasons, values)."""


class Diagnostics:
    """Declares the ``diagnostics.*`` thresholds on ``node`` and publishes its status."""

    def __init__(self, node: Node, name: str, hardware_id: str, period_ns: int, realtime: bool,
                 extra: Extra | None = None) -> None:
        self._node, self._name, self._hardware_id, self._extra = node, name, hardware_id, extra
        thresholds = DataclassParameters(node, HealthThresholds(), HEALTH_SPECS, "diagnostics.",
                                         on_change=self._set_thresholds)
        self.health = Health(period_ns, thresholds.value, realtime)
        self._publisher = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name, topics.DIAGNOSTICS.qos)
        node.create_timer(PERIOD_S, self.publish, clock=steady_clock())

    def _set_thresholds(self, thresholds: HealthThresholds) -> None:
        self.health.thresholds = thresholds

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
