"""How a rig node takes a run-time parameter change: judged, and what it needs built, away from
the loop's thread (the side thread serves the parameter services: rig_common.side), then taken by
the loop's thread at the start of a sample (parameters.Handover); and the scheduled sets of a
lockstep run (ScheduledSets). docs/performance.md, "Parameter changes"."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable

import yaml
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter

from . import side, unlocked
from .health import HealthThresholds
from .parameter_host import rebuild
from .parameters import Handover, ParameterError, judge_groups
from .runtime import steady_clock
from .schema import param, parameter_set

HANDOVER_POLL_S = 0.05
"""[s] How often a node takes a handed-over change between its callbacks, for nodes that do not
sample (or before their loop closes); a sampling node takes it at its next sample boundary."""
HANDOVER_TIMEOUT_S = 2.0
"""[s] How long a parameter set waits for the loop to take the change before it answers."""
NOT_TAKEN = (f"the loop did not take the change within {HANDOVER_TIMEOUT_S:g} s (it is stalled or stopped): "
             "nothing changed")


@dataclass(frozen=True)
@parameter_set
class ScheduledSets:
    """Parameter changes at simulated times, for a lockstep run that is the same every time
    (`rig sim --set-at` writes them): each is the node's own set (judged, logged, in
    /parameter_events) at the start of the first sample stamped at or after its time. A set made
    from outside during a run takes effect at whichever sample it reaches the loop by."""

    scheduled_sets: str = param("", "lockstep: parameter changes at simulated times, 'T NAME VALUE' each, "
                                "separated by ';' (T in s)", read_only=True)


def _leading_float(entry: str) -> float:
    """The time of a ScheduledSets entry, for their order (one that has none sorts first, to be refused)."""
    try:
        return float(entry.split(None, 1)[0])
    except ValueError:
        return -math.inf


def change_lines(parameters: list[Parameter], judged: list) -> list[str]:
    """'NAME: OLD -> NEW' for each parameter of an accepted set (judged: group, new value, prepared)."""
    return [f"{p.name}: {getattr(group.value, group.names[p.name])!r} -> {getattr(value, group.names[p.name])!r}"
            for p in parameters for group, value, _ in judged if p.name in group.names]


class ParameterChanges:
    """RigNode's part that takes parameter changes (a mixin: it uses the node's ``_groups``,
    ``health`` and ``lockstep``)."""

    parameters_hosted = False
    """Whether the node leaves its parameter services to its process's parameter host (rig_common.parameter_host)."""

    def watch_parameter_sets(self) -> None:
        """Judge and hand over every run-time set from now on (once the groups are declared)."""
        self._judged: tuple[list[str], Callable[[], None] | None] = ([], None)
        """The accepted set, from :meth:`_judge` to :meth:`_hand_over`: its lines ('NAME: OLD -> NEW')
        and what applies it once stored (None: the loop has taken it already)."""
        self._handover = Handover()
        self._stamp_ns: int | None = None
        """The stamp of the latest sample the node started on (sample_starts)."""
        self._starting = False
        self.last_change = ""
        """The latest accepted set and the sample it took effect from (in the node's status)."""
        self.add_on_set_parameters_callback(self._judge)
        self.add_post_set_parameters_callback(self._hand_over)
        unlocked.publish_parameter_events_unlocked(self)

    def take_sets_between_callbacks(self) -> None:
        """From now on also between two callbacks, for a node that is not sampling; and read the
        scheduled sets (once the mode is known)."""
        self.create_timer(HANDOVER_POLL_S, self._take_between_callbacks, clock=steady_clock())
        self._scheduled = (self._schedule(self.params(ScheduledSets).scheduled_sets) if ScheduledSets in self._groups
                           else [])

    def prepared(self, cls: type) -> Any:
        """What :meth:`prepare_parameters` built for the current value of ``cls``."""
        return self._groups[cls].prepared

    def prepare_parameters(self, value: Any) -> object:
        """What a value of one of the node's parameter dataclasses needs (a redesign), built away
        from the loop's thread, or ValueError to refuse it for reasons beyond its dataclass; at
        start-up too. :meth:`parameters_changed` gets it with the value."""
        return None

    def parameters_changed(self, value: Any, prepared: object) -> None:
        """An accepted run-time change of one of the node's parameter dataclasses, on the loop's
        thread between two samples; ``prepared``: what :meth:`prepare_parameters` built for it."""

    def sample_starts(self, stamp_ns: int) -> None:
        """The node starts on the sample stamped ``stamp_ns`` (the loop's nodes call this before
        each new sample): a change handed over, and the scheduled sets due, are in force from it."""
        self._stamp_ns = stamp_ns
        if self._handover.pending or (self._scheduled and self._scheduled[0][0] <= stamp_ns):
            self._starting = True
            while self._scheduled and self._scheduled[0][0] <= stamp_ns:
                _, name, value = self._scheduled.pop(0)
                self.set_parameters([Parameter(name, value=value)])  # judged at start-up: accepted
            if self._handover.pending:
                self._handover.take(self._moment())
            self._starting = False

    def _take_between_callbacks(self) -> None:
        if self._handover.pending:
            self._handover.take(self._moment())

    def _moment(self) -> str:
        """The sample a change taken now is in force from, in words."""
        if self._stamp_ns is None:
            return "before the first sample"
        return f"{'from' if self._starting else 'after'} the sample stamped {self._stamp_ns / 1e9:.6f} s"

    def _schedule(self, text: str) -> list[tuple[int, str, Any]]:
        """ScheduledSets.scheduled_sets as (stamp [ns], name, value) in time order, each judged
        in turn against the values before it; ParameterError naming the first one refused."""
        given = [e.strip() for e in text.split(";") if e.strip()]
        if given and not self.lockstep:
            raise ParameterError("scheduled_sets need simulated time (mode lockstep); in realtime set a parameter "
                                 "while the loop runs")
        entries, values = [], {cls: group.value for cls, group in self._groups.items()}
        for entry in sorted(given, key=lambda e: _leading_float(e)):
            at, name, raw = (entry.split(None, 2) + ["", ""])[:3]
            try:
                at_s, value = float(at), yaml.safe_load(raw)
                group = next(g for g in self._groups.values() if name in g.names)
                if self.describe_parameter(name).read_only:
                    raise ValueError("it is read-only")
                if isinstance(getattr(group.value, group.names[name]), float) and isinstance(value, int):
                    value = float(value)
                values[type(group.value)] = dataclasses.replace(values[type(group.value)],
                                                                **{group.names[name]: value})
                self.prepare_parameters(values[type(group.value)])
            except (ValueError, TypeError, StopIteration, yaml.YAMLError) as error:
                raise ParameterError(f"scheduled_sets: {entry!r} refused: "
                                     f"{error or f'{name!r} is no parameter of this node'}") from None
            entries.append((round(at_s * 1e9), name, value))
        return entries

    def _judge(self, parameters: list) -> SetParametersResult:
        """A run-time set: each group's new value and what it needs, or the reason it is refused
        (nothing changes then). From the side thread (the parameter services) an accepted change
        is handed to the loop here, so that one the loop does not take in time is refused too."""
        self._judged = ([], None)
        if self.parameters_hosted:
            return SetParametersResult(successful=False, reason="this node's parameters are set through its "
                                       "parameter services, which its parameter host serves")
        try:
            judged = judge_groups(self._groups.values(), parameters)
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        if not judged:
            return SetParametersResult(successful=True)
        lines, apply = change_lines(parameters, judged), self._applier(judged)
        if not side.on_side_thread():
            self._judged = (lines, apply)  # a set on the node's own thread: applied once stored
        elif self._handover.offer(apply, HANDOVER_TIMEOUT_S):
            self._judged = (lines, None)
        else:
            return SetParametersResult(successful=False, reason=NOT_TAKEN)
        return SetParametersResult(successful=True)

    def take_judged(self, parameters: list[Parameter], judged: list[tuple[type, Any, object]]) -> str | None:
        """A set its parameter host judged (rig_common.parameter_host): each group's class, value and
        what it needs (built here when it could not be sent: parameter_host.rebuild), handed to the
        loop and stored; the reason when the loop did not take it (nothing changed then), else None."""
        judged = [(self._groups[cls], value, self.prepare_parameters(value) if rebuild(prepared) else prepared)
                  for cls, value, prepared in judged]
        lines = change_lines(parameters, judged)
        if not self._handover.offer(self._applier(judged), HANDOVER_TIMEOUT_S):
            return NOT_TAKEN
        for parameter in parameters:
            self._parameters[parameter.name] = parameter  # rclpy's store, as its own set leaves it
        self._announce(lines, self._handover.moment)
        return None

    def _applier(self, judged: list) -> Callable[[], None]:
        """What applies judged changes (group, value, prepared), on the loop's thread."""
        def apply() -> None:
            for group, value, prepared in judged:
                group.commit(value, prepared)
                if isinstance(value, HealthThresholds):
                    self.health.thresholds = value
                self.parameters_changed(value, prepared)
        return apply

    def _hand_over(self, parameters: list) -> None:
        """An accepted set, stored: applied now if made on the node's own thread (the side
        thread's was taken by the loop already); a line for each parameter, with the sample it
        takes effect from."""
        (lines, apply), self._judged = self._judged, ([], None)
        if not lines:
            return
        if apply is None:
            when = self._handover.moment
        else:
            apply()
            when = self._moment()
        self._announce(lines, when)

    def _announce(self, lines: list[str], when: str) -> None:
        """An accepted change's log line per parameter and the node's last_change."""
        for line in lines:
            unlocked.log(self.get_logger().name, "info", f"parameter {line} ({when})")
        self.last_change = f"{'; '.join(lines)} ({when})"
