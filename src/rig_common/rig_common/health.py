"""A node's health, without ROS: sample periods, latencies, deadline misses, stale inputs and
the watchdog, summarised into the level and values of its /diagnostics status.

Times are integers in nanoseconds from whatever clock the caller uses (the node's steady or
ROS clock, or simulated time in the tests), so the logic is deterministic under test.
"""
from __future__ import annotations

import math
from array import array
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from .schema import param, parameter_set

OK, WARN, ERROR = 0, 1, 2
"""diagnostic_msgs/DiagnosticStatus levels."""
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}


@dataclass(frozen=True)
@parameter_set
class HealthThresholds:
    """When a node's status turns WARN or ERROR (the ``diagnostics.*`` parameters of every node).
    The timing entries count in realtime mode only: in lockstep nothing has a deadline.

    Why these defaults: a period p99 of 1500 µs is half a period late, what a stock kernel shows
    now and then (a bare rclpy 1-kHz timer: p99 1346 µs here); 5000 µs, five periods, is a loop
    that lost its timing. A latency p99 of 1000 µs: the answer is due within the sample's own
    period. Misses 0.005 / 0.05: the 99.5% on-time target, and ten times worse. Stale input
    after 100 ms: a hundred samples. A 10-s window: long enough for a stable p99 (10,000
    samples), short enough to show a recovery.
    """

    period_warn_us: float = param(1500.0, "realtime: WARN when the p99 interval between samples exceeds this",
                                  "us", gt=0.0)
    period_error_us: float = param(5000.0, "realtime: ERROR when the p99 interval between samples exceeds this",
                                   "us", gt=0.0)
    latency_warn_us: float = param(1000.0, "realtime: WARN when the p99 sample stamp -> answer latency exceeds "
                                   "this", "us", gt=0.0)
    latency_error_us: float = param(5000.0, "realtime: ERROR when the p99 sample stamp -> answer latency exceeds "
                                    "this", "us", gt=0.0)
    miss_warn: float = param(0.005, "realtime: WARN above this fraction of samples missing their deadline",
                             gt=0.0, le=1.0)
    miss_error: float = param(0.05, "realtime: ERROR above this fraction of samples missing their deadline",
                              gt=0.0, le=1.0)
    stale_ms: float = param(100.0, "ERROR (stale input) when no input came for this long", "ms", gt=0.0)
    window_s: float = param(10.0, "the statistics cover this much of the latest samples", "s", gt=0.0, le=3600.0,
                            read_only=True)

    def __post_init__(self) -> None:
        for warn, error in (("period_warn_us", "period_error_us"), ("latency_warn_us", "latency_error_us"),
                            ("miss_warn", "miss_error")):
            if getattr(self, warn) > getattr(self, error):
                raise ValueError(f"{warn} and {error} must be finite numbers with 0 < {warn} <= {error}, "
                                 f"got {getattr(self, warn)!r} and {getattr(self, error)!r}")


def _grade(value: float, warn: float, error: float) -> int:
    if not math.isfinite(value):
        return OK  # no data yet
    return ERROR if value > error else (WARN if value > warn else OK)


def percentiles(values) -> dict[str, float]:
    """p50, p99 and max of the values (NaN when there are none)."""
    if not len(values):
        return {"p50": math.nan, "p99": math.nan, "max": math.nan}
    a = np.fromiter(values, float, len(values))
    p50, p99 = np.percentile(a, (50.0, 99.0))
    return {"p50": float(p50), "p99": float(p99), "max": float(a.max())}


@dataclass
class Health:
    """The timing record of one node. ``period_ns`` is the nominal sample period.

    note_sample(now): a sample handled at ``now`` (its interval to the previous one is a period);
    note_latency(ns): the time from a sample's stamp to this node's answer;
    note_answer(ns): the same, and a deadline miss when it is longer than a period;
    note_miss(): a sample not answered within its period (the node decides what that means);
    note_input(now): an input arrived (for the stale-input check)."""

    period_ns: int
    thresholds: HealthThresholds = field(default_factory=HealthThresholds)
    realtime: bool = True
    counts: dict[str, int] = field(default_factory=lambda: {"samples": 0, "deadline_misses": 0, "rejected": 0})

    def __post_init__(self) -> None:
        n = max(1, int(round(self.thresholds.window_s * 1e9 / self.period_ns)))
        self._periods: deque[float] = deque(maxlen=n)
        self._latencies: deque[float] = deque(maxlen=n)
        self._misses: deque[int] = deque(maxlen=n)
        self._last_sample: int | None = None
        self._last_input: int | None = None
        self._miss_now = 0

    def note_sample(self, now: int) -> None:
        self.counts["samples"] += 1
        if self._last_sample is not None:
            self._periods.append((now - self._last_sample) / 1e3)
        self._last_sample = now
        self._misses.append(self._miss_now)
        self._miss_now = 0

    def note_latency(self, ns: int) -> None:
        self._latencies.append(ns / 1e3)

    def note_answer(self, latency_ns: int) -> None:
        """A realtime answer ``latency_ns`` after its sample's stamp: a miss when later than a period."""
        self.note_latency(latency_ns)
        if latency_ns > self.period_ns:
            self.note_miss()

    def note_miss(self) -> None:
        self.counts["deadline_misses"] += 1
        self._miss_now = 1

    def note_rejected(self) -> None:
        self.counts["rejected"] += 1

    def note_input(self, now: int) -> None:
        self._last_input = now

    def input_age_ms(self, now: int) -> float:
        """Time since the last input [ms]; NaN before the first."""
        return math.nan if self._last_input is None else (now - self._last_input) / 1e6

    def report(self, now: int) -> tuple[int, list[str], dict[str, str]]:
        """(level, the reasons for it, the key/value pairs of the status) at ``now``."""
        t = self.thresholds
        period, latency = percentiles(self._periods), percentiles(self._latencies)
        misses = float(np.mean(self._misses)) if self._misses else math.nan
        age = self.input_age_ms(now)
        level, reasons = OK, []

        def judge(grade: int, reason: str) -> None:
            nonlocal level
            if grade > OK:
                level = max(level, grade)
                reasons.append(reason)
        if self.realtime:
            judge(_grade(period["p99"], t.period_warn_us, t.period_error_us), f"period p99 {period['p99']:.0f} us")
            judge(_grade(latency["p99"], t.latency_warn_us, t.latency_error_us),
                  f"latency p99 {latency['p99']:.0f} us")
            judge(_grade(misses, t.miss_warn, t.miss_error), f"{100 * misses:.2f}% deadline misses")
        if age > t.stale_ms:
            judge(ERROR, f"stale input: none for {age:.0f} ms")
        values = {**{k: str(v) for k, v in self.counts.items()},
                  **{f"period_{k}_us": f"{v:.1f}" for k, v in period.items()},
                  **{f"latency_{k}_us": f"{v:.1f}" for k, v in latency.items()},
                  "deadline_miss_fraction": f"{misses:.5f}", "input_age_ms": f"{age:.1f}"}
        return level, reasons, values


@dataclass
class Watchdog:
    """Trips when nothing was fed for longer than ``timeout_ns``; clears on the next feed."""

    timeout_ns: int
    last_fed: int | None = None
    tripped: bool = False
    trips: int = 0

    def feed(self, now: int) -> bool:
        """An input at ``now``; True if this clears a trip."""
        self.last_fed = now
        cleared, self.tripped = self.tripped, False
        return cleared

    def check(self, now: int) -> bool:
        """True if this check trips the watchdog (only the first check past the timeout does).
        Before the first feed there is nothing to guard: the output is at rest already."""
        if self.tripped or self.last_fed is None or now - self.last_fed <= self.timeout_ns:
            return False
        self.tripped = True
        self.trips += 1
        return True


class AnswerTimes:
    """The plant's record of its loop (realtime): for every sample, how long after it was taken
    the voltage answering it arrived. Times are integers in nanoseconds from the caller's clock.
    Only the latest RECENT samples are held to match answers against; with ``keep`` the whole
    run's latencies are kept too, as 4-byte floats [µs] (-1: none arrived), 14 MB an hour."""

    RECENT = 1000
    """How many of the latest samples an answer is looked for among (a second at 1 kHz)."""

    def __init__(self, keep: bool = False) -> None:
        self._recent: deque[list[int]] = deque(maxlen=self.RECENT)
        """[stamp, time taken, latency (-1: not yet), index] of the latest samples."""
        self.latency_us = array("f")
        """With ``keep``: every sample's answer latency [µs], -1 where none arrived."""
        self._keep = keep
        self.samples = 0

    def sample(self, stamp: int, now: int) -> None:
        """Sample ``stamp`` was taken at ``now``."""
        self._recent.append([stamp, now, -1, self.samples])
        self.samples += 1
        if self._keep:
            self.latency_us.append(-1.0)

    def answer(self, stamp: int, now: int) -> int | None:
        """A voltage answering ``stamp`` arrived at ``now``: its latency [ns] if it is the first
        answer to a recent sample, else None (a repeat, or a stamp not sampled here)."""
        for entry in reversed(self._recent):
            if entry[0] == stamp:
                if entry[2] >= 0:
                    return None
                entry[2] = now - entry[1]
                if self._keep:
                    self.latency_us[entry[3]] = entry[2] / 1e3
                return entry[2]
            if entry[0] < stamp:
                return None
        return None

    def last_answered(self) -> bool:
        """The latest sample has had its answer (True before the first sample)."""
        return not self._recent or self._recent[-1][2] >= 0

    def save(self, path: str) -> None:
        """Write the kept latencies [µs] as one .npy array."""
        np.save(path, np.array(self.latency_us, dtype=np.float32))
