"""`rig bench --tune`: what tuning a running rig costs its loop (docs/performance.md, "The loop's
thread and the side thread").

Per layout, three realtime runs of the graph as processes, recorded by the recorder's process:
without parameter sets; with a set every SET_PERIOD_S through `rig param set` (the command as a
user runs it, the rig daemon warm); and with a set every SET_PERIOD_S through the Foxglove bridge
(a ``setParameters`` request of the foxglove.sdk.v1 protocol, as a viewer's Parameters panel sends
it). The sets go round the loop nodes' settable parameters (aofc_rig.tuning), each to a nearby
value and back. Per run the plant's figures (its own record, as `rig bench`'s realtime part), and
per set path each set's round trip and the node's verdict.
"""
from __future__ import annotations

import math
import re
import subprocess
import sys
import threading
import time
from itertools import count
from pathlib import Path

import numpy as np
import yaml

from aofc_experiments import scenarios
from aofc_rig import tuning
from aofc_rig.graph.layouts import DEFAULT_LAYOUT, OBSERVER_PRIORITY
from rig_common.health import percentiles
from rig_common.params_file import PARAMETERS_KEY
from rig_foxglove.parameters import SEPARATOR

SET_PERIOD_S = 0.5
PATHS = ("no_sets", "rig_param_set", "foxglove_bridge")
END_MARGIN_S = 2.0
"""The sets stop this long before the plant's last sample is due, so that a running loop answers
each (the loop's closing is reckoned back from the sample count of the recorder's first status)."""
CALL_TIMEOUT_S = 10.0
"""How long one call (a set, a read of the values) may take before the bench counts it unanswered."""
ON_TIME_POINTS, MAX_LATENCY_RATIO, MORE_MISSED_TICKS = -0.5, 2.0, 10
"""Issue 36's Done criterion for a run with sets, against the no-set run of the same layout: on time
at most 0.5 points lower, max latency at most twice, at most 10 more missed ticks, and every sample."""
RIG = str(Path(sys.executable).parent / "rig")
BRIDGE_POLL_S = 0.1
"""How often the bridge is asked again for parameters it does not list yet."""
GAP_PERIODS = 1.5
"""A step between two samples longer than this many periods is a gap: the timer skipped a tick."""
SET_WINDOW_MARGIN_S = 0.005
"""[s] A gap this soon after a set's answer still counts as during the set (the loop takes a
change at its next sample, the node logs it after)."""


VERDICT = re.compile(r"(?:Set|Setting) parameter(?: (?P<name>\S+))? (?P<verdict>successful|failed)(?:: .*)?$")
"""A line of `rig param set`'s verdicts (the parameter named when one command sets several)."""


class CommandFailed(RuntimeError):
    """A `rig` command that failed, with the last line it wrote on stderr (its error's one line)."""

    def __init__(self, args: list[str], how: str, stderr: str | bytes | None) -> None:
        said = stderr.decode(errors="replace") if isinstance(stderr, bytes) else stderr or ""
        last = said.strip().splitlines()[-1] if said.strip() else "nothing on stderr"
        super().__init__(f"`rig {' '.join(args)}` {how}: {last}")


class CommandLine:
    """Parameters through the rig command as a user types it: `rig param dump`, and `rig param set`
    with every NAME VALUE pair of one node in one command; a wait of the command longer than
    ``timeout_s`` fails it."""

    name = "rig param set"

    def __init__(self, timeout_s: float = CALL_TIMEOUT_S) -> None:
        self.timeout_s = timeout_s

    def _param(self, *args: str) -> subprocess.CompletedProcess:
        """`rig param ARGS`, each of its waits (the node's discovery, each service call) given
        ``timeout_s``: its own default is 5 s, which a slowed node's services can take longer than
        (a dump beside a layout-4 loop at a quarter speed). Ended after twice that, so that the
        command's own wait says what it waited for; CommandFailed then, with the command's stderr."""
        command = [RIG, "param", *args, "--timeout", f"{self.timeout_s:g}"]
        try:
            return subprocess.run(command, capture_output=True, text=True, timeout=2 * self.timeout_s)
        except subprocess.TimeoutExpired as expired:
            raise CommandFailed(command[1:], f"not done within {2 * self.timeout_s:g} s", expired.stderr) from None

    def values(self, node: str, names: list[str]) -> dict[str, object]:
        done = self._param("dump", node)
        if done.returncode != 0:
            raise CommandFailed(done.args[1:], f"exited with status {done.returncode}", done.stderr)
        every = next(iter(yaml.safe_load(done.stdout).values()))[PARAMETERS_KEY]
        return {name: every[name] for name in names}

    def set(self, node: str, values: dict[str, object]) -> dict[str, tuple[bool, str]]:
        """The node's verdict on each value: (accepted, the command's line about it)."""
        pairs = [word for name, value in values.items() for word in (name, tuning.as_text(value))]
        done = self._param("set", node, *pairs)
        verdicts = {}
        for line in (done.stdout + done.stderr).splitlines():
            if found := VERDICT.match(line):
                verdicts[found["name"] or next(iter(values))] = (found["verdict"] == "successful", line)
        failed = (False, done.stderr.strip().splitlines()[-1] if done.stderr.strip() else f"status {done.returncode}")
        return {name: verdicts.get(name, failed) for name in values}


class Bridge:
    """Parameters through the Foxglove bridge on one connection, as a viewer's Parameters panel
    sets them: ``getParameters``, and one ``setParameters`` request per node; an answer not come in
    ``timeout_s`` fails."""

    name = "Foxglove bridge"

    def __init__(self, url: str, timeout_s: float = CALL_TIMEOUT_S) -> None:
        from rig_foxglove.client import Client

        self.timeout_s = timeout_s
        self.client = Client(url, timeout_s=timeout_s)
        self._ids = count()

    def values(self, node: str, names: list[str]) -> dict[str, object]:
        """The values, once the bridge has them all: it lists a node's parameters some time after
        it discovers the node (seen: one missing just after the loop closed, a KeyError)."""
        deadline = time.monotonic() + self.timeout_s
        while True:
            got = {p["name"].partition(SEPARATOR)[2]: p["value"]
                   for p in self.client.get_parameters([node + SEPARATOR + name for name in names], self._id())}
            if set(names) <= set(got) or time.monotonic() > deadline:
                return {name: got[name] for name in names}  # a KeyError names what the bridge still lacks
            time.sleep(BRIDGE_POLL_S)

    def set(self, node: str, values: dict[str, object]) -> dict[str, tuple[bool, str]]:
        """The node's verdict on each value: (accepted, the bridge's status about a refused one)."""
        after = {p["name"].partition(SEPARATOR)[2]: p["value"] for p in self.client.set_parameters(
            {node + SEPARATOR + name: value for name, value in values.items()}, self._id())}
        refused = [name for name, value in values.items() if after.get(name) != value]
        statuses = [self.client.expect("status")["message"] for _ in refused]
        said = {name: next((s for s in statuses if s.startswith(f"{node}{SEPARATOR}{name}: ")), "no status")
                for name in refused}
        return {name: (name not in said, said.get(name, "taken")) for name in values}

    def _id(self) -> str:
        return f"tune{next(self._ids)}"


class Tuner:
    """A thread that sets a parameter every SET_PERIOD_S from the loop's closing (``closed``) until
    ``until_s`` after it, going round the table, each to a nearby value and back; what each set
    took and what the node said. ``period_s``: the loop's sample period, which dates its closing
    from the first count the recorder reports (its status comes once a second: counted from the
    status's arrival, sets went on up to a second past the end, into a loop that had stopped)."""

    def __init__(self, setter, until_s: float, period_s: float) -> None:
        self.setter, self.until_s, self.period_s = setter, until_s, period_s
        self.closed_at: float | None = None
        """When the loop closed [s, monotonic], once known."""
        self.closed, self._stop = threading.Event(), threading.Event()
        self.sets: list[dict[str, object]] = []
        self.error: str | None = None
        self._thread = threading.Thread(target=self._run, name="tuner", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            self.closed.wait()
            end = (time.monotonic() if self.closed_at is None else self.closed_at) + self.until_s
            in_force = {node: self.setter.values("/" + node, names) for node, names in _names().items()}
            start = time.monotonic()
            for k, (node, name, value) in enumerate(_rotation(in_force)):
                due = start + k * SET_PERIOD_S
                if due > end or self._stop.wait(max(0.0, due - time.monotonic())):
                    return
                sent_at, began = time.time(), time.perf_counter()
                ok, said = self.setter.set("/" + node, {name: value})[name]
                self.sets.append({"node": node, "name": name, "value": value, "accepted": ok, "answer": said,
                                  "sent_at_s": sent_at, "round_trip_ms": 1e3 * (time.perf_counter() - began)})
        except Exception as error:  # noqa: BLE001 (a set that fails ends the sets, and says why)
            self.error = f"{type(error).__name__}: {error}"

    def recorded(self, samples: int) -> None:
        """graph.run's progress: the recorder's count of samples so far; the first means the loop closed."""
        if samples and self.closed_at is None:
            self.closed_at = time.monotonic() - samples * self.period_s
            self.closed.set()

    def finished(self, timeout_s: float) -> bool:
        """Whether the sets have ended by themselves within ``timeout_s``."""
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def stop(self) -> None:
        self._stop.set()
        self.closed.set()
        self._thread.join()


def _names() -> dict[str, list[str]]:
    """The settable parameters' names by node."""
    by_node: dict[str, list[str]] = {}
    for entry in tuning.settable():
        by_node.setdefault(entry.node, []).append(entry.name)
    return by_node


def _rotation(in_force: dict[str, dict[str, object]]):
    """(node, name, value) for ever: each settable parameter to a nearby value and back to the one
    in force, in the table's order (a refused nearby value is asked again and again)."""
    table = tuning.settable()
    while True:
        for entry in table:
            value = in_force[entry.node][entry.name]
            yield entry.node, entry.name, tuning.nearby(value, entry.spec)
            yield entry.node, entry.name, value


def run(scenario_name: str = "proposed", duration: float = 30.0, layouts: tuple[int, ...] = (DEFAULT_LAYOUT,),
        scheduling=None, observer_priority: int = OBSERVER_PRIORITY) -> dict[str, object]:
    """Every layout's three runs (PATHS), in this order per layout, and the criteria."""
    scenario = scenarios.get(scenario_name)
    result: dict[str, object] = {"tune_duration_s": duration, "set_period_s": SET_PERIOD_S, "scenario": scenario_name,
                                 "layouts": {}}
    for layout in layouts:
        runs = {path: _case(scenario, duration, layout, path, scheduling, observer_priority) for path in PATHS}
        runs["criteria"] = {path: judge(runs[path], runs["no_sets"]) for path in PATHS[1:]}
        result["layouts"][str(layout)] = runs
    return result


def _case(scenario, duration: float, layout: int, path: str, scheduling, observer_priority) -> dict[str, object]:
    from contextlib import ExitStack

    from aofc_rig import sim
    from aofc_rig.graph import bridge as live, run as graph
    from aofc_rig.graph.plan import loop_scheduling

    with ExitStack() as stack:
        tuner = None
        if path != "no_sets":
            if path == "foxglove_bridge":
                setter = Bridge(stack.enter_context(live.bridge(0, echo=None)).url)
                stack.callback(setter.client.close)
            else:
                setter = CommandLine()
                subprocess.run([RIG, "daemon", "start"], capture_output=True, timeout=CALL_TIMEOUT_S)
            tuner = Tuner(setter, duration - END_MARGIN_S, scenario.controller.dt)
            stack.callback(tuner.stop)
        run = graph.run(scenario, "realtime", duration, processes=True,
                        scheduling=loop_scheduling("realtime", layout, scheduling), layout=layout,
                        observer_priority=observer_priority,
                        complete=False, progress=None if tuner is None else tuner.recorded)
    figures = {**sim.loop_figures(run), "bag_messages_lost": int(sum(run.lost.values()))}
    sets = [] if tuner is None else tuner.sets
    figures["gaps"] = gaps(run.loop, run.trajectory.scenario.controller.dt, sets)
    return figures if tuner is None else {**figures, "sets": summary(tuner)}


def gaps(loop, period_s: float, sets: list[dict[str, object]]) -> dict[str, object]:
    """Where the loop skipped ticks: the gaps between two samples longer than GAP_PERIODS periods,
    how many began while a set was in flight (from its sending to its answer, plus
    SET_WINDOW_MARGIN_S) and the fraction of the run those windows cover (what chance would give),
    and the longest gap: its length, when (from the loop's closing) and the set in flight then."""
    stamps = loop.stamp_ns.astype(np.int64) / 1e9
    steps = np.diff(stamps)
    found = np.flatnonzero(steps > GAP_PERIODS * period_s)
    windows = [(s["sent_at_s"], s["sent_at_s"] + s["round_trip_ms"] / 1e3 + SET_WINDOW_MARGIN_S, s) for s in sets]

    def in_flight(t: float) -> dict[str, object] | None:
        return next((s for start, end, s in windows if start <= t <= end), None)
    span = float(stamps[-1] - stamps[0]) if len(stamps) > 1 else math.nan
    longest = int(found[np.argmax(steps[found])]) if len(found) else None
    during = None if longest is None else in_flight(float(stamps[longest]))
    return {"count": len(found), "during_sets": sum(in_flight(float(stamps[k])) is not None for k in found),
            "set_window_fraction": _covered([(start, end) for start, end, _ in windows]) / span,
            "longest_ms": 0.0 if longest is None else 1e3 * float(steps[longest]),
            "longest_at_s": None if longest is None else float(stamps[longest] - stamps[0]),
            "longest_during": None if during is None else f"{during['node']} {during['name']}"}


def _covered(windows: list[tuple[float, float]]) -> float:
    """The time the union of the windows covers (a set that took longer than SET_PERIOD_S
    overlaps the next one's)."""
    covered, reach = 0.0, -math.inf
    for start, end in sorted(windows):
        covered += max(0.0, end - max(start, reach))
        reach = max(reach, end)
    return covered


def summary(tuner: Tuner) -> dict[str, object]:
    """The sets' round trips (median, p99, max [ms]) and verdicts; the refused ones in full."""
    trips = percentiles([s["round_trip_ms"] for s in tuner.sets])
    return {"path": tuner.setter.name, "sets": len(tuner.sets), "accepted": sum(s["accepted"] for s in tuner.sets),
            "refused": [s for s in tuner.sets if not s["accepted"]],
            "parameters": len({(s["node"], s["name"]) for s in tuner.sets}),
            **{f"round_trip_{key}_ms": value for key, value in trips.items()}, "error": tuner.error,
            "all": tuner.sets}


def judge(tuned: dict[str, object], plain: dict[str, object]) -> dict[str, dict[str, object]]:
    """The criterion's parts for a run with sets against the no-set run: each its figure and
    whether it is met; ``ended``: every sample the duration asks for, and no set left unanswered."""
    points = 100 * (tuned["realtime_on_time_fraction"] - plain["realtime_on_time_fraction"])
    ratio = tuned["realtime_latency_max_us"] / plain["realtime_latency_max_us"]
    more = tuned["realtime_missed_ticks"] - plain["realtime_missed_ticks"]
    ended = tuned["realtime_samples"] == plain["realtime_samples"] and tuned["sets"]["error"] is None
    return {"on_time_points": {"value": points, "met": points >= ON_TIME_POINTS},
            "max_latency_ratio": {"value": ratio, "met": ratio <= MAX_LATENCY_RATIO},
            "more_missed_ticks": {"value": more, "met": more <= MORE_MISSED_TICKS},
            "ended": {"value": tuned["realtime_samples"], "met": ended}}


def text(result: dict[str, object]) -> str:
    """The figures and the criteria as lines of text."""
    lines = [f"tuning a running rig: realtime process runs of {result['tune_duration_s']:g} s, "
             f"a set every {result['set_period_s']:g} s"]
    for layout, runs in result["layouts"].items():
        lines.append(f"  layout {layout}")
        for path in PATHS:
            case = runs[path]
            line = (f"    {path:16s} on time {100 * case['realtime_on_time_fraction']:6.2f}%  "
                    f"latency p99 {case['realtime_latency_p99_us']:5.0f} us  max {case['realtime_latency_max_us']:6.0f}"
                    f" us  missed ticks {case['realtime_missed_ticks']:4d}  samples {case['realtime_samples']}")
            lines.append(line)
            found = case["gaps"]
            lines.append(f"      gaps over {GAP_PERIODS:g} periods {found['count']}"
                         + (f" ({found['during_sets']} while a set was in flight; the sets' windows cover "
                            f"{100 * found['set_window_fraction']:.1f}% of the run)" if "sets" in case else "")
                         + (f"; the longest {found['longest_ms']:.1f} ms at {found['longest_at_s']:.2f} s"
                            + (f", during a set of {found['longest_during']}" if found["longest_during"] else "")
                            if found["count"] else ""))
            if "sets" in case:
                sets = case["sets"]
                lines.append(f"      sets {sets['sets']} ({sets['parameters']} parameters): "
                             f"{sets['accepted']} accepted, "
                             f"{len(sets['refused'])} refused; round trip median {sets['round_trip_p50_ms']:.1f} ms, "
                             f"p99 {sets['round_trip_p99_ms']:.1f} ms, max {sets['round_trip_max_ms']:.1f} ms"
                             + (f"; stopped: {sets['error']}" if sets["error"] else ""))
                lines += [f"      refused: {s['node']} {s['name']} = {s['value']!r}: {s['answer']}"
                          for s in sets["refused"]]
        for path, parts in runs["criteria"].items():
            verdict = {key: "met" if part["met"] else "NOT met" for key, part in parts.items()}.get
            lines.append(f"    {path} against no_sets: on time {parts['on_time_points']['value']:+.2f} points "
                         f"(>= {ON_TIME_POINTS:g}: {verdict('on_time_points')}), max latency "
                         f"x{parts['max_latency_ratio']['value']:.2f} (<= {MAX_LATENCY_RATIO:g}: "
                         f"{verdict('max_latency_ratio')}), missed ticks {parts['more_missed_ticks']['value']:+d} "
                         f"(<= +{MORE_MISSED_TICKS}: {verdict('more_missed_ticks')}), all samples, every set "
                         f"answered: {verdict('ended')}")
    return "\n".join(lines)

