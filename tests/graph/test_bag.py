"""Recording: MCAP bags in the ros2 profile that rosbag2 and other tools read, metadata.yaml
that agrees with them, and bad input to every `rig bag` command, on the bag of a run through the
graph in this process (the fixture ``recorded``). The recorder and player as processes:
tests/system/test_bag_processes.py."""
import hashlib
import json
import random
import sys
from collections import Counter
from pathlib import Path

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from mcap.reader import make_reader
from mcap.writer import Writer
from rclpy.serialization import deserialize_message

from aofc_rig.cli import main as cli
from rig_bag import definitions, reader
from rig_bag.player import message_class
from rig_common import topics
from support import assert_strictly_readable


def test_recorded_bag_is_a_ros2_mcap_with_full_schemas_and_channel_metadata(recorded):
    run, bag = recorded
    mcap = bag / f"{bag.name}_0.mcap"
    with open(mcap, "rb") as f:
        r = make_reader(f)
        assert r.get_header().profile == "ros2"
        summary = r.get_summary()
        per_topic = {summary.channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}
        diagnostics = per_topic["/diagnostics"]  # counted in test_statuses_come_every_simulated_second
        # every node's parameters: its declaration event (or the recorder's snapshot of it), one per node
        assert per_topic["/parameter_events"] >= 4
        # 2000 a topic, the reference one more (sent a tick ahead: y_d of the tick after the last)
        assert summary.chunk_indexes and summary.statistics.message_count == (14001 + diagnostics
                                                                              + per_topic["/parameter_events"])
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {"sensor_msgs/msg/JointState", "rosgraph_msgs/msg/Clock",
                                "diagnostic_msgs/msg/DiagnosticArray", "rcl_interfaces/msg/ParameterEvent"}
        joint = schemas["sensor_msgs/msg/JointState"].data.decode()
        assert all(s.encoding == "ros2msg" for s in schemas.values())
        assert "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" in joint
        assert "\n" + "=" * 80 + "\nMSG: builtin_interfaces/Time\n" in joint
        assert joint.index("MSG: std_msgs/Header") < joint.index("MSG: builtin_interfaces/Time")
        assert joint.startswith((Path(sys.prefix) / "share/sensor_msgs/msg/JointState.msg").read_text())
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            profiles = yaml.safe_load(channel.metadata["offered_qos_profiles"])
            assert profiles[0]["reliability"] == "reliable" and profiles[0]["durability"] == "volatile"
            type_name = summary.schemas[channel.schema_id].name
            assert channel.metadata["topic_type_hash"] == definitions.type_hash(type_name)
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_")


def test_statuses_come_every_simulated_second(recorded):
    """A lockstep node's status comes once a second of simulated time (rig_common.diagnostics), so
    that the 2-s run's bag holds the same statuses on any machine: each node's at 1 s, and the
    reference's at 2 s too (its last message, a tick ahead of the last sample); none on wall time."""
    _, bag = recorded
    names = Counter()
    for _, _, message in reader.iter_messages(reader.read_info(bag), topics=["/diagnostics"]):
        names.update(status.name for status in deserialize_message(message.data, DiagnosticArray).status)
    assert names == {"pendulum_node: plant": 1, "actuator_node: amplifier": 1, "aofc_node: controller": 1,
                     "reference_node: reference": 2, "recorder_node: bag": 1}


def test_every_message_decodes_and_counts_match_what_was_published(recorded):
    run, bag = recorded
    counts: dict[str, int] = {}
    last_log = -1
    with open(bag / f"{bag.name}_0.mcap", "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():  # file order
            deserialize_message(message.data, message_class(schema.name))
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            assert message.log_time >= last_log, "log times go backwards"
            last_log = message.log_time
    for topic, published in run.counts.items():
        assert counts["/" + topic] == published == 2000 + (topic == "reference"), topic
    assert counts["/clock"] == 2000  # and every /diagnostics status decoded above
    assert assert_strictly_readable(bag) == counts


def test_metadata_yaml_agrees_with_the_file(recorded):
    _, bag = recorded
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    info = reader.read_info(bag)
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap" and meta["ros_distro"] == "jazzy"
    assert meta["relative_file_paths"] == [info.mcap.name] == [meta["files"][0]["path"]]
    assert meta["message_count"] == info.message_count == meta["files"][0]["message_count"]
    assert meta["starting_time"]["nanoseconds_since_epoch"] == info.start_ns
    assert meta["duration"]["nanoseconds"] == info.end_ns - info.start_ns
    listed = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert set(listed) == {t.name for t in info.topics} == {"/" + t.name.lstrip("/") for t in topics.ALL}
    for topic in info.topics:
        entry = listed[topic.name]
        md = entry["topic_metadata"]
        assert entry["message_count"] == topic.count
        assert md["type"] == topic.type_name and md["serialization_format"] == "cdr"
        assert md["offered_qos_profiles"] == topic.qos_profiles  # a list in version 9, the same as the channel's
        assert md["type_description_hash"] == topic.type_hash


def test_rig_bag_info_prints_topics_counts_rates_and_qos(recorded, capsys):
    _, bag = recorded
    assert cli.main(["bag", "info", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "/encoders" in out and "sensor_msgs/msg/JointState" in out and "2000 msgs" in out
    assert "reliable, keep_last 10, volatile" in out and "duration:  1.999 s" in out


# -- bad input: a corpus of broken bags, every command, one line and a non-zero exit

def foreign_mcap(path: Path) -> None:
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="test")
        schema = w.register_schema(name="Point", encoding="jsonschema", data=b"{}")
        channel = w.register_channel(topic="/p", message_encoding="json", schema_id=schema)
        w.add_message(channel, log_time=1, data=b"{}", publish_time=1)
        w.finish()


def corpus(recorded_bag: Path, where: Path) -> list[Path]:
    source = (recorded_bag / f"{recorded_bag.name}_0.mcap").read_bytes()
    rng = random.Random(7)
    items = {"empty.mcap": b"", "random.mcap": bytes(rng.randrange(256) for _ in range(5000)),
             "magic_only.mcap": source[:8]}
    for cut in (9, 100, 4096, len(source) // 3, len(source) - 100, len(source) - 1):
        items[f"truncated_{cut}.mcap"] = source[:cut]
    for i in range(4):
        flipped = bytearray(source)
        for _ in range(20):
            flipped[rng.randrange(8, len(flipped))] ^= 0xFF
        items[f"flipped_{i}.mcap"] = bytes(flipped)
    wrong = bytearray(source)
    index = wrong.find(b"ros2")
    wrong[index:index + 4] = b"ros1"
    items["wrong_profile.mcap"] = bytes(wrong)
    paths = []
    for name, data in items.items():
        (where / name).write_bytes(data)
        paths.append(where / name)
    foreign_mcap(where / "foreign.mcap")
    paths.append(where / "foreign.mcap")
    (where / "no_such_dir").mkdir()
    paths.append(where / "no_such_dir")
    return paths


def test_bad_bags_get_one_line_and_a_non_zero_exit_and_stay_untouched(recorded, tmp_path, capsys):
    _, bag = recorded
    for path in corpus(bag, tmp_path):
        before = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None
        for args in (["bag", "info", str(path)], ["bag", "recover", str(path), str(tmp_path / f"out_{path.name}")],
                     ["bag", "play", str(path), "--rate", "1000"], ["bag", "replay-controller", str(path)]):
            code = cli.main(args)
            out, err = capsys.readouterr()
            if code == 0:  # only a recoverable truncation or flip may succeed, and then only recover
                assert args[1] == "recover", (path.name, out)
                reader.read_info(tmp_path / f"out_{path.name}")  # and what it wrote is a valid bag
                continue
            assert code == 2, (path.name, args, err)
            assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, (path.name, err)
        if before is not None:
            assert hashlib.sha256(path.read_bytes()).hexdigest() == before, f"{path.name} was modified"


def test_replay_controller_reports_identical_commands_and_summarises_differences(recorded, tmp_path, capsys):
    _, bag = recorded
    assert cli.main(["bag", "replay-controller", str(bag)]) == 0
    assert capsys.readouterr().out.strip() == "identical: 2000 commands (parameters: bag)"
    params = tmp_path / "no_nn.yaml"
    params.write_text("aofc_node:\n  ros__parameters:\n    use_nn: false\n    mode: lockstep\n")
    assert cli.main(["bag", "replay-controller", str(bag), "--params", str(params), "--json"]) == 1
    import json

    result = json.loads(capsys.readouterr().out)
    assert result["compared"] == 2000 and 0 < result["differing"] <= 2000 and result["max_abs_du"] > 0.01
    bad = tmp_path / "bad.yaml"
    bad.write_text("aofc_node:\n  ros__parameters:\n    gamma_m: -1.0\n")
    assert cli.main(["bag", "replay-controller", str(bag), "--params", str(bad)]) == 2
    assert "gamma_m" in capsys.readouterr().err

# -- bags as a recorder started after the loop, or a realtime run, leaves them: rewritten from `recorded`

REALTIME_EPOCH_NS = 1_797_227_355_000_000_000
"""Where a realtime run's stamps start: the wall clock (lockstep ones start at 0)."""


def rewrite(source: Path, target: Path, keep=lambda topic, log_ns: True, shift_ns: int = 0) -> Path:
    """A copy of the bag ``source`` with the messages ``keep(topic, log_ns)`` accepts; with
    ``shift_ns``, only the loop's sample topics, every time (log, publish, sample stamp) moved by it."""
    from rig_bag.bag import BagWriter, TopicInfo
    from rig_common import messages

    info = reader.read_info(source)
    layouts = {"/" + t.name: messages.layout(t) for t in topics.SAMPLES}
    chosen = [t for t in info.topics if not shift_ns or t.name in layouts]
    writer = BagWriter(target, [TopicInfo(t.name, t.type_name, definitions.message_definition(t.type_name),
                                          tuple(t.qos_profiles), t.type_hash) for t in chosen])
    for channel, _, message in reader.iter_messages(info, topics=[t.name for t in chosen]):
        if keep(channel.topic, message.log_time):
            data = message.data
            if shift_ns:
                stamp, values = layouts[channel.topic].read(data)
                data = layouts[channel.topic].encode(stamp + shift_ns, values)
            writer.write(channel.topic, data, message.log_time + shift_ns, message.publish_time + shift_ns)
    writer.close()
    return target


def late_recorder(recorded_bag: Path, target: Path, from_s: float = 0.5, internals_from_s: float | None = None):
    """The sample topics from ``from_s`` (the internals from ``internals_from_s``), /clock throughout."""
    def keep(topic, log_ns):
        start = internals_from_s if topic == "/controller/internals" and internals_from_s is not None else from_s
        return topic == "/clock" or log_ns >= start * 1e9
    return rewrite(recorded_bag, target, keep)


def test_bag_info_gives_each_topic_its_rate_over_its_own_span(recorded, tmp_path, capsys):
    _, bag = recorded
    late = late_recorder(bag, tmp_path / "late")  # 1.5 s of samples in a bag 2 s long
    spans: dict[str, list[int]] = {}
    for channel, _, message in reader.iter_messages(reader.read_info(late)):
        spans.setdefault(channel.topic, []).append(message.log_time)
    assert cli.main(["bag", "info", str(late), "--json"]) == 0
    listed = {t["name"]: t for t in json.loads(capsys.readouterr().out)["topics"]}
    for name, times in spans.items():
        assert (listed[name]["first_ns"], listed[name]["last_ns"]) == (times[0], times[-1]), name
        if times[-1] == times[0]:  # /parameter_events: every node declared at the same (simulated) time
            assert listed[name]["rate_hz"] is None, name
            continue
        expected = (len(times) - 1) / ((times[-1] - times[0]) / 1e9)
        assert listed[name]["rate_hz"] == pytest.approx(expected, rel=1e-12), name
        if name not in ("/diagnostics", "/parameter_events"):  # 1 Hz of simulated time; at start-up
            assert listed[name]["rate_hz"] == pytest.approx(1000.0, abs=1.0), name  # not 750 Hz (1500 over 2 s)
    assert cli.main(["bag", "info", str(late)]) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if "/motor/command" in line)
    assert f"{listed['/motor/command']['rate_hz']:.1f} Hz" in row


def test_replay_controller_refuses_a_bag_that_starts_after_the_loop(recorded, tmp_path, capsys):
    _, bag = recorded
    late = late_recorder(bag, tmp_path / "late")
    assert cli.main(["bag", "replay-controller", str(late)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1, err
    assert "does not start at the controller's initial state" in err and "y_m " in err
    assert cli.main(["bag", "replay-controller", str(late), "--json"]) == 2
    result = json.loads(capsys.readouterr().out)
    assert result["starts_at_initial_state"] is False and result["start_stamp_s"] == pytest.approx(0.5, abs=0.002)
    assert result["state_at_start"]["y_m"] != 0.0 and result["compared"] == result["differing"] > 0


def test_replay_controller_gives_times_after_the_bags_first_sample(recorded, tmp_path, capsys):
    _, bag = recorded
    params = tmp_path / "no_nn.yaml"
    params.write_text("aofc_node:\n  ros__parameters:\n    use_nn: false\n")
    assert cli.main(["bag", "replay-controller", str(bag), "--params", str(params), "--json"]) == 1
    lockstep = json.loads(capsys.readouterr().out)
    realtime = rewrite(bag, tmp_path / "realtime", shift_ns=REALTIME_EPOCH_NS)
    assert cli.main(["bag", "replay-controller", str(realtime), "--params", str(params), "--json"]) == 1
    result = json.loads(capsys.readouterr().out)
    assert result["starts_at_initial_state"] is True and result["differing"] == lockstep["differing"]
    assert result["start_stamp_s"] == REALTIME_EPOCH_NS / 1e9  # the old keys keep their meaning: stamps
    assert result["first_difference_s"] == pytest.approx(REALTIME_EPOCH_NS / 1e9 + lockstep["first_difference_s"])
    assert result["first_difference_after_start_s"] == lockstep["first_difference_s"]
    assert cli.main(["bag", "replay-controller", str(realtime), "--params", str(params)]) == 1
    out = capsys.readouterr().out
    assert out.startswith(f"different: {lockstep['differing']} of 2000 commands") and "1797" not in out
    assert f"first at t = {lockstep['first_difference_s']:.3f} s after the bag's first sample" in out


def test_replay_controller_says_when_the_bag_cannot_show_the_controllers_start(recorded, tmp_path, capsys):
    _, bag = recorded
    params = tmp_path / "no_nn.yaml"
    params.write_text("aofc_node:\n  ros__parameters:\n    use_nn: false\n")
    partial = late_recorder(bag, tmp_path / "partial", from_s=0.0, internals_from_s=0.5)
    assert cli.main(["bag", "replay-controller", str(partial), "--params", str(params)]) == 1
    out = capsys.readouterr().out.strip()
    assert out.startswith("different: ") and len(out.splitlines()) == 1
    assert "whether it starts at the controller's initial state is unknown" in out
    assert cli.main(["bag", "replay-controller", str(partial)]) == 0  # the commands are still the recorded ones


def test_a_node_that_ran_before_the_recorder_is_snapshot_in_canonical_cdr(ros, tmp_path):
    """Its declarations went out before the recorder listened, so the recorder asks it for its
    parameters and writes the event itself (rig_common.cdr.encode_parameter_event): a strict
    reader takes the bag, and the bag gives the node's values back."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from rig_bag.parameter_log import parameters_in
    from rig_bag.recorder_node import RecorderNode
    from support import Harness

    early = Node("early_node")
    early.declare_parameter("gain", 2.5)
    early.declare_parameter("label", "δ")
    early.declare_parameter("steps", [1, 2, 3])
    bag = tmp_path / "snapshot"
    recorder = RecorderNode(parameter_overrides=[Parameter("bag", value=str(bag))])
    h = Harness(early, recorder)
    try:
        assert h.until(lambda: recorder.snapshots.recorded("/early_node"), 30.0)
    finally:
        h.close()
    assert assert_strictly_readable(bag)[topics.PARAMETER_EVENTS.name] >= 1
    found = parameters_in(reader.read_info(bag))["/early_node"]
    assert found.initial == {"use_sim_time": False, "start_type_description_service": True, "gain": 2.5,
                             "label": "δ", "steps": [1, 2, 3]}
    assert found.changes == []


def test_a_node_heard_declaring_only_some_parameters_has_them_all_in_the_bag(ros, tmp_path):
    """The recorder hears a node's declarations only once its reader has matched the node's writer,
    which can happen while the node declares (issue 23: a bag lacked aofc_node's first 16
    declarations, gamma_m among them, beside two CPU hogs). The node is asked all the same, and the
    bag holds each parameter once: those it was heard declaring as it declared them, the others
    from its answer."""
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from rig_bag.parameter_log import parameters_in
    from rig_bag.recorder_node import RecorderNode
    from support import Harness, wait_for

    node = Node("half_heard_node")
    node.declare_parameter("gain", 2.5)  # no recorder yet
    bag = tmp_path / "half"
    recorder = RecorderNode(parameter_overrides=[Parameter("bag", value=str(bag))])
    wait_for(lambda: node.count_subscribers(topics.PARAMETER_EVENTS.name) >= 1, "the recorder's reader")
    node.declare_parameter("steps", 7)  # heard (nothing spins yet, so the recorder has asked nothing)
    h = Harness(node, recorder)
    try:
        assert h.until(lambda: recorder.snapshots.recorded("/half_heard_node"), 30.0)
    finally:
        h.close()
    events = [deserialize_message(m.data, ParameterEvent) for _, _, m in
              reader.iter_messages(reader.read_info(bag), topics=[topics.PARAMETER_EVENTS.name])]
    declared = [p.name for e in events if e.node == "/half_heard_node" for p in e.new_parameters]
    assert sorted(declared) == ["gain", "start_type_description_service", "steps", "use_sim_time"], declared
    found = parameters_in(reader.read_info(bag))["/half_heard_node"]
    assert found.initial == {"use_sim_time": False, "start_type_description_service": True, "gain": 2.5, "steps": 7}


def test_hidden_nodes_are_left_out_of_the_bags_parameters(ros, tmp_path):
    """The terminal tools' own nodes (`_rig_cli_<pid>`, a daemon's) are not the rig's: a hidden
    node running before the recorder is not snapshot, the events of one that declares and changes
    parameters while the recorder listens are left out (and counted in its summary), and a visible
    node beside them is recorded."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from rig_bag import baginfo
    from rig_bag.parameter_log import parameters_in
    from rig_bag.recorder_node import SNAPSHOT_PERIOD_S, RecorderNode
    from support import Harness

    nodes = [Node(name) for name in ("_rig_cli_1", "visible_node")]
    for node in nodes:
        node.declare_parameter("gain", 2.5)
    bag = tmp_path / "hidden"
    recorder = RecorderNode(parameter_overrides=[Parameter("bag", value=str(bag))])
    daemon = Node("_rig_daemon_1")
    h = Harness(*nodes, recorder, daemon)
    try:
        assert h.until(lambda: recorder.snapshots.recorded("/visible_node"), 30.0)
        assert h.until(lambda: daemon.count_subscribers(topics.PARAMETER_EVENTS.name) >= 1)
        daemon.declare_parameter("gain", 2.5)
        daemon.set_parameters([Parameter("gain", value=3.0)])
        assert h.until(lambda: recorder.snapshots.left_out >= 2)
        h.until(lambda: False, 2 * SNAPSHOT_PERIOD_S)  # time to ask _rig_cli_1 too, were it not hidden
        summary = recorder.summary()
    finally:
        h.close()
    info = reader.read_info(bag)
    recorded = parameters_in(info)
    assert "/visible_node" in recorded and not [name for name in recorded if "/_" in name], sorted(recorded)
    out = baginfo.text(info)  # what `rig bag info` prints
    assert "/visible_node" in out and "_rig" not in out
    assert summary.endswith(f", left out {recorder.snapshots.left_out} parameter events of hidden nodes")


def test_the_recorders_summary_gives_the_messages_it_wrote_and_the_bag(ros, tmp_path):
    """Not the loop nodes' samples and deadline misses, which a recorder has none of."""
    from rclpy.parameter import Parameter

    from rig_bag.recorder_node import RecorderNode
    from support import Harness

    bag = tmp_path / "summary"
    recorder = RecorderNode(parameter_overrides=[Parameter("bag", value=str(bag)),
                                                 Parameter("topics", value="encoders")])
    h = Harness(recorder)
    try:
        encoders = h.writer(topics.ENCODERS)
        assert h.until(lambda: encoders.subscribers() >= 1)
        for k in range(3):
            encoders.publish(k * 1_000_000, (0.0, 0.0, 0.0))
        assert h.until(lambda: recorder.recorded()["/encoders"] == 3)
        assert recorder.summary() == f"wrote 3 messages to {bag.absolute()} (/encoders 3)"
    finally:
        h.close()


def test_the_recorder_takes_no_message_lost_event(ros, tmp_path):
    """rmw_fastrtps 8.4.3 takes that event and reports a loss under two locks in opposite orders,
    which wedged a recorder that fell behind, and the loop with it (docs/bags.md, "Nothing lost")."""
    from rclpy.event_handler import QoSSubscriptionEventType
    from rclpy.parameter import Parameter

    from rig_bag.recorder_node import RecorderNode

    recorder = RecorderNode(parameter_overrides=[Parameter("bag", value=str(tmp_path / "events"))])
    try:
        readers = list(recorder.subscriptions)
        assert len(readers) >= len(topics.SAMPLES)
        events = {h.event_type for s in readers for h in s.event_handlers}
        assert QoSSubscriptionEventType.RCL_SUBSCRIPTION_MESSAGE_LOST not in events, events
    finally:
        recorder.destroy_node()
