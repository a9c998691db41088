"""What a rig node sends with the interpreter's lock released (rig_common.unlocked) is what rclpy
would send: its parameter events, read by a typed subscriber, and its log lines on /rosout."""
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile

from support import wait_for


def test_a_parameter_event_reaches_a_typed_subscriber_whole(ros):
    from rcl_interfaces.msg import ParameterEvent, ParameterType

    from reference_gen.reference_node import ReferenceNode
    from rig_common.cdr import encode_parameter_event

    node, listener = ReferenceNode(), Node("_listener")
    events, raw = [], []
    listener.create_subscription(ParameterEvent, "/parameter_events", events.append, 10)
    listener.create_subscription(ParameterEvent, "/parameter_events", raw.append, 10, raw=True)
    executor = SingleThreadedExecutor()
    executor.add_node(listener)
    try:
        wait_for(lambda: node._parameter_event_publisher.publisher.get_subscription_count() >= 2,
                 "the listener's two subscriptions")
        assert node.set_parameters([Parameter("amplitude", value=3.0)])[0].successful

        def changed():
            executor.spin_once(timeout_sec=0.01)
            return [e for e in events if e.node == "/reference_node" and e.changed_parameters]
        [event] = wait_for(changed, "the parameter event of the set")
        [parameter] = event.changed_parameters
        assert parameter.name == "amplitude" and parameter.value.type == ParameterType.PARAMETER_DOUBLE
        assert parameter.value.double_value == 3.0 and not event.new_parameters and not event.deleted_parameters
        wait_for(lambda: executor.spin_once(timeout_sec=0.01) or len(raw) >= len(events), "the raw copy")
        assert encode_parameter_event(event) in raw  # the bytes sent are the canonical encoding of what arrived
    finally:
        executor.shutdown()
        listener.destroy_node()
        node.destroy_node()


def test_a_log_line_reaches_rosout_at_its_level_and_a_disabled_level_sends_nothing(ros):
    from rcl_interfaces.msg import Log

    from rig_common import unlocked

    node, listener = Node("_logging"), Node("_rosout_listener")
    lines = []
    listener.create_subscription(Log, "/rosout", lines.append,
                                 QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    executor = SingleThreadedExecutor()
    executor.add_node(listener)
    name = node.get_logger().name
    try:
        wait_for(lambda: node.count_subscribers("/rosout") >= 1, "the /rosout listener")
        unlocked.log(name, "debug", "not enabled: never sent")
        unlocked.log(name, "warning", "the first line")
        unlocked.log(name, "info", "the second line", ("somewhere", "a_file.py", 7))

        def ours():
            executor.spin_once(timeout_sec=0.01)
            return [line for line in lines if line.name == name]
        wait_for(lambda: len(ours()) >= 2, "two lines on /rosout")
        first, second = ours()
        assert (first.level, first.msg) == (Log.WARN, "the first line")
        assert first.function == "test_a_log_line_reaches_rosout_at_its_level_and_a_disabled_level_sends_nothing"
        assert first.file == __file__
        assert (second.level, second.msg, second.function, second.file, second.line) == (
            Log.INFO, "the second line", "somewhere", "a_file.py", 7)
    finally:
        executor.shutdown()
        listener.destroy_node()
        node.destroy_node()
