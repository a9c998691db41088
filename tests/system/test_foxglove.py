"""The Foxglove bridge (rig_foxglove) seen from a client of our own that speaks foxglove.sdk.v1:
the graph's topics as cdr/ros2msg channels, lossless in lockstep, no ROS subscription while no
client wants a channel, parameters through the protocol, bad clients, and `--live` on a busy port.
(The bridge's parts without a bridge: tests/unit/test_foxglove_parts.py.) Every wait is
support.wait_for's, WAIT_S of wall time for an event (a subscription matched, a frame, a log line)."""
import socket
import struct

import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from aofc_experiments import scenarios
from aofc_rig.graph import bridge as live, run as graph
from rig_bag.definitions import message_definition
from rig_common import cdr, topics
from rig_foxglove.client import SUBPROTOCOL, Client
from rig_foxglove.front import LEGACY
from support import WAIT_S, run_process, wait_for

LOOP_NAMES = {"/" + t.name: t for t in topics.SAMPLES}


@pytest.fixture
def bridge():
    """A bridge process on a free port; ended after the test, pass or fail."""
    with live.bridge(0, echo=None) as running:
        yield running


RUN_S = 5.0
"""[s] of the lockstep runs a bridge watches: the bridge's reader matches the run's writers only as
the run starts (seen: at 1.56 s of a 3-s run here, a full suite beside another)."""
PACE = 1.0
"""Their real-time factor: a run lasts RUN_S of wall time or more on a machine of any speed (unpaced,
~20x real time in one executor at four times this machine's speed, a 10-s run would last 0.5 s)."""


def stamp_ns(payload: bytes) -> int:
    message = deserialize_message(payload, JointState)
    return message.header.stamp.sec * cdr.NS_PER_S + message.header.stamp.nanosec


def received(payloads: list[bytes], published: list[int]) -> str:
    """What a client has of a run's samples (``published``: their stamps [ns]), in a line."""
    at = {ns: i for i, ns in enumerate(published)}
    got = [at.get(stamp_ns(p)) for p in payloads]
    return f"{len(got)} frames of {len(published)} samples" + (f", samples {got[0]}..{got[-1]}" if got else "")


def test_a_lockstep_run_reaches_a_client_whole(ros, bridge):
    """Every sample from the first the client gets to the run's last. Which first depends on wall
    time: the run does not wait for the bridge, whose reader matches the plant's writer only as the
    run starts (RUN_S)."""
    import rclpy

    with Client(bridge.url) as client:
        assert client.ws.subprotocol == SUBPROTOCOL
        assert "parameters" in client.server_info["capabilities"]
        assert set(client.channels) >= {"/" + t.name.lstrip("/") for t in topics.ALL} | {"/rosout"}
        for t in topics.ALL:
            channel = client.channels["/" + t.name.lstrip("/")]
            assert (channel["encoding"], channel["schemaEncoding"], channel["schemaName"]) == \
                ("cdr", "ros2msg", t.type_name)
            assert channel["schema"] == message_definition(t.type_name)
        watcher = rclpy.create_node("watcher")
        try:
            sid = client.subscribe("/encoders")["/encoders"]
            wait_for(lambda: watcher.count_subscribers("/encoders") == 1, "the bridge's subscription to /encoders")
        finally:
            watcher.destroy_node()
        client.start_reading()
        run = graph.run(scenarios.get("proposed"), "lockstep", RUN_S, real_time_factor=PACE)
        published = run.received[topics.ENCODERS.name].tolist()
        frames = client.received.payloads
        wait_for(lambda: frames.get(sid) and stamp_ns(frames[sid][-1]) == published[-1],
                 lambda: f"the run's last sample: {received(frames.get(sid, []), published)}")
    messages = [deserialize_message(p, JointState) for p in frames[sid]]
    assert all(tuple(m.name) == topics.DISKS and len(m.position) == 3 for m in messages)
    got = sorted({stamp_ns(p) for p in frames[sid]})
    after = [ns for ns in published if ns >= got[0]]
    assert got == after, f"{len(after) - len(got)} of {len(after)} samples lost"


def test_in_lockstep_the_viewer_runs_on_simulated_time(ros):
    """A bridge on use_sim_time (as `rig sim --live` starts it in lockstep) offers the time
    capability, sends /clock's time up to the run's end, and logs every sample at its stamp: a
    RUN_S run shows as RUN_S, however fast it ran. From 0 when the bridge's reader matched the
    plant's writer in time; that is a race this test does not win every time (seen: from 0.354 s in a
    full suite), since the bridge learns of the run's writers only as the run starts."""
    import rclpy

    duration = RUN_S
    watcher = rclpy.create_node("watcher")
    with live.bridge(0, {"use_sim_time": "true"}, echo=None) as sim_bridge, Client(sim_bridge.url) as client:
        assert "time" in client.server_info["capabilities"]
        sid = client.subscribe("/encoders")["/encoders"]
        # this process's participant knows the bridge's readers before the run's writers exist (the run
        # waits for its own observers only, not for the bridge)
        try:
            wait_for(lambda: watcher.count_subscribers("/encoders") == 1 and watcher.count_subscribers("/clock") >= 1,
                     "the bridge's subscriptions to /encoders and /clock")
        finally:
            watcher.destroy_node()
        client.start_reading()
        run = graph.run(scenarios.get("proposed"), "lockstep", duration, real_time_factor=PACE)
        last = int(run.received[topics.ENCODERS.name][-1])
        wait_for(lambda: client.received.times and client.received.times[-1] >= last - 10_000_000,
                 "the clock at the run's end")
        wait_for(lambda: client.received.payloads.get(sid) and stamp_ns(client.received.payloads[sid][-1]) == last,
                 "the run's last sample")
    times = client.received.times
    assert times == sorted(times) and 0 <= times[0] < last and times[-1] <= last, times[:3]
    assert last == round((duration - 0.001) * cdr.NS_PER_S)
    stamps = [stamp_ns(p) for p in client.received.payloads[sid]]
    assert client.received.log_times[sid] == stamps  # each sample at its own (simulated) stamp


def test_an_idle_bridge_holds_no_subscription_on_the_loop(ros, bridge):
    import rclpy

    node = rclpy.create_node("loop_publishers")
    try:
        publishers = {name: node.create_publisher(t.msg_type, t.name, t.qos) for name, t in LOOP_NAMES.items()}
        wait_for(lambda: any(i.node_name == "foxglove_node"
                             for i in node.get_subscriptions_info_by_topic(topics.PARAMETER_EVENTS.name)),
                 "the bridge's endpoints")
        assert {name: p.get_subscription_count() for name, p in publishers.items()} == dict.fromkeys(publishers, 0)
        with Client(bridge.url) as client:
            ids = client.subscribe("/encoders", "/motor/applied")
            wait_for(lambda: publishers["/encoders"].get_subscription_count() == 1
                     and publishers["/motor/applied"].get_subscription_count() == 1, "the bridge's subscriptions")
            assert publishers["/reference"].get_subscription_count() == 0
            client.unsubscribe(ids["/encoders"])
            wait_for(lambda: publishers["/encoders"].get_subscription_count() == 0, "the unsubscribe")
        wait_for(lambda: publishers["/motor/applied"].get_subscription_count() == 0, "the end of the client")
    finally:
        node.destroy_node()


@pytest.fixture
def controller(processes):
    """aofc_node as a process, waiting for samples (lockstep, no start-up timeout)."""
    import sys
    from pathlib import Path

    exe = Path(sys.executable).parent / "aofc_node"
    processes.start([str(exe), "--ros-args", "-p", "mode:=lockstep", "-p", "startup_timeout_s:=0.0"])
    yield "/aofc_node"


def test_parameters_through_the_protocol(ros, bridge, controller):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from rig_common.param_client import ParameterClient

    node, executor = rclpy.create_node("reader"), SingleThreadedExecutor()
    executor.add_node(node)
    ros_side = ParameterClient(node, executor, controller, timeout_s=WAIT_S)
    try:
        ros_side.wait()
        with Client(bridge.url, timeout_s=WAIT_S) as client:
            # the bridge's discovery of a node started just now can take up to Fast DDS's 3-s re-announcement,
            # and a node's name can come later than its services (each listing also waits 2 s for this test's
            # reader, whose executor does not spin meanwhile)
            wanted = {"/aofc_node.gamma_m", "/aofc_node.use_nn", "/foxglove_node.max_rate_hz"}

            def listing():
                found = client.get_parameters([])
                return found if wanted <= {p["name"] for p in found} else None
            every = wait_for(listing, "every node's parameters listed")
            client.received.texts.clear()  # the statuses of the tries before
            gain = {p["name"]: p for p in every}["/aofc_node.gamma_m"]
            assert gain["type"] == "float64" and gain["value"] == 0.5

            client.send({"op": "subscribeParameterUpdates", "parameterNames": ["/aofc_node.gamma_m"]})
            assert client.set_parameters({"/aofc_node.gamma_m": 0.75}) == \
                [{"name": "/aofc_node.gamma_m", "type": "float64", "value": 0.75}]
            assert ros_side.values()["gamma_m"] == 0.75
            assert client.set_parameters({"/aofc_node.use_nn": False})[0]["value"] is False
            assert ros_side.values()["use_nn"] is False

            for refused, reason in (({"/aofc_node.gamma_m": -1.0}, "gamma_m"), ({"/aofc_node.dt": 0.002}, "read-only")):
                back = client.set_parameters(refused, request_id="refused")
                name = next(iter(refused))
                assert back == [{"name": name, "type": "float64", "value": ros_side.values()[name.split(".")[1]]}]
                status = client.expect("status")
                assert status["level"] == 1 and name in status["message"] and reason in status["message"]
            assert ros_side.values()["gamma_m"] == 0.75

            ros_side.set({"gamma_m": "0.6"})  # a change made elsewhere reaches a client that watches it
            client.expect("parameterValues", id=None,
                          parameters=[{"name": "/aofc_node.gamma_m", "type": "float64", "value": 0.6}])
    finally:
        executor.remove_node(node)
        node.destroy_node()


@pytest.mark.parametrize("offer, chosen", [((LEGACY,), LEGACY), ((SUBPROTOCOL,), SUBPROTOCOL),
                                           ((LEGACY, SUBPROTOCOL), SUBPROTOCOL)])
def test_either_subprotocol_name_gets_the_channels_the_samples_and_the_parameters(ros, bridge, offer, chosen):
    """Lichtblick, Foxglove Studio 1.x and @foxglove/ws-protocol offer only foxglove.websocket.v1;
    the Foxglove app 2.x and the SDK foxglove.sdk.v1: each gets its own name back and the same
    protocol (rig_foxglove.front)."""
    import rclpy

    from rig_common.messages import JointStateWriter
    from rig_common.runtime import make_executor, spin_until

    node, executor = rclpy.create_node("encoders_at_1khz"), make_executor()
    executor.add_node(node)
    encoders = JointStateWriter(node, topics.ENCODERS)
    try:
        with Client(bridge.url, subprotocols=offer) as client:
            assert client.ws.subprotocol == chosen
            assert set(client.channels) >= {"/" + t.name.lstrip("/") for t in topics.ALL} | {"/rosout"}
            sid = client.subscribe("/encoders")["/encoders"]
            assert spin_until(executor, lambda: encoders.subscribers() == 1, WAIT_S), "the bridge's subscription"
            client.start_reading()
            node.create_timer(0.001, lambda: encoders.count < 1000 and encoders.publish(
                (encoders.count + 1) * 1_000_000, (0.0, 0.0, 1e-3 * encoders.count)))
            assert spin_until(executor, lambda: encoders.count == 1000, WAIT_S)
            frames = client.received.payloads
            wait_for(lambda: len(frames.get(sid, [])) == 1000, "every sample at the client")
            messages = [deserialize_message(p, JointState) for p in frames[sid]]
            assert [stamp_ns(p) for p in frames[sid]] == [(k + 1) * 1_000_000 for k in range(1000)]
            assert all(tuple(m.name) == topics.DISKS for m in messages) and messages[-1].position[2] == 0.999
            client.close()  # its reader thread off the connection before the parameter call
            with Client(bridge.url, subprotocols=offer, timeout_s=WAIT_S) as again:
                assert again.set_parameters({"/foxglove_node.max_rate_hz": 5000.0}) == \
                    [{"name": "/foxglove_node.max_rate_hz", "type": "float64", "value": 5000.0}]
        assert wait_for(lambda: [line for line in bridge.lines if f"({chosen}) as" in line], "the front's line")
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()


def decoder(channel: dict):
    """A decoder of the channel's messages built from its schema alone, by rosbags (a CDR decoder
    this project did not write): what the Foxglove app does with a ros2msg schema."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(channel["schema"], channel["schemaName"]))
    return lambda payload: store.deserialize_cdr(payload, channel["schemaName"])


def offered(url: str) -> set[str]:
    """The channels a client connecting now is offered."""
    with Client(url) as client:
        return set(client.channels)


def test_topics_narrows_the_offer_to_rig_topics_and_others_by_name(ros):
    import rclpy
    from std_msgs.msg import String

    node = rclpy.create_node("two_outside_publishers")
    try:
        node.create_publisher(String, "/wanted", 10)
        node.create_publisher(String, "/unwanted", 10)
        with live.bridge(0, {"topics": "encoders,/wanted"}, echo=None) as narrow:
            with Client(narrow.url, timeout_s=WAIT_S) as client:
                client.wait_channel("/wanted")
                assert set(client.channels) == {"/encoders", "/wanted"}
    finally:
        node.destroy_node()


def test_rosout_and_a_topic_from_outside_the_rig_are_channels_that_decode(ros, bridge):
    """foxglove_bridge offers every topic of the graph: so does ours, once it discovers a publisher
    (rig_foxglove.foxglove_node.DISCOVER_PERIOD_S), with the definition of the installed type; and
    it closes the channel when the last publisher has gone."""
    import rclpy
    from geometry_msgs.msg import Twist, Vector3

    node = rclpy.create_node("teleop_outside_the_rig")
    try:
        with Client(bridge.url, timeout_s=WAIT_S) as client:
            rosout = client.channels["/rosout"]  # the bridge's own log: a channel from its start
            assert (rosout["encoding"], rosout["schemaName"]) == ("cdr", "rcl_interfaces/msg/Log")
            publisher = node.create_publisher(Twist, "/teleop/cmd_vel", 10)
            teleop = client.wait_channel("/teleop/cmd_vel")
            assert (teleop["encoding"], teleop["schemaEncoding"], teleop["schemaName"]) == \
                ("cdr", "ros2msg", "geometry_msgs/msg/Twist")
            assert teleop["schema"] == message_definition("geometry_msgs/msg/Twist")
            ids = client.subscribe("/teleop/cmd_vel", "/rosout")
            wait_for(lambda: publisher.get_subscription_count() == 1, "the bridge's subscription to /teleop/cmd_vel")
            wait_for(lambda: "foxglove_node" in {i.node_name for i in node.get_subscriptions_info_by_topic("/rosout")},
                     "the bridge's subscription to /rosout")
            client.start_reading()
            for k in range(5):
                publisher.publish(Twist(linear=Vector3(x=float(k))))
            node.get_logger().info("a line from outside the rig")
            frames = client.received.payloads
            twists, logs = decoder(teleop), decoder(rosout)
            wait_for(lambda: len(frames.get(ids["/teleop/cmd_vel"], [])) == 5, "the five twists")
            wait_for(lambda: any(logs(p).msg == "a line from outside the rig" for p in frames.get(ids["/rosout"], [])),
                     "the log line")
            assert [twists(p).linear.x for p in frames[ids["/teleop/cmd_vel"]]] == [0.0, 1.0, 2.0, 3.0, 4.0]
            line = next(logs(p) for p in frames[ids["/rosout"]] if logs(p).msg == "a line from outside the rig")
            assert line.name == "teleop_outside_the_rig" and line.level == 20  # INFO
        node.destroy_publisher(publisher)
        wait_for(lambda: "/teleop/cmd_vel" not in offered(bridge.url), "the channel's end with its last publisher")
    finally:
        node.destroy_node()


def test_every_client_gets_the_last_rosout_lines_once_whenever_it_subscribes(ros, bridge):
    """/rosout (transient local) as a late-joining reader of it gets it: a client that subscribes
    after the lines were written gets them, and so does a third while the second still reads; none
    gets a line twice (each replay goes to the new client alone: its sink, rig_foxglove.foxglove_node).
    On 1dcdaf9 only the first subscriber got them (the viewer tier's Log-panel test showed it)."""
    import rclpy

    node = rclpy.create_node("early_talker")
    try:
        node.get_logger().info("an early line")
        lines = ["an early line", *(f"line {k}" for k in range(3))]
        for line in lines[1:]:
            node.get_logger().info(line)
        with Client(bridge.url, timeout_s=WAIT_S) as first:
            first.subscribe("/rosout")
            wait_for(lambda: "early_talker" in {i.node_name for i in node.get_publishers_info_by_topic("/rosout")}
                     and any(i.node_name == "foxglove_node" for i in node.get_subscriptions_info_by_topic("/rosout")),
                     "the bridge reading /rosout")
            first.start_reading()
            logs = decoder(first.channels["/rosout"])

            def mine(client: Client) -> list[str]:
                return [m for p in next(iter(client.received.payloads.values()), [])
                        if (m := logs(p).msg) in lines]

            wait_for(lambda: mine(first) == lines, lambda: f"the first client's lines: {mine(first)}")
            with Client(bridge.url, timeout_s=WAIT_S) as second, Client(bridge.url, timeout_s=WAIT_S) as third:
                second.subscribe("/rosout")
                second.start_reading()
                wait_for(lambda: mine(second) == lines, lambda: f"the second client's lines: {mine(second)}")
                third.subscribe("/rosout")
                third.start_reading()
                wait_for(lambda: mine(third) == lines, lambda: f"the third client's lines: {mine(third)}")
                node.get_logger().info("a late line")
                lines.append("a late line")
                for client in (first, second, third):
                    wait_for(lambda c=client: mine(c) == lines, lambda c=client: f"every line once: {mine(c)}")
    finally:
        node.destroy_node()


def test_bad_clients_get_a_line_each_and_the_others_are_served(ros, bridge):
    import rclpy

    from rig_common.messages import JointStateWriter

    node = rclpy.create_node("encoders_publisher")
    encoders = JointStateWriter(node, topics.ENCODERS)
    stamp = iter(range(1, 10**9))

    def served(client: Client, sid: int) -> None:
        """The good client still receives what is published now."""
        before = len(client.received.payloads.get(sid, []))
        for _ in range(20):
            encoders.publish(next(stamp) * 1_000_000, (0.0, 0.0, 0.0))
        wait_for(lambda: len(client.received.payloads.get(sid, [])) >= before + 20, "the good client's samples")

    def logged(text: str) -> list[str]:
        return wait_for(lambda: [line for line in bridge.lines if text in line], f"a log line with {text!r}")

    try:
        with Client(bridge.url) as good:
            sid = good.subscribe("/encoders")["/encoders"]
            wait_for(lambda: encoders.subscribers() == 1, "the bridge's subscription")
            good.start_reading()
            served(good, sid)
            with Client(bridge.url) as bad:
                for _ in range(20):
                    bad.send("{not json")
                bad.send({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 9999}]})
                for i in range(500):
                    bad.subscribe("/reference")
                    bad.unsubscribe(i + 1)
                assert len(logged("Invalid message")) == 1
                assert len(logged("unknown channel")) == 1
                assert len(logged("subscribe storm")) == 1
                served(good, sid)
            leaving = Client(bridge.url)
            leaving.subscribe("/encoders")
            for _ in range(200):
                encoders.publish(next(stamp) * 1_000_000, (0.0, 0.0, 0.0))
            # the SDK's server sees the front's side of the connection; the front's line says which
            front = logged("client %s:%d (" % leaving.ws.socket.getsockname())[0]
            address = front.rsplit(" as ", 1)[1]
            leaving.ws.socket.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            leaving.ws.socket.close()  # mid-stream, without a close frame: a TCP reset
            # its lost connection, a line of its own, on a read or a write (the SDK's "Unregistered client"
            # lines are one kind, held back for a second after the bad client's: rig_foxglove.sdk_log)
            wait_for(lambda: [line for line in bridge.lines if "Error" in line and f"client {address}:" in line],
                     "the leaving client's lost connection")
            assert len([line for line in bridge.lines if address in line and "ERROR" in line]) <= 1, bridge.lines
            served(good, sid)
        assert bridge.process.poll() is None
        assert not [line for line in bridge.lines if "Traceback" in line]
    finally:
        node.destroy_node()


def test_ctrl_c_stops_the_bridge_with_every_line_on_the_console(ros):
    """The SDK's lines (and the front's) go to the console only, `foxglove_node.sdk`: they come from
    the SDK's threads at any moment, also while Ctrl-C shuts the context down, and through /rosout
    they then failed ("Failed to publish log message to rosout: publisher's context is invalid").
    A client leaves as Ctrl-C comes, five times: the moment that made them fail."""
    for _ in range(5):
        with live.bridge(0, echo=None) as running, Client(running.url):
            pass
        wait_for(lambda: any("Shutdown complete" in line for line in running.lines), "the SDK's last line")
        assert running.process.returncode == 0
        assert not [line for line in running.lines if "rosout" in line or "Traceback" in line], running.lines


def test_live_on_a_port_in_use_is_one_line_and_exit_2(rig_exe):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        out = run_process([rig_exe, "sim", "--duration", "0.1", "--live", str(port)], 60)
    assert out.returncode == 2, out.stderr
    errors = [line for line in out.stderr.splitlines() if "error" in line]
    assert len(errors) == 1 and f"port {port}" in errors[0] and "in use" in errors[0], out.stderr
    assert "Traceback" not in out.stderr


def test_bag_play_live_serves_the_bag_and_ends_with_it(rig_exe, tmp_path):
    bag = tmp_path / "run"
    graph.run(scenarios.get("proposed"), "lockstep", 0.5, record=bag)
    out = run_process([rig_exe, "bag", "play", str(bag), "--rate", "5", "--live", "0"], 120)
    assert out.returncode == 0, out.stderr
    assert "live: Foxglove -> Open connection -> Foxglove WebSocket -> ws://127.0.0.1:" in out.stderr
    assert "rig_live.json" in out.stderr and "published" in out.stdout
