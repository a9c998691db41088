"""The node graph as processes (`rig sim --processes`), composed without launch: lockstep in four,
two or one process(es) equals the headless loop; a realtime run's record (in this process:
tests/graph/test_graph.py); a reader of another process that stalls as a run ends."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aofc_experiments import scenarios
from aofc_rig.graph import composition, run as graph
from aofc_rig.graph.layouts import LAYOUTS
from rig_common import topics
from support import assert_no_child_processes, assert_same_as_headless, wait_for

STALL_S = 1.0
"""[s] the reader of the stall test is stopped: longer than the last 500 samples of a lockstep run
take (0.1-0.3 s), so that the run ends while it is stopped. From the stamp, not a count: a reader
that matched the run's writer late (seen: a quiet run whose 3,000 samples took 0.54 s) still stalls."""
STALL_RUN_S = 6.0
"""[s] of the stall test's run, its mark 0.5 s before the end: the reader must match the run's writer
before the mark, which the run does not wait for (unpaced, 10.5 s of simulated time would be 0.5 s of
wall time at four times this machine's speed; a 3-s run left 0.13 s here)."""
STALL_PACE = 2.0
"""The stall run's real-time factor: its mark comes 2.75 s or more after its start on a machine of any
speed, and its last 500 samples take 0.25 s or more, less than STALL_S."""

LOOP_TOPICS = (topics.ENCODERS.name, topics.COMMAND.name, topics.APPLIED.name)


def test_lockstep_processes_equal_the_headless_loop():
    run = graph.run(scenarios.get("proposed"), "lockstep", 5.0, processes=True, layout=4)
    print(f"\nlockstep, four processes: 5 s in {run.wall_s:.2f} s; counts {run.counts}")
    assert_same_as_headless(run, 5.0)
    for name in LOOP_TOPICS:
        assert run.stamps[name] == 5000, name
        # a duplicate can only be a resend of an unanswered sample, at start-up discovery (every
        # 0.2 s until the last endpoints have matched): of the first samples, never mid-run
        assert run.counts[name] == 5000 + len(run.repeated.get(name, [])), name
        assert all(ns < 50 * 1_000_000 for ns in run.repeated.get(name, [])), (name, run.repeated[name][:5])
    assert_no_child_processes()


@pytest.mark.parametrize("layout", [2, 1])
def test_lockstep_in_fewer_processes_equals_the_headless_loop(layout):
    """rig_container composes them: each node its own, one executor a process."""
    run = graph.run(scenarios.get("proposed"), "lockstep", 2.0, processes=True, layout=layout)
    assert_same_as_headless(run, 2.0)
    assert {composition.label(g) for g in LAYOUTS[layout]} <= set(run.usage)
    assert_no_child_processes()


@pytest.mark.realtime
@pytest.mark.parametrize("layout", [1, 2])
def test_a_realtime_process_run_comes_from_the_recorder_s_complete_bag(layout):
    run = graph.run(scenarios.get("proposed"), "realtime", 2.0, processes=True, layout=layout)
    assert run.samples == 2000 and len(run.loop) == 2000  # counted from the loop's closing
    assert run.lost == {}  # graph.run raises otherwise
    # a row for every answered sample; more than the loop's 2000 only for samples from before its closing
    # that the amplifier answered before the plant heard it (the bag has their voltage, the plant's record not)
    before_closing = int(np.sum(run.received[topics.APPLIED.name] < int(run.loop.stamp_ns[0])))
    assert int(np.sum(run.loop.latency_us >= 0)) <= len(run.trajectory) <= 2000 + before_closing
    assert set(run.loop.answered) <= set(run.received[topics.COMMAND.name])
    assert "recorder_node" in run.usage and run.usage["rig"]["cpu_pct"] < 20  # no probe in this process
    assert_no_child_processes()


def test_a_run_leaves_a_reader_that_stalls_nothing_short(ros, processes):
    """A reliable reader of /encoders in another process (a bridge, a recorder), stopped whole
    (SIGSTOP) for STALL_S at the sample stamped 10.5 s, as the one-process lockstep run ends: it still gets every
    sample from its first to the run's last. The run's writers wait for their readers'
    acknowledgments before the nodes go (runtime.wait_for_readers), as a node process does; without
    that, what the reader had not received when the run ended went with the writers (issue 23,
    series 9: a Foxglove client lacked the run's last sample)."""
    listener = processes.start([sys.executable, str(Path(__file__).parents[1] / "stalling_listener.py"),
                                topics.ENCODERS.name, str(round(STALL_RUN_S * 1000)), f"{STALL_RUN_S - 0.5}s", "30",
                                str(STALL_S)],
                               stdout=subprocess.PIPE, text=True)
    import rclpy

    watcher = rclpy.create_node("watcher")  # this process's participant, the run's, knows the listener
    try:
        wait_for(lambda: watcher.count_subscribers(topics.ENCODERS.name) == 1, "the listener's subscription")
    finally:
        watcher.destroy_node()
    run = graph.run(scenarios.get("proposed"), "lockstep", STALL_RUN_S, real_time_factor=STALL_PACE)
    out, _ = listener.communicate(timeout=120)
    assert out.startswith("mark\n"), f"no stall: the listener's first sample came after {STALL_RUN_S - 0.5} s: {out}"
    count, first = map(int, out.split()[1:])
    published = run.received[topics.ENCODERS.name].tolist()
    assert count == len(published) - published.index(first), out
