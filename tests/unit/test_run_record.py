"""A realtime process run's record read back from its recorder's bag (aofc_rig.graph.record):
streamed, it gives the same trajectory, counts, repeats, stamps and completeness verdict as the
bag read whole into the probe's records (record.from_bag), on bags written here message by message
with what a live run leaves in them (unanswered samples, a repeat, a foreign message, a loss, a
topic out of stamp order). The recorded graph runs: tests/system/test_graph_processes.py."""
import numpy as np
import pytest

from aofc_experiments import scenarios
from aofc_experiments.trajectory import BLOCK_ROWS, COLUMNS, Row, Trajectory
from aofc_rig.graph import record
from rig_bag.bag import BagWriter, TopicInfo
from rig_common import messages, topics
from rig_common.health import LoopRecord

START_NS = 2 * messages.WALL_CLOCK_NS  # realtime: wall-clock stamps
MS = 1_000_000
SCENARIO = scenarios.get("proposed")


def realtime_bag(path, samples: int, out_of_order: bool = False):
    """The six loop topics of ``samples`` samples, every third one unanswered (only the plant's two
    topics), sample 5's encoders twice, a JointState of another layout on /encoders at sample 7,
    the command of sample 9 lost; with ``out_of_order``, /motor/command's answers to samples 3 and 4
    in the reverse order, written after sample 6's. Returns (the bag, the plant's LoopRecord)."""
    loop = topics.SAMPLES
    writer = BagWriter(path, [TopicInfo.of("/" + t.name, t.type_name, t.qos) for t in loop])
    layouts = {t.name: messages.layout(t) for t in loop}
    plant = (topics.ENCODERS.name, topics.GROUND_TRUTH_TOPIC.name)
    held_back = []

    def write(name: str, stamp: int, value: float, log: int) -> None:
        topic = next(t for t in loop if t.name == name)
        writer.write("/" + name, layouts[name].encode(stamp, (value,) * len(topic.names)), log, stamp)

    latency = []
    for k in range(samples):
        ns = START_NS + k * MS
        write(topics.REFERENCE.name, ns, 0.1 * k, ns)
        for name in plant:
            write(name, ns, 0.01 * k, ns + 1)
        if k == 5:
            write(topics.ENCODERS.name, ns, 0.5, ns + 2)
        if k == 7:
            writer.write("/" + topics.ENCODERS.name, layouts[topics.REFERENCE.name].encode(ns, (1.0,)), ns + 2, ns)
        answered = k % 3 != 2
        latency.append(300 if answered else -1)
        if answered:
            for name in (topics.INTERNALS_TOPIC.name, topics.COMMAND.name, topics.APPLIED.name):
                if name == topics.COMMAND.name and (k == 9 or (out_of_order and k in (3, 4))):
                    held_back += [ns] if k != 9 else []
                    continue
                write(name, ns, 0.2 * k, ns + 3)
        if out_of_order and k == 6:
            for stamp in reversed(held_back):
                write(topics.COMMAND.name, stamp, 0.2, ns + 4)
    return writer.close(), LoopRecord(START_NS + MS * np.arange(samples), np.array(latency))


def whole(path) -> record.Record:
    return record.Record.of(record.from_bag(path), SCENARIO, lockstep=False)


def assert_same(streamed: record.Record, held: record.Record) -> None:
    assert streamed.counts == held.counts
    assert streamed.repeated == held.repeated
    assert streamed.received.keys() == held.received.keys()
    for name, stamps in held.received.items():
        assert np.array_equal(streamed.received[name], stamps), name
    for name in COLUMNS:
        assert np.array_equal(streamed.trajectory[name], held.trajectory[name]), name


def test_a_bag_read_back_streamed_is_the_record_read_whole(tmp_path):
    path, loop = realtime_bag(tmp_path / "bag", 40)
    streamed = record.read_back(path, SCENARIO, lockstep=False)
    assert_same(streamed, whole(path))
    encoders = topics.ENCODERS.name
    assert streamed.counts[encoders] == 42 and streamed.repeated == {encoders: [START_NS + 5 * MS]}
    assert len(streamed.trajectory) == 40 - 13 - 1  # the unanswered samples and the one without its command
    assert record.missing(streamed.received, loop) == {topics.COMMAND.name: 1}
    assert record.missing(streamed.received, loop) == record.missing(whole(path).received, loop)
    counted = record.read_back(path, SCENARIO, lockstep=False, with_trajectory=False)  # the soak's
    assert len(counted.trajectory) == 0
    assert_same(counted, record.Record(counted.trajectory, streamed.counts, streamed.repeated, streamed.received))


def test_a_bag_with_a_topic_out_of_stamp_order_is_read_whole(tmp_path):
    """Streaming would give stamps 3 and 4 twice; the record falls back on the whole bag."""
    path, loop = realtime_bag(tmp_path / "bag", 40, out_of_order=True)
    with pytest.raises(record.OutOfOrder):
        list(record.Streamed(path).groups())
    streamed = record.read_back(path, SCENARIO, lockstep=False)
    assert_same(streamed, whole(path))
    assert record.missing(streamed.received, loop) == {topics.COMMAND.name: 1}


def test_a_trajectory_taken_in_blocks_is_the_one_taken_whole():
    rows = [Row(*(float(k * len(COLUMNS) + i) for i in range(len(COLUMNS)))) for k in range(2 * BLOCK_ROWS + 7)]
    table = np.array(rows, dtype=float)
    streamed = Trajectory.from_rows(SCENARIO, iter(rows))
    assert len(streamed) == len(rows)
    for i, name in enumerate(COLUMNS):
        assert np.array_equal(streamed[name], table[:, i]), name
    assert len(Trajectory.from_rows(SCENARIO, [])) == 0
