"""Our JointState and Clock CDR paths against rclpy's own serialization, both ways."""
import math

import pytest
from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterType, ParameterValue
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from rig_common import topics
from rig_common.cdr import JointStateLayout, decode_joint_state, encode_clock, encode_parameter_event, read_clock

LAYOUTS = [(topics.DISKS, "position"), (topics.MOTOR, "effort"), (topics.INTERNALS, "position"),
           (topics.DISKS[2:], "position"), (topics.GROUND_TRUTH, "position"), (("m",), "velocity"), ((), "effort")]


def rclpy_message(names, field, values, stamp_ns):
    msg = JointState()
    msg.name = list(names)
    setattr(msg, field, list(values))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
    return msg


@pytest.mark.parametrize("names, field", LAYOUTS)
@pytest.mark.parametrize("stamp_ns", [0, 1_000_000, 12_345_678_901, 2**31 * 10**9 - 1])
def test_round_trips_with_rclpy(names, field, stamp_ns):
    values = [math.pi * (i + 1) * (-1) ** i for i in range(len(names))]
    layout = JointStateLayout(names, field)
    ours = layout.encode(stamp_ns, values)
    theirs = serialize_message(rclpy_message(names, field, values, stamp_ns))
    back = deserialize_message(ours, JointState)
    assert list(back.name) == list(names) and list(getattr(back, field)) == values
    assert back.header.stamp.sec * 10**9 + back.header.stamp.nanosec == stamp_ns
    assert layout.read(theirs) == (stamp_ns, tuple(values))  # padding bytes of theirs are not ours
    assert layout.read(ours) == (stamp_ns, tuple(values))
    assert decode_joint_state(theirs)[:2] == (stamp_ns, tuple(names))


@pytest.mark.parametrize("stamp_ns", [0, 1_000_000, 12_345_678_901, 2**31 * 10**9 - 1])
def test_clock_round_trips_with_rclpy(stamp_ns):
    theirs = Clock()
    theirs.clock.sec, theirs.clock.nanosec = divmod(stamp_ns, 10**9)
    back = deserialize_message(encode_clock(stamp_ns), Clock)
    assert back.clock.sec * 10**9 + back.clock.nanosec == stamp_ns
    assert read_clock(serialize_message(theirs)) == stamp_ns
    assert read_clock(serialize_message(JointState())) is None


def test_read_refuses_other_names_fields_and_lengths():
    layout = JointStateLayout(topics.DISKS, "position")
    assert layout.read(JointStateLayout(("disk1", "disk2", "disk4"), "position").encode(0, [1, 2, 3])) is None
    assert layout.read(JointStateLayout(topics.DISKS, "effort").encode(0, [1, 2, 3])) is None
    assert layout.read(JointStateLayout(topics.DISKS[:2], "position").encode(0, [1, 2])) is None
    full = rclpy_message(topics.DISKS, "position", [1.0, 2.0, 3.0], 5)
    full.velocity = [0.0, 0.0, 0.0]
    assert layout.read(serialize_message(full)) is None


def test_decoding_the_general_case():
    msg = rclpy_message(("a", "bb", "ccc"), "position", [1.0], 7)
    msg.velocity, msg.header.frame_id = [2.0, 3.0], "base_link"
    decoded = decode_joint_state(serialize_message(msg))
    assert decoded == (7, ("a", "bb", "ccc"), (1.0,), (2.0, 3.0), ())


@pytest.mark.parametrize("raw", [b"", b"\x00\x01\x00\x00", b"\x00\x01\x00\x00" + b"\xff" * 40, b"garbage" * 5])
def test_garbage_is_a_value_error(raw):
    with pytest.raises(ValueError):
        decode_joint_state(raw)
    assert JointStateLayout(topics.MOTOR, "effort").read(raw) is None


def _events() -> list[ParameterEvent]:
    empty = ParameterEvent(node="/n")
    scalars = ParameterEvent(node="/rig2/aofc_node", new_parameters=[
        Parameter(name="gamma_m", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=1.5)),
        Parameter(name="mode", value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="lockstep")),
        Parameter(name="max_steps", value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=-3)),
        Parameter(name="on", value=ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=True))])
    arrays = ParameterEvent(node="/ü", changed_parameters=[Parameter(name="a", value=ParameterValue(
        type=ParameterType.PARAMETER_STRING_ARRAY, string_array_value=["", "qq", "δ"],
        byte_array_value=[b"\x01", b"\xff"],
        bool_array_value=[True, False, True], integer_array_value=[1, 2, 3], double_array_value=[0.5]))],
        deleted_parameters=[Parameter(name="gone")])
    scalars.stamp.sec, scalars.stamp.nanosec = 12, 999_999_999
    return [empty, scalars, arrays]


@pytest.mark.parametrize("event", _events(), ids=("empty", "scalars", "arrays"))
def test_a_parameter_event_is_canonical_cdr(event):
    """rclpy reads our bytes back as the event; rosbags, a strict reader, reads them and writes
    the very same bytes (it refuses rclpy's own serialization of the scalars' event: 320 bytes
    for a message of 288)."""
    ours = encode_parameter_event(event)
    assert deserialize_message(ours, ParameterEvent) == event
    store = get_typestore(Stores.ROS2_JAZZY)
    name = "rcl_interfaces/msg/ParameterEvent"
    assert store.serialize_cdr(store.deserialize_cdr(ours, name), name) == ours
