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
from typing import Callable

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


QUANTILES = {"p50": 0.50, "p99": 0.99}


def percentiles(values) -> dict[str, float]:
    """p50, p99 and max of the values (NaN when there are none): np.percentile's default, linear
    interpolation between the closest ranks, from one np.partition instead of np.percentile's
    own (a third of its time on 10,000 samples here: a node's status runs on its loop's thread)."""
    a = np.asarray(values, dtype=float)
    n = len(a)
    if not n:
        return {**{key: math.nan for key in QUANTILES}, "max": math.nan}
    position = {key: q * (n - 1) for key, q in QUANTILES.items()}
    ranks = {key: (int(p), min(int(p) + 1, n - 1)) for key, p in position.items()}
    ranked = np.partition(a, sorted({n - 1, *(r for pair in ranks.values() for r in pair)}))
    return {**{key: float(ranked[low] + (ranked[high] - ranked[low]) * (position[key] - low))
               for key, (low, high) in ranks.items()}, "max": float(ranked[n - 1])}


class Ring:
    """The latest ``size`` numbers of one kind, in a preallocated array: appending is a store, with
    no object per sample for the cyclic GC to scan, and :meth:`values` hands numpy the buffer
    without converting a Python object per number (a deque of 10,000 floats cost a node's 1-Hz
    status 2-4 ms of its loop thread, 20 ms the first time)."""

    def __init__(self, typecode: str, size: int) -> None:
        self._buffer = array(typecode, bytes(array(typecode).itemsize * size))
        self._size = size
        self.count = 0
        """Numbers appended so far (also those pushed out)."""

    def append(self, value) -> None:
        self._buffer[self.count % self._size] = value
        self.count += 1

    def values(self) -> np.ndarray:
        """The numbers held, oldest first (a copy)."""
        held, count = np.frombuffer(self._buffer, dtype=self._buffer.typecode), self.count  # once: the loop appends
        if count < self._size:
            return held[:count].copy()
        start = count % self._size
        return np.concatenate((held[start:], held[:start]))


@dataclass
class Health:
    """The timing record of one node. ``period_ns`` is the nominal sample period.

    note_sample(now): a sample handled at ``now`` (its interval to the previous one is a period);
    note_latency(ns): the time from a sample's stamp to this node's answer;
    note_answer(ns): the same, and a deadline miss when it is longer than a period;
    note_miss(): a sample not answered within its period (the node decides what that means);
    note_input(now): an input arrived (for the stale-input check).

    Rate, periods and misses are figures over the samples of the last ``window_s`` (or since the
    first sample, if that is shorter), latencies over as many of the latest answers."""

    period_ns: int
    thresholds: HealthThresholds = field(default_factory=HealthThresholds)
    realtime: bool = True
    counts: dict[str, int] = field(default_factory=lambda: {"samples": 0, "deadline_misses": 0, "rejected": 0})
    on_sample: Callable[[int], None] | None = None
    """Called with the count of samples after each (rig_common.diagnostics: the statuses of lockstep)."""

    HEADROOM = 2
    """The rings hold twice a window's samples at the nominal rate, so that a loop running faster
    (lockstep) is still judged over most of its window."""

    def __post_init__(self) -> None:
        n = self.HEADROOM * max(1, int(round(self.thresholds.window_s * 1e9 / self.period_ns)))
        self._times = Ring("q", n)
        self._missed = Ring("q", n)
        """The times of the samples that missed their deadline (as many as the samples': each of the
        latest n samples that missed is there; appended at a miss only, not once a sample)."""
        self._latencies = Ring("d", n // self.HEADROOM)
        self._first_sample: int | None = None
        self.last_sample: int | None = None
        """When the latest sample was handled (the caller's clock) [ns]."""
        self._last_input: int | None = None
        self._miss_now = False

    def note_sample(self, now: int) -> None:
        counts = self.counts
        samples = counts["samples"] = counts["samples"] + 1
        if self._first_sample is None:
            self._first_sample = now
        self.last_sample = now
        self._times.append(now)
        if self._miss_now:
            self._missed.append(now)
            self._miss_now = False
        if self.on_sample is not None:
            self.on_sample(samples)

    def note_latency(self, ns: int) -> None:
        self._latencies.append(ns / 1e3)

    def note_answer(self, latency_ns: int) -> None:
        """A realtime answer ``latency_ns`` after its sample's stamp: a miss when later than a period."""
        self.note_latency(latency_ns)
        if latency_ns > self.period_ns:
            self.note_miss()

    def note_miss(self, misses: int = 1) -> None:
        self.counts["deadline_misses"] += misses
        self._miss_now = True

    def note_rejected(self) -> None:
        self.counts["rejected"] += 1

    def note_input(self, now: int) -> None:
        self._last_input = now

    def input_age_ms(self, now: int) -> float:
        """Time since the last input [ms]; NaN before the first."""
        return math.nan if self._last_input is None else (now - self._last_input) / 1e6

    def window(self, now: int) -> tuple[float, np.ndarray, int]:
        """(the span [s] the figures cover, the sample times within it, how many of them missed their
        deadline): the last window_s, or less when the node has sampled for less, or when the rings
        hold less."""
        times, missed = self._times.values(), self._missed.values()
        start = now - round(self.thresholds.window_s * 1e9)
        if self._first_sample is None or not len(times):
            return 0.0, times, 0
        held_from = times[0] if self._times.count > len(times) else self._first_sample
        start = max(start, int(held_from))
        inside = times >= start
        # read beside the loop's thread: a miss appended after the times were read is not one of them
        return (now - start) / 1e9, times[inside], int(np.count_nonzero((missed >= start) & (missed <= times[-1])))

    def report(self, now: int) -> tuple[int, list[str], dict[str, str]]:
        """(level, the reasons for it, the key/value pairs of the status) at ``now``."""
        t = self.thresholds
        span_s, times, missed = self.window(now)
        period, latency = percentiles(np.diff(times) / 1e3), percentiles(self._latencies.values())
        misses = missed / len(times) if len(times) else math.nan
        rate = len(times) / span_s if span_s > 0 else math.nan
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
            judge(_grade(misses, t.miss_warn, t.miss_error),
                  f"{100 * misses:.2f}% deadline misses in the last {span_s:.0f} s")
        if age > t.stale_ms:
            judge(ERROR, f"stale input: none for {age:.0f} ms")
        values = {**{k: str(v) for k, v in self.counts.items()},
                  "rate_hz": f"{rate:.1f}", "window_s": f"{span_s:.1f}",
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


@dataclass
class Throttle:
    """At most one log line per ``period_ns`` for a recurring event; the line that is let through
    says how many events it stands for: itself and those held back since the previous line."""

    period_ns: int
    _last: int | None = None
    _held: int = 0

    def due(self, now: int) -> int:
        """An event at ``now``: how many events to report with it, or 0 to hold it back."""
        self._held += 1
        if self._last is not None and now - self._last < self.period_ns:
            return 0
        self._last, count, self._held = now, self._held, 0
        return count


class AnswerTimes:
    """The plant's record of its loop (realtime): for every sample, how long after it was taken
    the voltage answering it arrived. Times are integers in nanoseconds from the caller's clock.
    Only the latest RECENT samples are held to match answers against; with ``keep`` the whole
    run's stamps and latencies are kept too, as 8-byte integers [ns] and 4-byte floats [µs] (-1:
    none arrived), 43 MB an hour: the record every realtime figure, and the check that a
    recording of the run is complete, are taken from. With a ``sink`` as well, only the entries
    whose answer may still come are held: the others go to the sink HAND_OVER at a time (the
    plant's TimingFile writes them to disk), so that the process does not grow with the run.

    A deadline miss (the run's one definition: LoopRecord.figures counts the same from the saved
    record) is a sample from the loop's closing on whose voltage was not back within
    ``period_ns`` of its being taken, or never came: counted in :attr:`deadline_misses` as soon as
    it is known, when a late answer arrives or when :meth:`judge` finds a sample unanswered for
    longer than a period. Samples before the loop's closing (its first answered sample) are not
    counted."""

    RECENT = 1000
    """How many of the latest samples an answer is looked for among (a second at 1 kHz)."""
    HAND_OVER = 10_000
    """With a sink: the settled entries it is given at a time (10 s at 1 kHz, 120 kB)."""

    def __init__(self, period_ns: int, keep: bool = False,
                 sink: Callable[[array, array], None] | None = None) -> None:
        self.period_ns = period_ns
        self._recent: deque[list[int]] = deque(maxlen=self.RECENT)
        """[stamp, time taken, latency (-1: not yet), index, missed (0/1)] of the latest samples."""
        self._unjudged: deque[list[int]] = deque()
        """The entries of samples neither answered nor judged missed yet, oldest first."""
        self.stamps = array("q")
        """With ``keep``: every sample's stamp [ns] (with a sink: those not handed over yet)."""
        self.latency_us = array("f")
        """With ``keep``: every sample's answer latency [µs], -1 where none arrived."""
        self._keep = keep
        self._sink = sink
        self._handed = 0
        """With a sink: the entries handed over (the first of the arrays is sample _handed)."""
        self.samples = 0
        self.first_answered: int | None = None
        """The index of the first sample whose voltage came back: where the loop closed."""
        self.deadline_misses = 0
        """Samples from the loop's closing on that missed their deadline (known so far)."""

    def sample(self, stamp: int, now: int) -> None:
        """Sample ``stamp`` was taken at ``now`` (the samples before it are judged at ``now`` first)."""
        self.judge(now)
        entry = [stamp, now, -1, self.samples, 0]
        self._recent.append(entry)
        self._unjudged.append(entry)
        self.samples += 1
        if self._keep:
            self.stamps.append(stamp)
            self.latency_us.append(-1.0)
            if self._sink is not None and len(self.stamps) >= self.HAND_OVER + self.RECENT:
                self._hand_over(self.HAND_OVER)

    def _hand_over(self, count: int) -> None:
        """The first ``count`` entries to the sink: older than the RECENT an answer can reach."""
        self._sink(self.stamps[:count], self.latency_us[:count])
        del self.stamps[:count], self.latency_us[:count]
        self._handed += count

    def close(self) -> None:
        """The run is over: with a sink, every entry still held goes to it."""
        if self._sink is not None:
            self._hand_over(len(self.stamps))

    def judge(self, now: int) -> bool:
        """Every sample still unanswered more than a period after it was taken missed its deadline.
        True when every sample so far is judged (answered, or missed)."""
        unjudged = self._unjudged
        while unjudged and (unjudged[0][2] >= 0 or now - unjudged[0][1] > self.period_ns):
            entry = unjudged.popleft()
            if entry[2] < 0:
                self._missed(entry)
        return not unjudged

    def _missed(self, entry: list[int]) -> None:
        entry[4] = 1
        if self.first_answered is not None and entry[3] >= self.first_answered:
            self.deadline_misses += 1

    def answer(self, stamp: int, now: int) -> int | None:
        """A voltage answering ``stamp`` arrived at ``now``: its latency [ns] if it is the first
        answer to a recent sample, else None (a repeat, or a stamp not sampled here)."""
        for entry in reversed(self._recent):
            if entry[0] == stamp:
                if entry[2] >= 0:
                    return None
                entry[2] = now - entry[1]
                if self.first_answered is None or entry[3] < self.first_answered:
                    # the loop closed at this sample (LoopRecord.closed): the misses judged from it on count
                    self.first_answered = entry[3]
                    self.deadline_misses = sum(e[4] for e in self._recent if e[3] >= entry[3])
                if entry[2] > self.period_ns and not entry[4]:
                    self._missed(entry)
                if self._keep:
                    self.latency_us[entry[3] - self._handed] = entry[2] / 1e3
                return entry[2]
            if entry[0] < stamp:
                return None
        return None

    def save(self, path: str) -> None:
        """Write the kept record as one .npz file (:func:`load_record` reads it)."""
        with open(path, "wb") as out:
            np.savez(out, stamp_ns=np.array(self.stamps, dtype=np.int64),
                     latency_us=np.array(self.latency_us, dtype=np.float32))


@dataclass(frozen=True)
class LoopRecord:
    """A realtime plant's record of its loop, sample by sample, from its first sample on."""

    stamp_ns: np.ndarray
    """Each sample's stamp [ns] (wall clock)."""
    latency_us: np.ndarray
    """When its voltage came back after it was taken [µs]; -1: none did."""

    @classmethod
    def load(cls, path) -> "LoopRecord":
        with np.load(path) as data:
            return cls(data["stamp_ns"], data["latency_us"])

    @property
    def closed(self) -> "LoopRecord":
        """The record from the loop's closing on: its first answered sample (the samples sent
        before every node was up are not the loop's)."""
        answered = np.flatnonzero(self.latency_us >= 0)
        start = int(answered[0]) if len(answered) else len(self.latency_us)
        return LoopRecord(self.stamp_ns[start:], self.latency_us[start:])

    @property
    def answered(self) -> np.ndarray:
        """The stamps of the samples whose voltage came back [ns]."""
        return self.stamp_ns[self.latency_us >= 0]

    def __len__(self) -> int:
        return len(self.stamp_ns)

    def figures(self, period_us: float) -> dict[str, float]:
        """How the loop kept time, from its closing on: ``samples``, ``span_s`` (the wall time they
        took), ``missed_ticks`` (the periods of that span in which no sample was taken: a sampling
        timer that fires late skips the ticks it missed), ``answered``,
        ``deadline_misses`` (samples whose voltage was not back within ``period_us`` of being
        taken, or never came), ``on_time_fraction``, and ``latency_p50/p99/max_us`` of the answered."""
        closed = self.closed
        latency = closed.latency_us
        on_time = int(np.count_nonzero((latency >= 0) & (latency <= period_us)))
        answered = latency[latency >= 0]
        span_s = (int(closed.stamp_ns[-1]) - int(closed.stamp_ns[0])) / 1e9 + period_us / 1e6 if len(closed) else 0.0
        missed = max(0, round(span_s * 1e6 / period_us) - len(latency))
        return {"samples": len(latency), "span_s": span_s, "missed_ticks": missed, "answered": len(answered),
                "deadline_misses": len(latency) - on_time,
                "on_time_fraction": on_time / len(latency) if len(latency) else math.nan,
                **{f"latency_{key}_us": value for key, value in percentiles(answered).items()}}
