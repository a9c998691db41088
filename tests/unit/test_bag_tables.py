"""`rig bag export`'s tables of a small bag written here: a topic's columns are those of all its
messages, not of its first (a recorded run's tables: tests/graph/test_bag_export.py)."""
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from pyarrow import csv, parquet
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message

from aofc_rig.export import export_tables
from rig_bag import reader, tables
from rig_bag.bag import BagWriter, TopicInfo
from rig_bag.tables import RECEIVE_TIME, STAMP

READ = {"csv": lambda path: csv.read_csv(path, convert_options=csv.ConvertOptions(strings_can_be_null=True)),
        "parquet": parquet.read_table}


def diagnostics_bag(path):
    """/diagnostics: a first message with no status (as a node publishes before it has one), then one."""
    topic = TopicInfo.of("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", QoSProfile(depth=10))
    writer = BagWriter(path, [topic])
    status = DiagnosticStatus(level=b"\x01", name="aofc_node: controller", message="late",
                              values=[KeyValue(key="samples", value="1000")])
    for k, array in enumerate([DiagnosticArray(), DiagnosticArray(status=[status])]):
        array.header.stamp.sec = k
        writer.write("/diagnostics", serialize_message(array), k * 10**9, k * 10**9)
    return writer.close()


@pytest.mark.parametrize("spill_rows", [1, tables.SPILL_ROWS])
@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_a_topic_has_the_columns_of_its_later_messages(tmp_path, fmt, spill_rows, monkeypatch):
    """Also when its rows went to the temporary file one at a time: the first, with none of the
    later columns, written in a batch of its own."""
    monkeypatch.setattr(tables, "SPILL_ROWS", spill_rows)
    info = reader.read_info(diagnostics_bag(tmp_path / "bag"))
    written = export_tables(info, tmp_path / "out", ["/diagnostics"], fmt)
    assert written == {"/diagnostics": (tmp_path / "out" / f"diagnostics.{fmt}", 2)}
    table = READ[fmt](written["/diagnostics"][0]).to_pydict()
    assert table[RECEIVE_TIME] == [0, 10**9] and table[STAMP] == [0, 10**9]
    assert table["status[0].name"] == [None, "aofc_node: controller"]
    assert table["status[0].level"] == [None, 1]
    assert table["status[0].values[0].key"] == [None, "samples"]
    assert table["status[0].values[0].value"] == [None, 1000 if fmt == "csv" else "1000"]  # CSV has no types


def test_a_pass_over_a_bag_reports_its_progress_in_messages(tmp_path, monkeypatch):
    """`rig bag info` and `rig bag export` on a big bag: every PROGRESS_EVERY messages of each
    pass, and at its end, counted in messages, not wall time."""
    monkeypatch.setattr(reader, "PROGRESS_EVERY", 1)
    seen = []
    with reader.reporting(lambda done, total: seen.append((done, total))):
        info = reader.read_info(diagnostics_bag(tmp_path / "bag"))  # its check reads every message
        export_tables(info, tmp_path / "out", ["/diagnostics"], "csv")
    assert seen[:3] == [(1, 2), (2, 2), (2, 2)] and seen[-1] == (2, 2) and len(seen) >= 6
    seen.clear()
    reader.read_info(tmp_path / "bag")  # outside the block: nothing reported
    assert seen == []


def test_bag_play_s_clock_ticks_at_its_rate_with_the_playback_s_time():
    """`rig bag play --clock [HZ]` (40 Hz by default, as `ros2 bag play --clock`): tick k at k/HZ
    of wall time carries the first log time plus k·rate/HZ, never past the message waited for;
    a tick found late is published once, those it overtook skipped."""
    from aofc_rig.cli.arguments import CLOCK_HZ, parser
    from rig_bag.player import Ticks
    from rig_common.cdr import read_clock

    assert parser().parse_args(["bag", "play", "b", "--clock"]).clock == CLOCK_HZ == 40.0
    assert parser().parse_args(["bag", "play", "b", "--clock", "100"]).clock == 100.0
    assert parser().parse_args(["bag", "play", "b"]).clock == 0.0
    published = []

    class Publisher:
        def publish(self, raw):
            published.append(read_clock(raw))

    ticks = Ticks(Publisher(), 40.0, 4.0, start_wall=100.0, first_ns=5 * 10**9)
    for now in (100.0, 100.01, 100.025, 100.05):  # the wall clock as the playback loop sees it
        ticks.publish_due(now, upcoming_ns=9 * 10**9)
    assert published == [5 * 10**9, 5 * 10**9 + 10**8, 5 * 10**9 + 2 * 10**8]  # 0.1 s of the bag a tick
    ticks.publish_due(100.2, upcoming_ns=55 * 10**8)  # tick 8, late: 3-7 overtaken; held at the next message
    assert published[3:] == [55 * 10**8] and ticks.next_at() == pytest.approx(100.0 + 9 / 40.0)
    ticks.publish_due(100.23, upcoming_ns=55 * 10**8)  # still held there: time stands still, no repeat
    ticks.end(55 * 10**8)  # the pass ends on that message: nothing new to say
    assert published[3:] == [55 * 10**8]
    ticks.end(56 * 10**8)
    assert published[3:] == [55 * 10**8, 56 * 10**8]


def test_a_restart_is_told_by_the_status_naming_another_process_even_when_its_count_is_higher(tmp_path):
    """Under load the old process's last status heard may count fewer samples than the new one's
    first: the process named in the status tells the restart (a count drop alone missed it)."""
    from rig_bag import restarts
    from rig_common.diagnostics import PROCESS_KEY

    writer = BagWriter(tmp_path / "bag", [
        TopicInfo.of("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", QoSProfile(depth=10))])
    heard = [("controller", "pid 7 started 1.000", 800), ("controller", "pid 9 started 5.000", 900),
             ("controller", "pid 9 started 5.000", 1900), ("plant", "pid 8 started 1.000", 500),
             ("plant", "pid 8 started 1.000", 1500)]
    for second, (node, process, samples) in enumerate(heard):
        status = DiagnosticStatus(name=f"{node}_node: {node}", values=[
            KeyValue(key="samples", value=str(samples)), KeyValue(key=PROCESS_KEY, value=process)])
        t = second * 10**9
        writer.write("/diagnostics", serialize_message(DiagnosticArray(status=[status])), t, t)
    assert restarts.restarts(reader.read_info(writer.close())) == {"controller_node": [1.0]}


def test_a_node_that_restarted_during_the_bag_is_named_by_info_and_replay(tmp_path):
    """A node whose status counts fewer samples than its previous one is a new process of it (a
    controller killed and started again): `rig bag info` and `rig bag replay-controller` say so;
    and a node declaring again a parameter it had declared is one too, whose parameters in force
    after it are those it declared then."""
    from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterEvent, ParameterType, ParameterValue

    from aofc_rig import replay
    from rig_bag import baginfo
    from rig_bag.parameter_log import parameters_in

    def value(x: float) -> ParameterValue:
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=x)

    events = [(0, "new", "gamma_m", 0.5), (1_000_000, "new", "gamma_n", 0.5), (10**9, "changed", "gamma_m", 1.0),
              (2 * 10**9, "new", "gamma_m", 0.5), (2 * 10**9 + 1_000_000, "new", "gamma_n", 0.5),
              (3 * 10**9, "changed", "gamma_m", 0.7)]
    writer = BagWriter(tmp_path / "bag", [
        TopicInfo.of("/parameter_events", "rcl_interfaces/msg/ParameterEvent", QoSProfile(depth=1000)),
        TopicInfo.of("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", QoSProfile(depth=10))])
    for t, kind, name, x in events:
        event = ParameterEvent(node="/aofc_node", **{f"{kind}_parameters": [ParameterMsg(name=name, value=value(x))]})
        writer.write("/parameter_events", serialize_message(event), t, t)
    for second, samples in enumerate([1000, 2000, 500, 1500]):  # the process started again at 2 s
        status = DiagnosticStatus(name="aofc_node: controller", values=[KeyValue(key="samples", value=str(samples))])
        t = second * 10**9 + 10**8
        writer.write("/diagnostics", serialize_message(DiagnosticArray(status=[status])), t, t)
    info = reader.read_info(writer.close())
    record = parameters_in(info)["/aofc_node"]
    assert [t for t, _ in record.restarts] == [2 * 10**9] and record.restarts[0][1] == {"gamma_m": 0.5, "gamma_n": 0.5}
    assert [record.at(t)["gamma_m"] for t in (5 * 10**8, 15 * 10**8, 25 * 10**8, 35 * 10**8)] == [0.5, 1.0, 0.5, 0.7]
    assert "restarted during the bag: aofc_node at t = 2.100 s" in baginfo.text(info)
    assert baginfo.as_dict(info)["restarts"] == {"aofc_node": [2.1]}
    chosen = replay.replay_params(info, None)
    assert chosen.restarts_t_s == (2.1,)
    said = replay.text({"starts_at_initial_state": True, "skipped": 0, "unpaired": 0, "params_source": "bag",
                        "later_parameter_changes": 0, "controller_restarts_t_s": [2.1], "identical": False,
                        "differing": 5, "compared": 10, "max_abs_du": 0.1, "rms_du": 0.05,
                        "first_difference_after_start_s": 2.0})
    assert "the controller restarted during the bag (t = 2.100 s of it)" in said
