"""actuator_node: the motor amplifier. Each command u on `motor/command` is answered on
`motor/applied` with g(u), same stamp (Fig. 8 plus the optional nonlinearities).

Like a real amplifier it has a watchdog (realtime mode, wall clock): no command for
``timeout_ms`` → 0 V and an ERROR diagnostic until commands return. Its /diagnostics status
(1 Hz) has the rig_common.health timing figures, the watchdog state and the non-finite
commands, which are applied as 0 V, counted and logged (throttled). In lockstep a repeated
command (same stamp, a resent sample) is answered again with the same output, without
stepping the memory twice.
"""
from __future__ import annotations

import re
import time
from dataclasses import dataclass

from rig_common import topics
from rig_common.executable import main as node_main
from rig_common.health import ERROR, OK, WARN, Throttle, Watchdog
from rig_common.lockstep import Ready, Receiver, Repeat
from rig_common.node import Group, ModeOptions, RigNode, Status
from rig_common.peers import ended_upstream
from rig_common.runtime import ACK_TIMEOUT_S, steady_clock
from rig_common.schema import param, parameter_set

from . import actuator
from .actuator import ActuatorParams, ActuatorState

TRIP_JUDGED_AFTER_NS = round((ACK_TIMEOUT_S + 0.5) * 1e9)
"""When a trip is logged, and how: a node that ends its run waits up to ACK_TIMEOUT_S for its
readers before it leaves the graph, so a stream that has ended upstream by then was a clean stop
(INFO), and one still there, or commands that came back, a fault (ERROR). The output drops to
0 V, and /diagnostics says so, at the trip itself."""
TRIPS = "watchdog trips"
"""The label of the trip count in the node's summary line (:func:`trips_in_log` reads it back)."""
LOG_PERIOD_NS = 5 * 10**9
"""At most one trip line and one "commands resumed" line per 5 s, each with the count of trips it
stands for: a loop that stalls again and again is one line every few seconds, not two a stall."""


@dataclass(frozen=True)
@parameter_set
class WatchdogOptions:
    """The amplifier's watchdog (realtime only)."""

    timeout_ms: float = param(20.0, "watchdog: command timeout before the output drops to 0 V", "ms",
                              ge=1.0, le=10000.0)


class ActuatorNode(RigNode):
    PARAMETERS = (Group(ModeOptions), Group(ActuatorParams), Group(WatchdogOptions))
    DIAGNOSTIC = ("amplifier", "ecp205_amplifier")

    def __init__(self, **kwargs) -> None:
        super().__init__("actuator_node", **kwargs)
        self._state = ActuatorState()
        self._lockstep = Receiver[float]()
        self._watchdog = Watchdog(round(self.params(WatchdogOptions).timeout_ms * 1e6))
        self._trip: tuple[int, str] | None = None
        """(when, how long it had been silent) of a trip not logged yet."""
        self._trip_lines, self._resume_lines = Throttle(LOG_PERIOD_NS), Throttle(LOG_PERIOD_NS)
        self.trips = 0
        """Watchdog trips while the loop ran, the one count of them (its status, its summary, `rig
        sim`): counted when judged (:meth:`_log_trip`), so the drop at a loop's clean end is not one."""
        self.counts.update(commands=0, non_finite=0)

        self._applied = self.writer(topics.APPLIED)
        on_command = self._on_command_lockstep if self.lockstep else self._on_command_realtime
        self._commands = self.subscribe(topics.COMMAND, on_command)
        if not self.lockstep:
            self.create_timer(self.params(WatchdogOptions).timeout_ms / 4000.0, self._check_watchdog,
                              clock=steady_clock())

    def sample_period_s(self) -> float:
        return self.params(ActuatorParams).dt

    def parameters_changed(self, value, prepared) -> None:
        if isinstance(value, WatchdogOptions):
            self._watchdog.timeout_ns = round(value.timeout_ms * 1e6)

    @property
    def tripped(self) -> bool:
        return self._watchdog.tripped

    @property
    def trip_unreported(self) -> bool:
        """A trip whose log line is still to come (TRIP_JUDGED_AFTER_NS)."""
        return self._trip is not None

    def _apply(self, ns: int, u: float) -> float:
        """One sample of the amplifier: g(u), published."""
        self.sample_starts(ns)
        self.counts["commands"] += 1
        self._state, out = actuator.apply(self.params(ActuatorParams), self._state, u)
        if out.rejected:
            self.counts["non_finite"] += 1
            self.health.note_rejected()
            self.log_soon("error", f"non-finite command {u!r} applied as 0 V ({self.counts['non_finite']} so far)",
                          throttle_s=1.0)
        self._applied.publish(ns, [out.applied])
        self.note_handled()
        if self.counts["commands"] == 1:  # said once the answer is out
            self.loop_closed(f"first command on {self._commands.topic_name} answered")
        return out.applied

    def _on_command_lockstep(self, ns: int, u: tuple[float]) -> None:
        if not self.outputs_ready():
            return  # the plant resends its sample
        action = self._lockstep.receive(ns, u[0])
        if isinstance(action, Ready):
            self._lockstep.answered(ns, self._apply(ns, u[0]))
        elif isinstance(action, Repeat):
            self._applied.publish(ns, [action.answer])  # a resent sample: memory not stepped twice

    def _on_command_realtime(self, ns: int, u: tuple[float]) -> None:
        if not self.outputs_ready():
            return  # before the loop closes
        now = time.monotonic_ns()
        if self._watchdog.feed(now):  # reported at once, as the trip is, with the input fresh
            self._log_trip()
            self.health.note_input(now)
            resumed = self._resume_lines.due(now)
            if resumed:
                self.log_soon("info", "commands resumed: watchdog cleared" + _times(resumed))
            self.diagnostics.publish_soon()
        self._apply(ns, u[0])
        self.health.note_answer(time.time_ns() - ns)  # stamps are wall time: the sample's age now

    def _check_watchdog(self) -> None:
        if self.done.done():  # the run is over: nothing to guard
            return
        now = time.monotonic_ns()
        if self._watchdog.check(now):
            self._trip = (now, f"no command for {(now - self._watchdog.last_fed) / 1e6:.0f} ms")
            self.diagnostics.publish_soon()
        if self._trip is not None and now - self._trip[0] >= TRIP_JUDGED_AFTER_NS:
            self._log_trip()
            self.diagnostics.publish_soon()  # the count, judged: in a status at once, as at a trip and a resume
        if self._watchdog.tripped:
            self._applied.publish(self.get_clock().now().nanoseconds, [0.0])

    def _log_trip(self) -> None:
        """The trip not judged yet, if any: the loop's clean end (INFO) when the loop ended
        upstream, a trip counted (ERROR) otherwise."""
        if self._trip is None:
            return
        (when, silent), self._trip = self._trip, None
        ended = ended_upstream(self, self._commands.topic_name) if self._watchdog.tripped else None
        if ended is not None:
            self.log_soon("info", f"watchdog: {silent}, output 0 V: the loop ended upstream ({ended} has "
                          "no publisher left)")
            return
        self.trips += 1
        trips = self._trip_lines.due(when)
        if trips:
            self.log_soon("error", f"watchdog: {silent} (timeout {self.params(WatchdogOptions).timeout_ms:g} "
                          "ms): output 0 V" + _times(trips))

    def finish(self, error: str | None = None) -> None:
        """The run is over for this process's nodes, the loop upstream still there: a trip not
        judged yet was one. (Stopped from outside instead, with a trip of the last 1.5 s not judged
        yet, that trip is taken as the loop's end: the plant's run ended, `rig` stops the rest.)"""
        if not self.done.done():
            self._log_trip()
        super().finish(error)

    def summary(self) -> str:
        return f"{super().summary()}, {TRIPS} {self.trips}"

    def status(self, now: int) -> Status:
        values = {"watchdog": "tripped" if self.tripped else "ok", "watchdog_trips": str(self.trips),
                  "non_finite_commands": str(self.counts["non_finite"])}
        if self.tripped:
            return ERROR, ["watchdog tripped: no commands, output 0 V"], values
        if self.counts["non_finite"]:
            return WARN, ["non-finite commands were applied as 0 V"], values
        return OK, [], values


def _times(events: int) -> str:
    """What a throttled line adds when it stands for more than its own event."""
    return "" if events == 1 else f" ({events} times since the last such line)"


def trips_in_log(text: str) -> int | None:
    """The trip count of the amplifier's last summary line in a process's log, None if it has none."""
    counts = re.findall(rf"\[actuator_node(?:\.stop)?\]: (?:finished|stopped): .*, {TRIPS} (\d+)", text)
    return int(counts[-1]) if counts else None


def main(args: list[str] | None = None) -> int:
    return node_main("actuator_node", ActuatorNode, args)
