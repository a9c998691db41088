"""Nodes say what they do: the loop closing, the summary at the stop, what a waiting node
misses, mixed modes, and a clean stop that is no watchdog fault (rig_common.peers), the nodes in
this process (a node process's lines: tests/system/test_peer_processes.py).

Log lines are read from this process's stderr (capfd); every wait is on an event with a deadline."""
import time

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.parameter import Parameter

from rig_common import messages, topics
from support import diagnostics_listener


def loop_nodes(mode: str, reference_mode: str | None = None, plant_args=(), **plant):
    from aofc_controller.aofc_node import AofcNode
    from pendulum_sim.actuator_node import ActuatorNode
    from pendulum_sim.pendulum_node import PendulumNode
    from reference_gen.reference_node import ReferenceNode

    def mode_of(m):
        return [Parameter("mode", value=m)]
    return (ReferenceNode(parameter_overrides=mode_of(reference_mode or mode)),
            AofcNode(parameter_overrides=mode_of(mode)), ActuatorNode(parameter_overrides=mode_of(mode)),
            PendulumNode(parameter_overrides=mode_of(mode) + [Parameter(k, value=v) for k, v in plant.items()],
                         cli_args=["--ros-args", *plant_args]))


def lines_of(text: str, node: str) -> list[str]:
    return [line for line in text.splitlines() if f"[{node}]" in line]


def test_each_node_says_once_when_its_loop_closes_and_the_plant_sums_up(harness, capfd):
    nodes = loop_nodes("lockstep", max_steps=50)
    plant = nodes[-1]
    h = harness(*nodes)
    assert h.until(lambda: plant.done.done() and all(n.peers.announced for n in nodes), 30.0)
    err = capfd.readouterr().err
    expected = {"reference_node": "loop closed: first reference sent on /reference",
                "aofc_node": "loop closed: first sample on /encoders answered",
                "actuator_node": "loop closed: first command on /motor/command answered",
                "pendulum_node": "loop closed: first applied voltage received on /motor/applied"}
    for node, line in expected.items():
        closed = [x for x in lines_of(err, node) if "loop closed" in x]
        assert len(closed) == 1 and closed[0].startswith("[INFO]") and closed[0].endswith(line), (node, err)
    assert lines_of(err, "pendulum_node")[-1].endswith(
        "finished: samples 50, deadline misses 0, rejected inputs 0 (malformed 0), applied 50"), err
    assert "waiting" not in err and "ERROR" not in err


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_a_topic_remapped_on_the_plant_alone_is_named_and_ends_the_start_up(harness, capfd, mode):
    nodes = loop_nodes(mode, plant_args=["-r", "encoders:=/lab/enc"], startup_timeout_s=3.0)
    controller, plant = nodes[1], nodes[-1]
    h = harness(*nodes)
    seen = diagnostics_listener(h)

    def warned(name: str, text: str) -> bool:
        return any(s.level == DiagnosticStatus.WARN and text in s.message for s in seen.get(name, []))
    assert h.until(lambda: warned("pendulum_node: plant", "waiting for peers: no subscriber on /lab/enc (encoders)")
                   and warned("aofc_node: controller", "waiting for peers: no publisher on /encoders"), 10.0)
    assert h.until(lambda: plant.done.done(), 10.0)
    assert plant.error == "start-up did not complete within 3 s: no subscriber on /lab/enc (encoders)"
    assert plant.exit_code() == 1 and not controller.done.done()
    plant_lines = lines_of(capfd.readouterr().err, "pendulum_node")
    assert any(x.startswith("[WARN]") and x.endswith("waiting for peers: no subscriber on /lab/enc (encoders)")
               for x in plant_lines), plant_lines
    assert plant_lines[-1].startswith("[ERROR]") and plant_lines[-1].endswith(plant.error)


@pytest.mark.realtime
def test_a_node_waits_for_its_named_start_reader_whatever_else_reads(harness):
    """Two bystanders (a live view's bridge, `rig topic echo`) meet start_subscribers before the
    recorder has subscribed: the reference still sends nothing until recorder_node reads."""
    from reference_gen.reference_node import ReferenceNode

    reference = ReferenceNode(parameter_overrides=[Parameter("mode", value="realtime"),
                                                   Parameter("start_subscribers", value=2),
                                                   Parameter("start_readers", value="recorder_node"),
                                                   Parameter("startup_timeout_s", value=0.0)])
    bystander, recorder = Node("bystander"), Node("recorder_node")
    h = harness(reference, bystander)
    got = {"bystanders": [], "recorder": []}
    for node in (h.peer, bystander):
        messages.subscribe(node, topics.REFERENCE, lambda ns, v: got["bystanders"].append(ns), lambda r: None)
    writer = reference._pub
    assert h.until(lambda: writer.subscribers() >= 2)
    ticks = []
    bystander.create_timer(0.001, lambda: ticks.append(1))
    assert h.until(lambda: len(ticks) >= 100)  # a hundred of the reference's periods
    assert got["bystanders"] == [] and reference.health.counts["samples"] == 0
    assert reference.start_readers_missing() == ["recorder_node on /reference"]
    assert reference.outputs_unmatched() == []

    messages.subscribe(recorder, topics.REFERENCE, lambda ns, v: got["recorder"].append(ns), lambda r: None)
    h.executor.add_node(recorder)
    h.nodes.insert(0, recorder)
    assert h.until(lambda: len(got["recorder"]) >= 10)
    assert got["recorder"][0] == min(got["bystanders"])  # none of them missed the first


@pytest.mark.realtime
def test_a_node_says_how_many_of_its_start_subscribers_are_matched(harness):
    from reference_gen.reference_node import ReferenceNode

    reference = ReferenceNode(parameter_overrides=[Parameter("mode", value="realtime"),
                                                   Parameter("start_subscribers", value=3),
                                                   Parameter("startup_timeout_s", value=0.0)])
    bystander = Node("bystander")
    h = harness(reference, bystander)
    for node in (h.peer, bystander):
        messages.subscribe(node, topics.REFERENCE, lambda ns, v: None, lambda r: None)
    assert h.until(lambda: reference._pub.subscribers() >= 2 and reference.count_subscribers("/reference") >= 2)
    assert reference.outputs_unmatched() == ["/reference: 2 of 3 readers matched (start_subscribers)"]
    assert reference.peers.waiting() == "/reference: 2 of 3 readers matched (start_subscribers)"


def test_a_realtime_reference_in_a_lockstep_graph_is_reported(harness, capfd):
    nodes = loop_nodes("lockstep", reference_mode="realtime")
    h = harness(*nodes)
    seen = diagnostics_listener(h)
    text = "mixed modes: /reference carries wall-clock stamps"

    def reported() -> bool:
        statuses = seen.get("aofc_node: controller", [])
        return any(s.level == DiagnosticStatus.ERROR and text in s.message for s in statuses)
    assert h.until(reported, 10.0)
    errors = [x for x in lines_of(capfd.readouterr().err, "aofc_node") if x.startswith("[ERROR]")]
    assert len(errors) == 1 and text in errors[0], errors
    assert errors[0].endswith("so its publisher runs in realtime, this node in lockstep: start every node with "
                              "mode:=lockstep")
    assert nodes[1].counts["steps"] == 0


def test_lockstep_stamps_reaching_a_realtime_controller_are_reported(harness):
    from aofc_controller.aofc_node import AofcNode

    node = AofcNode(parameter_overrides=[Parameter("mode", value="realtime")])
    h = harness(node)
    samples, reference = h.writer(topics.ENCODERS), h.writer(topics.REFERENCE)
    assert h.until(lambda: samples.subscribers() >= 1 and reference.subscribers() >= 1)
    reference.publish(time.time_ns(), [1.0])
    samples.publish(1_000_000, [0.0, 0.0, 0.0])  # sample 1 of a lockstep plant
    assert h.until(lambda: bool(node.peers.mixed))
    assert "/encoders carries simulated stamps (0.001 s), so its publisher runs in lockstep" in node.peers.mixed[
        "encoders"]
    assert node.counts["steps"] == 0


@pytest.mark.realtime
def test_a_clean_stop_upstream_is_no_watchdog_error(harness, capfd):
    nodes = loop_nodes("realtime")
    actuator, plant = nodes[2], nodes[-1]
    h = harness(*nodes)
    logged = []
    h.peer.create_subscription(Log, "/rosout", logged.append, 100)
    assert h.until(lambda: actuator.counts["commands"] > 100, 15.0)
    h.executor.remove_node(plant)
    for _ in range(100):  # run the plant's timer events queued before the removal while it still exists
        h.executor.spin_once(timeout_sec=0)  # (destroyed first, one raised InvalidHandle in CI: rclpy#1147)
    plant.destroy_node()  # the plant stops: the controller's input and then the commands end
    h.nodes.remove(plant)
    assert h.until(lambda: actuator.tripped, 10.0)
    assert h.until(lambda: not actuator.trip_unreported, 10.0)  # judged once a clean stop had time to leave the graph
    # the line comes from the process's side thread (RigNode.log_soon): waited for on /rosout, then read
    assert h.until(lambda: any("watchdog" in m.msg for m in logged), 10.0)
    lines = [x for x in lines_of(capfd.readouterr().err, "actuator_node") if "watchdog" in x]
    assert len(lines) == 1 and lines[0].startswith("[INFO]"), lines
    assert lines[0].endswith("output 0 V: the loop ended upstream (/encoders has no publisher left)")
