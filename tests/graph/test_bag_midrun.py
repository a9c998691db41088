"""A parameter changed while the loop runs: the bag records the change between the samples it
came between, every record of it decodes with a strict reader (rosbags), and `rig bag info`
gives the node's value before and after."""
from rclpy.parameter import Parameter

from rig_bag import reader
from rig_bag.parameter_log import parameters_in
from rig_common import handoff, runtime, topics
from support import assert_strictly_readable

STEPS = 600
CHANGE_AT = 200
"""The plant's samples before the change (of STEPS)."""


def test_a_parameter_set_mid_run_is_recorded_in_canonical_cdr(ros, tmp_path):
    from aofc_controller.aofc_node import AofcNode
    from pendulum_sim.actuator_node import ActuatorNode
    from pendulum_sim.pendulum_node import PendulumNode
    from reference_gen.reference_node import ReferenceNode
    from rig_bag.recorder_node import RecorderNode

    bag = tmp_path / "midrun"
    common = [Parameter("mode", value="lockstep"), Parameter("use_sim_time", value=True),
              Parameter("start_readers", value="recorder_node"), Parameter("start_subscribers", value=2)]
    recorder = RecorderNode(parameter_overrides=[Parameter("bag", value=str(bag)),
                                                 Parameter("use_sim_time", value=True)])
    controller = AofcNode(parameter_overrides=common)
    plant = PendulumNode(parameter_overrides=common + [Parameter("max_steps", value=STEPS)])
    nodes = [recorder, ReferenceNode(parameter_overrides=common), controller, ActuatorNode(parameter_overrides=common),
             plant]
    executor = runtime.make_executor()
    for node in nodes:
        executor.add_node(node)
    try:
        assert runtime.spin_until(executor, lambda: plant.steps >= CHANGE_AT, 60.0)
        assert controller.set_parameters([Parameter("gamma_m", value=1.0)])[0].successful
        assert runtime.spin_until(executor, plant.finished, 60.0)
        wanted = {f"/{topics.ENCODERS.name}": STEPS, f"/{topics.COMMAND.name}": STEPS}
        assert runtime.spin_until(executor, lambda: all(recorder.recorded().get(t, 0) >= n
                                                        for t, n in wanted.items()), 30.0)
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
    counts = assert_strictly_readable(bag)
    # one command a sample: the controller also answered each sample the plant resent (unanswered
    # after resend_period_s of wall time: seen once, 601 of 600, beside two CPU hogs) with its stored
    # answer again, which the recorder does not write twice
    sent, command = controller.published()[topics.COMMAND.name], f"/{topics.COMMAND.name}"
    assert counts[command] == STEPS and sent == STEPS + plant.resends == STEPS + recorder.repeats.get(command, 0), \
        (counts, sent, plant.resends, recorder.repeats)
    assert counts[topics.PARAMETER_EVENTS.name] >= 1
    found = parameters_in(reader.read_info(bag))["/aofc_node"]
    assert found.initial["gamma_m"] == 0.5
    assert [(name, value) for _, name, value in found.changes] == [("gamma_m", 1.0)]
    (changed_ns, _, _), = found.changes
    assert found.at(changed_ns - 1)["gamma_m"] == 0.5 and found.at(changed_ns)["gamma_m"] == 1.0


def test_a_message_sent_again_unchanged_is_written_once(ros, tmp_path):
    """A lockstep resend repeats a sample byte for byte (the plant's after resend_period_s of wall
    time, and the answers to it): the bag holds it once, so that its content does not depend on the
    machine's speed (a 2-s run at a quarter of this machine's speed held 2,004 encoder samples)."""
    import rclpy

    from rig_bag.recorder_node import RecorderNode
    from rig_common.messages import JointStateWriter

    bag = tmp_path / "resent"
    recorder = RecorderNode(parameter_overrides=[Parameter("bag", value=str(bag)),
                                                 Parameter("topics", value=topics.ENCODERS.name)])
    node = rclpy.create_node("encoders_resent")
    executor = runtime.make_executor()
    try:
        encoders = JointStateWriter(node, topics.ENCODERS)
        for n in (node, recorder):
            executor.add_node(n)
        assert runtime.spin_until(executor, lambda: encoders.subscribers() == 1, 30.0)
        for k in (1, 1, 1, 2, 2, 3):  # sample 1 sent twice again, sample 2 once again
            encoders.publish(k * 1_000_000, (0.0, 0.0, 0.001 * k))
        assert runtime.spin_until(executor, lambda: sum(recorder.repeats.values()) == 3, 30.0), recorder.repeats
        assert runtime.spin_until(executor, lambda: recorder.recorded() == {"/encoders": 3}, 30.0)
        assert "left out 3 messages sent again unchanged (lockstep resends)" in recorder.summary()
        recorder.close()
    finally:
        executor.shutdown()
        node.destroy_node()
        recorder.destroy_node()
    assert assert_strictly_readable(bag) == {"/encoders": 3}


def test_what_the_readers_still_hold_at_the_stop_is_written(ros, tmp_path, monkeypatch):
    """A message DDS has delivered to the recorder's reader but whose notification the executor has
    not handled when the recorder stops is written then (RecorderNode.drain), not left behind: here
    the recorder's executor never runs, so all 50 samples are such messages (through DDS: a writer in
    the recorder's process would hand them to it at once, rig_common.handoff)."""
    import rclpy

    monkeypatch.setenv(handoff.HANDOFF_ENV, "off")

    from rig_bag.recorder_node import RecorderNode
    from rig_common.messages import JointStateWriter

    bag = tmp_path / "drained"
    recorder = RecorderNode(parameter_overrides=[Parameter("bag", value=str(bag)),
                                                 Parameter("topics", value=topics.ENCODERS.name)])
    node = rclpy.create_node("encoders_alone")
    try:
        encoders = JointStateWriter(node, topics.ENCODERS)
        executor = runtime.make_executor()
        executor.add_node(node)
        assert runtime.spin_until(executor, lambda: encoders.subscribers() == 1, 30.0)
        for k in range(50):
            encoders.publish((k + 1) * 1_000_000, (0.0, 0.0, 0.001 * k))
        publisher = next(p for p in node.publishers if p.topic_name == "/encoders")
        assert publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=10.0))  # in the reader's history
        executor.shutdown()
        assert recorder.recorded() == {"/encoders": 0}
        recorder.close()
        assert recorder.drained == 50 and recorder.recorded() == {"/encoders": 50}
        assert "50 of them still in the readers at the stop" in recorder.summary()
    finally:
        node.destroy_node()
        recorder.destroy_node()
    assert assert_strictly_readable(bag) == {"/encoders": 50}
