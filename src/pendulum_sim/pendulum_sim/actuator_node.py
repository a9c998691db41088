"""actuator_node: the motor amplifier. Each command u on `motor/command` is answered on
`motor/applied` with g(u), same stamp (Fig. 8 plus the optional nonlinearities).

Like a real amplifier it has a watchdog (realtime mode, wall clock): no command for
``timeout_ms`` → 0 V and an ERROR diagnostic until commands return. A non-finite command is
applied as 0 V, counted and logged (throttled). In lockstep a repeated command (same stamp,
a resent sample) is answered again with the same output, without stepping the memory twice.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from rig_common import messages, topics
from rig_common.parameters import DataclassParameters, Spec
from rig_common.runtime import MODE_SPECS, ModeOptions, main as node_main, steady_clock

from . import actuator
from .actuator import ActuatorParams, ActuatorState

HARDWARE = "amplifier characteristic (hardware)"
ACTUATOR_SPECS = {
    "dead_zone": Spec(f"dead-zone half-width u_d [V] (Fig. 8: 0.1), {HARDWARE}", 0.0, 10.0, True),
    "u_lim": Spec(f"output saturation u_lim [V] (Fig. 8: 1.2), {HARDWARE}", 0.0, 100.0, True),
    "rate_limit": Spec(f"slew-rate limit [V/s], 0 = off, {HARDWARE}", 0.0, None, True),
    "backlash": Spec(f"backlash half-width [V], 0 = off, {HARDWARE}", 0.0, 10.0, True),
    "hysteresis": Spec(f"largest Prandtl-Ishlinskii threshold [V], 0 = off, {HARDWARE}", 0.0, 10.0, True),
    "hysteresis_plays": Spec("play operators in the hysteresis", 1, 100, True),
    "dt": Spec("sample period [s] (for the rate limit)", 1e-5, 1.0, True),
}


@dataclass(frozen=True)
class WatchdogOptions:
    """timeout_ms: no command for this long → 0 V and an error diagnostic (realtime only)."""

    timeout_ms: float = 20.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.timeout_ms) and self.timeout_ms > 0.0):
            raise ValueError(f"timeout_ms must be a finite number > 0, got {self.timeout_ms!r}")


WATCHDOG_SPECS = {"timeout_ms": Spec("watchdog: command timeout [ms] before the output drops to 0 V", 1.0, 10000.0)}
DIAGNOSTIC_NAME = "actuator_node: amplifier"


class ActuatorNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("actuator_node", **kwargs)
        self._mode = DataclassParameters(self, ModeOptions(), MODE_SPECS).value
        self._params = DataclassParameters(self, ActuatorParams(), ACTUATOR_SPECS).value
        self._watchdog = DataclassParameters(self, WatchdogOptions(), WATCHDOG_SPECS)
        self._state = ActuatorState()
        self._last: tuple[int, float] | None = None
        self._last_command_at: float | None = None
        self.tripped = False
        self.counts = {"commands": 0, "non_finite": 0, "malformed": 0, "watchdog_trips": 0}

        self._applied = messages.JointStateWriter(self, topics.APPLIED, topics.MOTOR, "effort")
        self._diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name, topics.DIAGNOSTICS.qos)
        messages.subscribe(self, topics.COMMAND, topics.MOTOR, "effort", self._on_command, self._reject)
        if not self._mode.lockstep:
            steady = steady_clock()
            self.create_timer(self._watchdog.value.timeout_ms / 4000.0, self._check_watchdog, clock=steady)
            self.create_timer(1.0, self._publish_diagnostics, clock=steady)

    def _reject(self, reason: str) -> None:
        self.counts["malformed"] += 1
        self.get_logger().warning(f"rejected a command on {reason}", throttle_duration_sec=1.0)

    def _on_command(self, ns: int, u: tuple[float]) -> None:
        if self._mode.lockstep and self._last is not None and self._last[0] == ns:
            self._publish(ns, self._last[1])  # a resent sample: same answer, memory not stepped twice
            return
        self.counts["commands"] += 1
        self._state, out = actuator.apply(self._params, self._state, u[0])
        if out.rejected:
            self.counts["non_finite"] += 1
            self.get_logger().error(f"non-finite command {u[0]!r} applied as 0 V "
                                    f"({self.counts['non_finite']} so far)", throttle_duration_sec=1.0)
        self._last = (ns, out.applied)
        self._last_command_at = time.monotonic()
        if self.tripped:
            self.tripped = False
            self.get_logger().info("commands resumed: watchdog cleared")
            self._publish_diagnostics()
        self._publish(ns, out.applied)

    def _publish(self, ns: int, volts: float) -> None:
        self._applied.publish(ns, [volts])

    def _check_watchdog(self) -> None:
        if self._last_command_at is None:
            return  # nothing commanded yet: the output is 0 V already
        silent_ms = 1000.0 * (time.monotonic() - self._last_command_at)
        if silent_ms <= self._watchdog.value.timeout_ms:
            return
        if not self.tripped:
            self.tripped = True
            self.counts["watchdog_trips"] += 1
            self.get_logger().error(f"watchdog: no command for {silent_ms:.0f} ms "
                                    f"(timeout {self._watchdog.value.timeout_ms:g} ms): output 0 V")
            self._publish_diagnostics()
        self._publish(self.get_clock().now().nanoseconds, 0.0)

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus(name=DIAGNOSTIC_NAME, hardware_id="ecp205_amplifier")
        if self.tripped:
            status.level, status.message = DiagnosticStatus.ERROR, "watchdog tripped: no commands, output 0 V"
        elif self.counts["non_finite"]:
            status.level, status.message = DiagnosticStatus.WARN, "non-finite commands were applied as 0 V"
        else:
            status.level, status.message = DiagnosticStatus.OK, "commands flowing"
        status.values = [KeyValue(key=k, value=str(v)) for k, v in self.counts.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(array)


def main(args: list[str] | None = None) -> int:
    return node_main("actuator_node", ActuatorNode, args)
