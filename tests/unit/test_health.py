"""rig_common.health: the figures and levels of /diagnostics and the watchdog, in simulated time."""
import math
import os

import numpy as np
import pytest

from rig_common.health import ERROR, OK, WARN, Health, HealthThresholds, Watchdog, percentiles

MS = 1_000_000  # ns


def run(health: Health, samples: int, period_ns: int, latency_ns: int, miss_every: int = 0, start: int = 0) -> int:
    """Feed ``samples`` samples; returns the time of the last one [ns]."""
    t = start
    for k in range(samples):
        t += period_ns
        health.note_input(t)
        health.note_latency(latency_ns)
        if miss_every and k % miss_every == 0:
            health.note_miss()
        health.note_sample(t)
    return t


def test_percentiles():
    assert percentiles(range(1, 101)) == {"p50": 50.5, "p99": pytest.approx(99.01), "max": 100.0}
    assert all(math.isnan(v) for v in percentiles([]).values())


@pytest.mark.parametrize("n", [1, 2, 3, 101, 10_000, 19_999])
def test_percentiles_are_numpy_s_linear_interpolation(n):
    """The one-partition percentiles against np.percentile's default method, on samples of a
    latency-like spread (to a few ulps: the two interpolate in different operation orders)."""
    a = np.random.default_rng(n).lognormal(6.0, 0.5, size=n)
    got = percentiles(a)
    p50, p99 = np.percentile(a, (50.0, 99.0))
    assert got == {"p50": pytest.approx(p50, rel=1e-12), "p99": pytest.approx(p99, rel=1e-12), "max": a.max()}


def test_a_loop_on_time_is_ok_and_reports_its_figures():
    health = Health(MS)
    now = run(health, 2000, MS, 200_000)
    level, reasons, values = health.report(now)
    assert (level, reasons) == (OK, [])
    assert values["samples"] == "2000" and values["deadline_misses"] == "0"
    assert values["period_p50_us"] == values["period_p99_us"] == values["period_max_us"] == "1000.0"
    assert values["latency_p99_us"] == "200.0" and values["input_age_ms"] == "0.0"


def test_the_rate_is_samples_per_second_over_the_window_not_one_over_the_median_period():
    """A loop at 1 kHz that skips every seventh tick: its median period is 1 ms, its rate 857 Hz."""
    health = Health(MS, HealthThresholds(window_s=2.0))
    t = 0
    for k in range(7000):
        t += 2 * MS if k % 6 == 5 else MS
        health.note_sample(t)
    values = health.report(t)[2]
    assert values["period_p50_us"] == "1000.0"
    assert float(values["rate_hz"]) == pytest.approx(6000 / 7, abs=1.0) and values["window_s"] == "2.0"
    assert float(health.report(t + 1000 * MS)[2]["rate_hz"]) == pytest.approx(6000 / 7 / 2, abs=1.0)  # a stop


def test_a_young_node_is_judged_over_the_time_it_has_run():
    health = Health(MS)
    now = run(health, 3000, MS, 100_000, miss_every=4)
    level, reasons, values = health.report(now)
    assert values["window_s"] == "3.0" and float(values["rate_hz"]) == pytest.approx(1000.0, abs=1.0)
    assert level == ERROR and "25.00% deadline misses in the last 3 s" in reasons


def test_a_ring_holds_the_latest_values_oldest_first():
    from rig_common.health import Ring

    ring = Ring("d", 5)
    assert list(ring.values()) == []
    for value in range(3):
        ring.append(value)
    assert list(ring.values()) == [0, 1, 2]
    for value in range(3, 7):
        ring.append(value)
    assert list(ring.values()) == [2, 3, 4, 5, 6] and ring.count == 7


@pytest.mark.parametrize("period_ms, latency_us, level", [(1, 999, OK), (1, 1001, WARN), (1, 5001, ERROR),
                                                           (2, 100, WARN), (6, 100, ERROR)])
def test_period_and_latency_levels_follow_the_thresholds(period_ms, latency_us, level):
    health = Health(MS)
    now = run(health, 500, period_ms * MS, latency_us * 1000)
    assert health.report(now)[0] == level


@pytest.mark.parametrize("miss_every, level", [(0, OK), (1000, OK), (100, WARN), (10, ERROR)])
def test_deadline_miss_levels(miss_every, level):
    health = Health(MS)
    now = run(health, 5000, MS, 100_000, miss_every)
    got, reasons, values = health.report(now)
    assert got == level
    assert int(values["deadline_misses"]) == (5000 // miss_every if miss_every else 0)


def test_misses_leave_the_window():
    health = Health(MS, HealthThresholds(window_s=1.0))
    now = run(health, 1000, MS, 100_000, miss_every=10)
    assert health.report(now)[0] == ERROR
    now = run(health, 1000, MS, 100_000, start=now)  # a second on time pushes them out
    assert health.report(now)[0] == OK and health.report(now)[2]["deadline_misses"] == "100"


def test_stale_input_is_an_error_in_both_modes():
    for realtime in (True, False):
        health = Health(MS, realtime=realtime)
        now = run(health, 10, MS, 100_000)
        assert health.report(now + 100 * MS)[0] == OK  # exactly the threshold
        level, reasons, _ = health.report(now + 101 * MS)
        assert level == ERROR and reasons == ["stale input: none for 101 ms"]


def test_lockstep_has_no_deadlines():
    health = Health(MS, realtime=False)
    now = run(health, 100, 50 * MS, 40 * MS, miss_every=1)
    assert health.report(now)[0] == OK


def test_watchdog_timing():
    dog = Watchdog(timeout_ns=20 * MS)
    assert not dog.check(10**12)  # nothing fed yet: nothing to guard
    dog.feed(0)
    assert not dog.check(20 * MS) and not dog.tripped  # exactly the timeout: still fine
    assert dog.check(20 * MS + 1) and dog.tripped and dog.trips == 1
    assert not dog.check(50 * MS) and dog.tripped and dog.trips == 1  # one trip, reported once
    assert dog.feed(51 * MS) and not dog.tripped  # the feed clears it
    assert not dog.feed(52 * MS)
    assert dog.check(73 * MS) and dog.trips == 2


@pytest.mark.parametrize("kwargs, words", [({"period_warn_us": 0.0}, "period_warn_us"),
                                           ({"miss_warn": 0.5, "miss_error": 0.1}, "miss_warn <= miss_error"),
                                           ({"stale_ms": math.nan}, "stale_ms")])
def test_bad_thresholds_name_the_field(kwargs, words):
    with pytest.raises(ValueError, match=words):
        HealthThresholds(**kwargs)


def test_the_plant_s_record_of_its_loop_has_every_sample_and_its_first_answer(tmp_path):
    from rig_common.health import AnswerTimes, LoopRecord

    record = AnswerTimes(MS, keep=True)
    for k in range(5):
        record.sample(stamp=1000 + k, now=k * MS)
        if k == 1:
            assert record.answer(1001, 1 * MS + 300_000) == 300_000
    assert record.answer(1001, 1 * MS + 400_000) is None  # a repeat: the first arrival counts
    assert record.answer(1003, 5 * MS) == 2 * MS  # late, past the next sample: recorded, and late
    assert record.answer(999, 6 * MS) is None and record.answer(2000, 6 * MS) is None  # not sampled here
    assert list(record.latency_us) == [-1, 300, -1, 2000, -1]  # -1: no voltage came back
    record.save(str(tmp_path / "t.npz"))
    saved = LoopRecord.load(tmp_path / "t.npz")
    assert list(saved.latency_us) == list(record.latency_us) and list(saved.stamp_ns) == [1000, 1001, 1002, 1003, 1004]
    assert list(saved.answered) == [1001, 1003]
    closed = saved.closed  # from the first answered sample on: 1000 went out before the loop was up
    assert list(closed.stamp_ns) == [1001, 1002, 1003, 1004] and len(closed) == 4


def test_the_loop_s_figures_count_late_answers_and_skipped_ticks():
    from rig_common.health import LoopRecord

    stamps = np.array([0, 1, 2, 3, 5, 6], dtype=np.int64) * MS  # the tick at 4 ms was skipped
    latency = np.array([-1, 300, 1200, -1, 999, 1000], dtype=np.float32)  # -1: no voltage came back
    figures = LoopRecord(stamps, latency).figures(period_us=1000.0)
    assert figures["samples"] == 5 and figures["answered"] == 4  # from the loop's closing, at 1 ms
    assert figures["span_s"] == pytest.approx(0.006) and figures["missed_ticks"] == 1
    assert figures["deadline_misses"] == 2 and figures["on_time_fraction"] == pytest.approx(0.6)
    assert figures["latency_max_us"] == 1200.0


def test_the_plant_counts_deadline_misses_as_the_run_s_figures_do():
    """One definition: the plant's live count (its status, its summary) equals the count of the
    record it saves, LoopRecord.figures; samples before the loop closed are not counted, a sample
    judged missed and answered later is counted once, and a late answer is a miss."""
    from rig_common.health import AnswerTimes, LoopRecord

    record = AnswerTimes(MS, keep=True)
    drive(record)
    figures = LoopRecord(np.array(record.stamps), np.array(record.latency_us)).figures(period_us=1000.0)
    assert figures["samples"] == 3000 - 40
    assert 0 < record.deadline_misses == figures["deadline_misses"] < figures["samples"]


def drive(record) -> None:
    """3000 samples of a loop that closes at sample 40, answered late, early or never, at random."""
    rng = np.random.default_rng(7)
    now, answers = 0, []
    for k in range(3000):
        late = int(rng.choice([MS, MS, MS, 3 * MS // 2, 3 * MS]))  # a timer that fires late now and then
        now += MS if k == 41 else late
        for arrival, stamp in sorted(a for a in answers if a[0] <= now):  # the answers that came meanwhile
            record.answer(stamp, arrival)
        answers = [(a, s) for a, s in answers if a > now]
        record.sample(stamp=k, now=now)
        if k >= 40:  # the loop closes at sample 40, answered after 41: the 40 before are not counted
            drawn = int(rng.choice([300_000, 800_000, 1_200_000, 2_500_000, -1]))
            latency = {40: 2_500_000, 41: 300_000}.get(k, drawn)
            if latency >= 0:
                answers.append((now + latency, k))
    now += 10 * MS
    for arrival, stamp in sorted(answers):
        record.answer(stamp, arrival)
    record.judge(now)


def test_the_plant_s_record_written_as_it_goes_is_the_one_kept_whole(tmp_path, monkeypatch):
    """pendulum_sim.timing_file: the settled entries handed over (here 100 at a time), late answers
    among the RECENT held included; the .npz the same as the record kept in memory."""
    from pendulum_sim.timing_file import TimingFile
    from rig_common.health import AnswerTimes, LoopRecord

    whole = AnswerTimes(MS, keep=True)
    drive(whole)
    monkeypatch.setattr(AnswerTimes, "HAND_OVER", 100)
    file = TimingFile(str(tmp_path / "timing.npz"))
    written = AnswerTimes(MS, keep=True, sink=file.put)
    drive(written)
    assert len(written.stamps) < AnswerTimes.RECENT + 100  # what an answer can still reach, and no more
    written.close()
    file.close()
    saved = LoopRecord.load(tmp_path / "timing.npz")
    assert np.array_equal(saved.stamp_ns, np.array(whole.stamps)) and len(saved) == 3000
    assert np.array_equal(saved.latency_us, np.array(whole.latency_us))
    assert written.deadline_misses == whole.deadline_misses > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["timing.npz"]  # the raw parts removed


def test_without_keep_the_record_holds_only_the_recent_samples():
    from rig_common.health import AnswerTimes

    record = AnswerTimes(MS)
    for k in range(3 * AnswerTimes.RECENT):
        record.sample(stamp=k, now=k * MS)
    assert len(record.latency_us) == 0 and record.samples == 3 * AnswerTimes.RECENT
    assert record.answer(0, 0) is None  # long gone: not matched
    assert record.answer(3 * AnswerTimes.RECENT - 1, (3 * AnswerTimes.RECENT - 1) * MS + 500) == 500


def test_a_throttled_line_counts_the_events_it_stands_for():
    from rig_common.health import Throttle

    lines = Throttle(period_ns=5000 * MS)
    assert lines.due(0) == 1  # the first event is said at once
    assert [lines.due(t * 1000 * MS) for t in (1, 2, 3, 4)] == [0, 0, 0, 0]  # one trip a second, held back
    assert lines.due(5000 * MS) == 5  # the next line stands for the four held back and itself
    assert lines.due(20_000 * MS) == 1


def test_a_process_traced_on_request_names_what_grew(tmp_path):
    """rig_common.memtrace, the lever that RIG_TRACEMALLOC_DIR pulls in a node process: off without it."""
    import subprocess
    import sys

    from rig_common import memtrace

    grow = ("from rig_common import memtrace; memtrace.start('grower'); memtrace.finish(); "
            "held = [bytearray(1000) for _ in range(2000)]; memtrace.finish()")
    subprocess.run([sys.executable, "-c", grow], check=True, env={**os.environ, memtrace.DIR_ENV: str(tmp_path)})
    assert len(list(tmp_path.glob("grower-*.snap"))) == 2
    report = memtrace.compare(tmp_path).splitlines()
    assert report[0].startswith("grower-") and "MB" in report[1] and "<string>:1" in report[1], report
    assert 2.0 <= float(report[1].split()[0]) < 2.5  # the 2,000 kB held
    untraced = {k: v for k, v in os.environ.items() if k != memtrace.DIR_ENV}
    subprocess.run([sys.executable, "-c", grow], check=True, env={**untraced, memtrace.DIR_ENV: ""}, cwd=tmp_path)
    assert len(list(tmp_path.glob("*.snap"))) == 2


@pytest.mark.parametrize("period_ns", [1_000_000, 4_420_000, 333_333, 1_000_000_000, 3_000_000_000])
def test_a_lockstep_status_comes_at_the_first_sample_of_each_second_of_simulated_time(period_ns):
    """What a lockstep node's diagnostics wait for (rig_common.diagnostics.next_period_sample) is the
    sample at which the status's period changes, as finding it sample by sample does."""
    from rig_common.diagnostics import PERIOD_NS, next_period_sample

    due, changes, statuses = next_period_sample(0, period_ns), [], []
    for samples in range(2, 5 * PERIOD_NS // period_ns + 3):
        if ((samples - 1) * period_ns) // PERIOD_NS != ((samples - 2) * period_ns) // PERIOD_NS:
            changes.append(samples)
        if samples >= due:
            statuses.append(samples)
            due = next_period_sample((samples - 1) * period_ns, period_ns)
    assert statuses == changes and len(changes) >= 2
