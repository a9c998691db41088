"""Recording and playing as processes: recorder_node stopped by SIGINT, SIGTERM or SIGKILL (crash
safety and recovery), its refusals, and `rig bag play` into a graph (the bag of the fixture
``recorded``; the bag's format and the in-process `rig bag` commands: tests/graph/test_bag.py)."""
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from aofc_experiments import scenarios
from aofc_rig.graph import run as graph
from rig_bag import reader
from rig_common import topics
from support import assert_strictly_readable, closed_pipe_run, run_process, wait_for

BIN = Path(sys.executable).parent


def start_recording(processes, tmp_path, name):
    """A realtime rig and a recorder, both ended by the fixture ``processes`` if the test does not."""
    bag = tmp_path / name
    rig = processes.start([str(BIN / "rig"), "sim", "--mode", "realtime", "--duration", "30"],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    recorder = processes.start([str(BIN / "recorder_node"), "--ros-args", "-p", f"bag:={bag}"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    mcap = bag / f"{name}_0.mcap"
    wait_for(lambda: mcap.exists() and mcap.stat().st_size > 200_000, "the bag past its first flushes", 30.0)
    return rig, recorder, bag


@pytest.mark.realtime
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_sigint_or_sigterm_leaves_a_complete_valid_bag_and_a_summary_of_it(processes, tmp_path, sig):
    rig, recorder, bag = start_recording(processes, tmp_path, f"stopped_{sig.name}")
    code = processes.end(recorder, sig, timeout=30)  # SIGKILL after 30 s: exit -9
    err = recorder.stderr.read()
    assert code == 0, f"recorder exit {code}: {err}"
    processes.end(rig, timeout=30)
    info = reader.read_info(bag)
    assert info.message_count > 0
    # the summary it logs as it stops: what the bag holds, and where
    assert f"[recorder_node.stop]: stopped: wrote {info.message_count} messages to {bag} (" in err, err
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == info.message_count
    assert_strictly_readable(bag)  # a realtime bag, its recorder started after the nodes


@pytest.mark.realtime
def test_sigkill_loses_at_most_the_last_second_and_recover_rebuilds_the_bag(processes, tmp_path):
    rig, recorder, bag = start_recording(processes, tmp_path, "killed")
    time.sleep(1.5)  # keep recording for a while: the loss is measured against this moment
    killed_at = time.time_ns()
    processes.end(recorder, signal.SIGKILL)
    processes.end(rig, timeout=30)
    with pytest.raises(reader.BagError, match="recover"):
        reader.read_info(bag)  # no footer: refused until recovered
    out = tmp_path / "recovered"
    info = reader.recover(bag, out)
    assert (out / "metadata.yaml").is_file()
    encoders = next(t for t in info.topics if t.name == "/encoders")
    assert encoders.count > 500
    assert killed_at - info.end_ns <= 1_000_000_000, "more than the last second was lost"


def test_recording_needs_a_new_directory(recorded):
    _, bag = recorded
    out = run_process([str(BIN / "recorder_node"), "--ros-args", "-p", f"bag:={bag}"], timeout=60)
    assert out.returncode == 2 and "not empty" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    out = run_process([str(BIN / "recorder_node")], timeout=60)
    assert out.returncode == 2 and "bag" in out.stderr


def test_playing_the_recorded_reference_into_a_fresh_graph_reproduces_the_run(recorded, processes):
    run, bag = recorded
    player = processes.start([str(BIN / "rig"), "bag", "play", str(bag), "--topics", "/reference",
                              "--wait-subscribers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    again = graph.run(scenarios.get("proposed"), "lockstep", 2.0, with_reference=False)
    out, err = player.communicate(timeout=60)
    assert player.returncode == 0 and "published 2001 messages" in out, err
    for column in run.trajectory.data:
        assert (again.trajectory[column] == run.trajectory[column]).all(), column


def missing(raws: list[bytes]) -> str:
    """Which of the bag's 2,000 /motor/applied samples a listener lacks: how many, the first and the last."""
    from rig_common import messages

    stamps = {messages.layout(topics.APPLIED).read(raw)[0] // 1_000_000 for raw in raws}
    lacking = sorted(set(range(2000)) - stamps)
    return f"lacks {len(lacking)}" + (f", samples {lacking[0]}..{lacking[-1]}" if lacking else "")


def test_play_remaps_topics_and_publishes_the_clock(recorded, ros, processes):
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from rig_common import runtime
    from rig_common.cdr import read_clock

    _, bag = recorded
    node = Node("play_listener")
    got, clocks = [], []
    # a recorder's deep history: this test's callbacks, beside two CPU hogs, fell more than 1,000 behind
    node.create_subscription(JointState, "/replayed", got.append, topics.RECORDER_QOS, raw=True)
    node.create_subscription(Clock, "/clock", lambda raw: clocks.append(read_clock(raw)), topics.RECORDER_QOS,
                             raw=True)
    executor = runtime.make_executor()
    executor.add_node(node)
    player = processes.start([str(BIN / "rig"), "bag", "play", str(bag), "--topics", "/motor/applied",
                              "--remap", "/motor/applied:=/replayed", "--clock", "--rate", "4",
                              "--wait-subscribers", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    last_ns = 1999 * 1_000_000  # the bag's last sample (2 s at 1 kHz, the first at 0)
    try:
        assert runtime.spin_until(executor, lambda: len(got) == 2000 and clocks and clocks[-1] == last_ns, 60.0), \
            (len(got), clocks[-1:], missing(got))
        player.communicate(timeout=30)
        assert player.returncode == 0
        # /clock at 40 Hz of wall time, as `ros2 bag play --clock` (before: one per message, 3.4-3.9 kHz;
        # its ticks: tests/unit/test_bag_tables.py), the playback's time, and the pass's end its last log
        # time; the newest tick only is kept (topics.CLOCK_QOS): a reader that falls behind may miss
        # ticks, never sees time go back or repeat (a replay held back stands still: rig_bag.player.Ticks
        # sends no repeat; before, 402 ms came twice in a fresh clone's CI, 2026-12-25 07:30), and always
        # gets the last one
        assert clocks == sorted(set(clocks)) and set(clocks) <= {k * 1_000_000 for k in range(2000)}
    finally:  # the player is ended by the fixture
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()


STALL_S = 1.0
"""[s] the listener of the stall test is stopped: 4,000 messages at --rate 4, more than the 1,000 a
KEEP_LAST writer of the recorded depth would keep for it (0.6 s lost 77 of 2,000 so)."""


def test_a_reader_that_stalls_holds_the_replay_back_and_loses_nothing(recorded, processes):
    """A reliable reader of a --rate 4 replay, stopped whole (SIGSTOP, its DDS threads too) for
    STALL_S after its 400th message, still gets all 2,000: the player's
    KEEP_ALL writer waits for it (run q3 of issue 23 lost a block of 88 in
    test_play_remaps_topics_and_publishes_the_clock to such a stall, with a KEEP_LAST 1000 writer)."""
    import os

    _, bag = recorded
    listener = processes.start([sys.executable, str(Path(__file__).parents[1] / "stalling_listener.py"),
                                "/stalled", "2000", "400", "90"], stdout=subprocess.PIPE, text=True)
    player = processes.start([str(BIN / "rig"), "bag", "play", str(bag), "--topics", "/motor/applied",
                              "--remap", "/motor/applied:=/stalled", "--rate", "4", "--wait-subscribers", "1"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert listener.stdout.readline().strip() == "mark"
    os.kill(listener.pid, signal.SIGSTOP)
    time.sleep(STALL_S)  # the stall this test injects, not a wait for something
    os.kill(listener.pid, signal.SIGCONT)
    out, _ = listener.communicate(timeout=120)
    assert out.split()[0] == "2000", out
    _, err = player.communicate(timeout=60)
    assert player.returncode == 0, err


def test_bag_commands_end_quietly_on_a_closed_stdout(recorded):
    _, bag = recorded
    for args in (["info", str(bag)], ["info", str(bag), "--json"], ["replay-controller", str(bag)]):
        assert closed_pipe_run([str(BIN / "rig"), "bag", *args]) == (141, ""), args
