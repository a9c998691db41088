"""actuator_node: the motor amplifier. Each command u on `motor/command` is answered on
`motor/applied` with g(u), same stamp (Fig. 8 plus the optional nonlinearities).

Like a real amplifier it has a watchdog (realtime mode, wall clock): no command for
``timeout_ms`` → 0 V and an ERROR diagnostic until commands return. Its /diagnostics status
(1 Hz) has the rig_common.health timing figures, the watchdog state and the rejected commands. A non-finite command is
applied as 0 V, counted and logged (throttled). In lockstep a repeated command (same stamp,
a resent sample) is answered again with the same output, without stepping the memory twice.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

from rclpy.node import Node

from rig_common import messages, topics
from rig_common.diagnostics import Diagnostics
from rig_common.health import ERROR, OK, WARN, Watchdog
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
        self._watchdog_options = DataclassParameters(self, WatchdogOptions(), WATCHDOG_SPECS,
                                                     on_change=self._set_timeout)
        self._period_ns = round(self._params.dt * 1e9)
        self._state = ActuatorState()
        self._last: tuple[int, float] | None = None
        self._watchdog = Watchdog(round(self._watchdog_options.value.timeout_ms * 1e6))
        self.counts = {"commands": 0, "non_finite": 0, "malformed": 0}

        self._applied = messages.JointStateWriter(self, topics.APPLIED, topics.MOTOR, "effort")
        self.diagnostics = Diagnostics(self, DIAGNOSTIC_NAME, "ecp205_amplifier", self._period_ns,
                                       not self._mode.lockstep, self._status)
        messages.subscribe(self, topics.COMMAND, topics.MOTOR, "effort", self._on_command, self._reject)
        if not self._mode.lockstep:
            self.create_timer(self._watchdog_options.value.timeout_ms / 4000.0, self._check_watchdog,
                              clock=steady_clock())

    @property
    def tripped(self) -> bool:
        return self._watchdog.tripped

    def _set_timeout(self, options: WatchdogOptions) -> None:
        self._watchdog.timeout_ns = round(options.timeout_ms * 1e6)

    def _reject(self, reason: str) -> None:
        self.counts["malformed"] += 1
        self.diagnostics.health.note_rejected()
        self.get_logger().warning(f"rejected a command on {reason}", throttle_duration_sec=1.0)

    def _on_command(self, ns: int, u: tuple[float]) -> None:
        if self._mode.lockstep and self._last is not None and self._last[0] == ns:
            self._publish(ns, self._last[1])  # a resent sample: same answer, memory not stepped twice
            return
        now = time.monotonic_ns()
        health = self.diagnostics.health
        health.note_input(now)
        self.counts["commands"] += 1
        self._state, out = actuator.apply(self._params, self._state, u[0])
        if out.rejected:
            self.counts["non_finite"] += 1
            health.note_rejected()
            self.get_logger().error(f"non-finite command {u[0]!r} applied as 0 V "
                                    f"({self.counts['non_finite']} so far)", throttle_duration_sec=1.0)
        self._last = (ns, out.applied)
        if self._watchdog.feed(now):
            self.get_logger().info("commands resumed: watchdog cleared")
            self.diagnostics.publish()
        self._publish(ns, out.applied)
        health.note_sample(now)
        if not self._mode.lockstep:  # stamps are wall time: the sample's age when its voltage goes out
            latency = time.time_ns() - ns
            health.note_latency(latency)
            if latency > self._period_ns:
                health.note_miss()

    def _publish(self, ns: int, volts: float) -> None:
        self._applied.publish(ns, [volts])

    def _check_watchdog(self) -> None:
        now = time.monotonic_ns()
        if self._watchdog.check(now):
            self.get_logger().error(f"watchdog: no command for {(now - self._watchdog.last_fed) / 1e6:.0f} ms "
                                    f"(timeout {self._watchdog_options.value.timeout_ms:g} ms): output 0 V")
            self.diagnostics.publish()
        if self._watchdog.tripped:
            self._publish(self.get_clock().now().nanoseconds, 0.0)

    def _status(self, now: int) -> tuple[int, list[str], dict[str, str]]:
        values = {"watchdog": "tripped" if self.tripped else "ok", "watchdog_trips": str(self._watchdog.trips),
                  "non_finite_commands": str(self.counts["non_finite"]),
                  "malformed_commands": str(self.counts["malformed"])}
        if self.tripped:
            return ERROR, ["watchdog tripped: no commands, output 0 V"], values
        if self.counts["non_finite"]:
            return WARN, ["non-finite commands were applied as 0 V"], values
        return OK, [], values


def main(args: list[str] | None = None) -> int:
    return node_main("actuator_node", ActuatorNode, args)
