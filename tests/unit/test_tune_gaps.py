"""`rig bench --tune`'s account of where the loop skipped ticks (aofc_rig.bench.tune.gaps), on a
made-up loop record whose gaps and sets are known; and when its sets end (Tuner)."""
import time

import numpy as np
import pytest

from aofc_rig.bench.tune import Tuner, gaps
from aofc_rig.tuning import settable
from rig_common.health import LoopRecord

PERIOD_S = 1e-3
START_S = 1000.0


def record(skipped: dict[int, int], samples: int = 10_000) -> LoopRecord:
    """A 1-kHz loop that skips ``skipped[k]`` ticks after sample k."""
    ticks = np.arange(samples) + np.cumsum([skipped.get(k - 1, 0) for k in range(samples)])
    stamps = np.round((START_S + ticks * PERIOD_S) * 1e9).astype(np.int64)
    return LoopRecord(stamps, np.full(samples, 100.0, dtype=np.float32))


def a_set(at_s: float, round_trip_ms: float, name: str = "gamma_m") -> dict[str, object]:
    return {"node": "aofc_node", "name": name, "sent_at_s": START_S + at_s, "round_trip_ms": round_trip_ms}


def test_gaps_are_counted_placed_and_laid_beside_the_sets_in_flight():
    loop = record({1000: 1, 5000: 30, 8000: 2})  # after 1 s, 5 s and 8 s (the 30-tick one the longest)
    sets = [a_set(4.995, 2.0, "k_pole"), a_set(7.0, 100.0)]  # the first answered 4 ms before the 5.001-s gap
    found = gaps(loop, PERIOD_S, sets)
    assert found["count"] == 3 and found["during_sets"] == 1
    assert found["longest_ms"] == pytest.approx(31.0) and found["longest_at_s"] == pytest.approx(5.001)
    assert found["longest_during"] == "aofc_node k_pole"
    span_s = (10_000 + 33 - 1) * PERIOD_S
    assert found["set_window_fraction"] == pytest.approx((0.007 + 0.105) / span_s)


def test_a_loop_that_kept_every_tick_has_no_gap():
    found = gaps(record({}), PERIOD_S, [a_set(1.0, 5.0)])
    assert (found["count"], found["during_sets"], found["longest_ms"], found["longest_during"]) == (0, 0, 0.0, None)


def test_the_sets_windows_are_counted_once_where_they_overlap():
    sets = [a_set(1.0, 800.0), a_set(1.5, 200.0)]  # the second sent while the first was in flight
    found = gaps(record({}), PERIOD_S, sets)
    assert found["set_window_fraction"] == pytest.approx((1.805 - 1.0) / ((10_000 - 1) * PERIOD_S))


class Setter:
    """Answers every read with the parameters' defaults and accepts every set, at once."""

    def __init__(self) -> None:
        self.sets: list[tuple[str, str]] = []
        self._defaults = {("/" + entry.node, entry.name): entry.default for entry in settable()}

    def values(self, node: str, names: list[str]) -> dict[str, object]:
        return {name: self._defaults[node, name] for name in names}

    def set(self, node: str, values: dict[str, object]) -> dict[str, tuple[bool, str]]:
        self.sets += [(node, name) for name in values]
        return {name: (True, "Set parameter successful") for name in values}


def test_the_sets_end_until_s_after_the_loop_closed_however_late_the_recorder_says_so():
    """The recorder's first status came 8 s after the loop closed (its count: 8,000 samples): the
    sets end 10 s after the closing, 2 s after the status; counted from the status, as before,
    they went on for 10 s (into a loop that had stopped, in `rig bench --tune`)."""
    setter = Setter()
    tuner = Tuner(setter, until_s=10.0, period_s=PERIOD_S)
    tuner.recorded(0)  # no sample yet: the loop has not closed
    assert not tuner.closed.is_set()
    before = time.monotonic()
    tuner.recorded(8_000)
    assert before - 8.0 <= tuner.closed_at <= time.monotonic() - 8.0
    try:
        assert tuner.finished(timeout_s=8.0), "the sets went on past their end"
    finally:
        tuner.stop()
    assert len(setter.sets) == 4 and tuner.error is None  # due 0, 0.5, 1 and 1.5 s after the status
