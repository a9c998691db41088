"""`rig bag record` on a running realtime graph, split every second, stopped by Ctrl-C; and `rig bag
play` of a split bag, file after file (the bags' format: tests/unit/test_bag_storage.py and
tests/graph/test_bag_split.py)."""
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from aofc_experiments import scenarios
from aofc_rig.graph import run as graph
from rig_bag import parameter_log, reader
from rig_common import topics
from support import assert_strictly_readable, wait_for

BIN = Path(sys.executable).parent


@pytest.mark.realtime
def test_rig_bag_record_records_a_running_graph_into_split_files_and_stops_on_ctrl_c(processes, tmp_path):
    bag = tmp_path / "by_hand"
    rig = processes.start([str(BIN / "rig"), "sim", "--mode", "realtime", "--duration", "30"],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    recorder = processes.start([str(BIN / "rig"), "bag", "record", "-o", str(bag), "--all", "--max-bag-duration", "1"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: (bag / "by_hand_4.mcap").exists() or recorder.poll() is not None, "the bag's fifth file", 60.0)
    code = processes.end(recorder, signal.SIGINT, timeout=30)  # SIGKILL after 30 s: exit -9
    err = recorder.stderr.read()
    assert code == 0, f"rig bag record exit {code}: {err}"
    processes.end(rig, timeout=30)
    info = reader.read_info(bag)
    assert len(info.files) >= 3 and f"stopped: wrote {info.message_count} messages to {bag} (" in err, err
    # the loop's samples go on across the files, however many a second the machine's loop keeps (five
    # 1-s files held 650 at a quarter of this machine's speed, where a bound of 1000 failed)
    per_file = [{t.name: t.count for t in reader.read_info(mcap).topics}.get("/encoders", 0)
                for mcap in info.files]
    held = [n > 0 for n in per_file]
    assert held.count(True) >= 3 and all(held[held.index(True):]), per_file
    assert assert_strictly_readable(bag)["/encoders"] == sum(per_file)
    # the recorder may start before the nodes, and asks them for their parameters within a second of
    # seeing them: every file after the one it first wrote them into starts with them all
    loop_nodes = {"/pendulum_node", "/actuator_node", "/aofc_node", "/reference_node"}
    known = [loop_nodes <= set(parameter_log.parameters_in(reader.read_info(mcap))) for mcap in info.files]
    assert True in known and all(known[known.index(True):]), known


def test_rig_bag_record_refuses_a_topic_that_is_not_the_rigs_and_a_used_folder(tmp_path, capsys):
    from aofc_rig.cli import main as cli

    assert cli.main(["bag", "record", "-o", str(tmp_path / "b"), "/chatter"]) == 2
    assert "chatter" in capsys.readouterr().err
    assert cli.main(["bag", "record", "-o", str(tmp_path / "b")]) == 2  # neither topics nor --all
    assert "--all" in capsys.readouterr().err
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "x").write_text("")
    assert cli.main(["bag", "record", "-o", str(tmp_path / "used"), "--all"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "not an empty folder" in err


def test_play_of_a_split_bag_publishes_every_message_and_the_clock_file_after_file(ros, processes, tmp_path):
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from rig_common import messages, runtime
    from rig_common.cdr import read_clock

    bag = tmp_path / "split"
    graph.run(scenarios.get("proposed"), "lockstep", 2.0, record=bag, storage={"max_bag_duration": 1})
    assert len(reader.read_info(bag).files) == 2
    read = messages.layout(topics.APPLIED).read
    node = Node("split_play_listener")
    got, clocks = [], []
    node.create_subscription(JointState, "/replayed", lambda raw: got.append(read(raw)[0]), topics.RECORDER_QOS,
                             raw=True)
    node.create_subscription(Clock, "/clock", lambda raw: clocks.append(read_clock(raw)), topics.RECORDER_QOS,
                             raw=True)
    executor = runtime.make_executor()
    executor.add_node(node)
    player = processes.start([str(BIN / "rig"), "bag", "play", str(bag), "--topics", "/motor/applied", "--remap",
                              "/motor/applied:=/replayed", "--clock", "--rate", "4", "--wait-subscribers", "1"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        last_ns = 1999 * 1_000_000  # the bag's last log time (2 s at 1 kHz in simulated time, from 0)
        assert runtime.spin_until(executor, lambda: len(got) == 2000 and clocks and clocks[-1] == last_ns, 60.0), \
            (len(got), clocks[-1:])
        out, _ = player.communicate(timeout=30)
        assert player.returncode == 0 and "published 2000 messages" in out
        assert got == [k * 1_000_000 for k in range(2000)]  # both files, in order, the boundary included
        # /clock from the log times across both files: never back (it keeps the newest tick only: a
        # reader may miss some, as in tests/system/test_bag_processes.py)
        # a tick repeats the time while the player waits for the next message, and at the pass's end
        assert clocks == sorted(clocks) and any(c >= 1000 * 1_000_000 for c in clocks)
    finally:  # the player is ended by the fixture
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
