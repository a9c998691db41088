"""The Foxglove bridge's parts without a bridge (rig_foxglove): the front's subprotocol header,
a channel's rate limit, the SDK's log lines, parameter names and values, the layout and the
live figure. The bridge process and its clients: tests/system/test_foxglove.py."""
import numpy as np
import pytest

from rig_common import topics
from rig_foxglove.front import LEGACY


def test_the_front_reads_and_rewrites_the_subprotocol_header_alone():
    from rig_foxglove.front import SDK, offered, with_subprotocol

    head = (b"GET / HTTP/1.1\r\nHost: x\r\nsec-websocket-protocol: a, foxglove.websocket.v1\r\n"
            b"Sec-WebSocket-Key: k==\r\nSec-WebSocket-Protocol: b")
    assert offered(head) == ["a", LEGACY, "b"]
    rewritten = with_subprotocol(head, SDK)
    assert offered(rewritten) == [SDK]
    assert rewritten == (b"GET / HTTP/1.1\r\nHost: x\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n"
                         b"Sec-WebSocket-Key: k==")
    assert offered(b"GET / HTTP/1.1\r\nHost: x") == []


def test_max_rate_hz_forwards_that_many_a_second_whatever_the_jitter():
    from rig_foxglove.channels import Relay, channel

    now = [0]
    encoders = topics.ENCODERS
    relay = Relay(channel("/rate_test", encoders.type_name), encoders.name, encoders.msg_type, encoders.qos, 50.0,
                  clock=lambda: now[0])
    arrivals = [round(1e9 + k * 1e6 + (k % 3) * 2e5) for k in range(10_000)]  # 1 kHz, 0.4 ms of jitter, 10 s
    for t in arrivals:
        now[0] = t
        relay.forward(b"\0" * 8)
    assert relay.forwarded == 500 and relay.skipped == 9_500
    now[0] += 5 * 10**9  # after a pause the next message goes at once
    relay.forward(b"\0" * 8)
    assert relay.forwarded == 501
    relay.set_rate(0.0)
    for _ in range(10):
        relay.forward(b"\0" * 8)
    assert relay.forwarded == 511


def test_a_relay_that_keeps_a_history_forwards_every_message_and_keeps_the_last():
    """/rosout's relay (transient local): every line, whatever max_rate_hz, and the last
    DISCOVERED_DEPTH of them with their log times, for a client that subscribes later."""
    from rig_foxglove.channels import DISCOVERED_DEPTH, Relay, channel

    now = [0]
    relay = Relay(channel("/history_test", "rcl_interfaces/msg/Log"), "/history_test", object, topics.ENCODERS.qos,
                  50.0, clock=lambda: now[0], decimate=False, history=DISCOVERED_DEPTH)
    for k in range(DISCOVERED_DEPTH + 5):  # a burst: 1,005 lines within 1 us
        now[0] = k
        relay.forward(bytes([k % 256]))
    assert relay.forwarded == DISCOVERED_DEPTH + 5 and relay.skipped == 0
    assert [t for _, t in relay.history] == list(range(5, DISCOVERED_DEPTH + 5))
    relay.set_rate(1.0)
    relay.forward(b"x")
    assert relay.skipped == 0


def test_a_discovered_topic_is_read_as_all_its_publishers_offer():
    from rclpy.qos import DurabilityPolicy as D, QoSProfile, ReliabilityPolicy as R
    from rclpy.topic_endpoint_info import TopicEndpointInfo

    from rig_bag.definitions import UnknownType
    from rig_foxglove.channels import DISCOVERED_DEPTH, Relay, reader_qos

    def publisher(reliability, durability) -> TopicEndpointInfo:
        return TopicEndpointInfo(qos_profile=QoSProfile(depth=10, reliability=reliability, durability=durability))

    rosout = reader_qos([publisher(R.RELIABLE, D.TRANSIENT_LOCAL)] * 3)  # as rcl publishes /rosout
    assert (rosout.reliability, rosout.durability, rosout.depth) == (R.RELIABLE, D.TRANSIENT_LOCAL, DISCOVERED_DEPTH)
    mixed = reader_qos([publisher(R.RELIABLE, D.TRANSIENT_LOCAL), publisher(R.BEST_EFFORT, D.VOLATILE)])
    assert (mixed.reliability, mixed.durability) == (R.BEST_EFFORT, D.VOLATILE)  # matches both
    with pytest.raises(UnknownType, match="nosuch_msgs/msg/Thing"):
        Relay.discovered("/thing", "nosuch_msgs/msg/Thing", [])


def test_sdk_lines_are_throttled_per_kind():
    import logging

    from rig_foxglove.sdk_log import ThrottledForward

    class Lines:
        def __init__(self):
            self.lines = []

        def info(self, text):
            self.lines.append(("info", text))

        warning = error = info

    now, out = [0.0], Lines()
    handler = ThrottledForward(out, clock=lambda: now[0])

    def emit(message, level=logging.ERROR):
        handler.emit(logging.LogRecord("foxglove.websocket", level, __file__, 1, message, None, None))
    for port in range(40000, 40020):
        emit(f"Invalid message from 127.0.0.1:{port}: expected value at line 1 column {port % 7}")
    emit("Client 127.0.0.1:40001 attempted to subscribe to unknown channel: 99")
    emit("Error sending message to client 127.0.0.1:40002: IO error: Broken pipe (os error 32)")
    emit("Error receiving from client 127.0.0.1:40002: WebSocket protocol error: Connection reset")
    emit("Error receiving from client 127.0.0.1:40003: WebSocket protocol error: Connection reset")
    assert [text for _, text in out.lines] == [
        "foxglove: Invalid message from 127.0.0.1:40000: expected value at line 1 column 2",
        "foxglove: Client 127.0.0.1:40001 attempted to subscribe to unknown channel: 99",
        "foxglove: Error sending message to client 127.0.0.1:40002: IO error: Broken pipe (os error 32)",
        "foxglove: Error receiving from client 127.0.0.1:40003: WebSocket protocol error: Connection reset"]
    now[0] = 1.5
    emit("Invalid message from 127.0.0.1:40100: expected value at line 1 column 1")
    assert out.lines[-1][1].endswith("(and 19 more like it)")


def test_parameter_names_and_values_as_the_protocol_has_them():
    from rcl_interfaces.msg import ParameterType, ParameterValue

    from rig_foxglove.parameters import split, to_foxglove

    assert split("/aofc_node.diagnostics.stale_ms") == ("/aofc_node", "diagnostics.stale_ms")
    assert split("/rig2/aofc_node.use_nn") == ("/rig2/aofc_node", "use_nn")
    for bad in ("aofc_node.use_nn", "/aofc_node", "/aofc_node."):
        with pytest.raises(ValueError, match="<node>.<parameter>"):
            split(bad)
    one = to_foxglove("/n", "gain", ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=1.0))
    assert (one.name, one.get_value(), str(one.type)) == ("/n.gain", 1.0, "ParameterType.Float64")
    flag = to_foxglove("/n", "use_nn", ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=True))
    assert (flag.get_value(), flag.type) == (True, None)
    assert to_foxglove("/n", "unset", ParameterValue(type=ParameterType.PARAMETER_NOT_SET)) is None


def test_the_layout_plots_entries_the_bridge_offers():
    import json

    from rig_foxglove import layout

    text = layout.LAYOUT_FILE.read_text()
    assert text == layout.text(), "stale: run `rig config`"
    panels = layout.panels(json.loads(text))
    assert [panel.partition("!")[0] for panel, _ in panels] == \
        ["Plot", "Plot", "Plot", "Plot", "DiagnosticSummary", "RosOut", "Parameters"]
    assert dict(panels)["RosOut!6"]["topicToRender"] == "/rosout"
    plotted = [s["value"] for p in layout.plots(json.loads(text)) for s in p["paths"]]
    named = {(t.name, t.names[i]) for t, i in map(layout.entry, plotted)}
    assert named == {("reference", "disk3"), ("encoders", "disk3"), ("controller/internals", "y_m"),
                     ("motor/command", "motor"), ("motor/applied", "motor"), ("controller/internals", "u_lc"),
                     ("controller/internals", "u_dc"), ("controller/internals", "u_nn"),
                     ("controller/internals", "e_1"), ("controller/internals", "e_hat1")}
    for bad in ("/encoders.position[3]", "/encoders.effort[0]", "/odom.position[0]", "/encoders.position[x]"):
        with pytest.raises(ValueError):
            layout.entry(bad)


LICHTBLICK_PANELS = {"Plot", "DiagnosticSummary", "RosOut", "Parameters"}
"""Panel ids of Lichtblick's panels/index.ts (lichtblick-suite/lichtblick 66adecb9) that the layout
uses; Foxglove Studio 1.x's panels/index.ts names the same four the same way."""


def check_importable(document: dict) -> None:
    """What Lichtblick's "Import from file…" checks (packages/suite-base/src/util/layout.ts,
    validateLayoutData, from v1.28.1): configById and globalVariables objects, playbackConfig
    with a numeric speed, userNodes an object, layout a string or an object; and what a layout
    needs to show anything, in Lichtblick and Studio 1.x alike: every leaf of the binary split
    tree (react-mosaic: first, second, direction, splitPercentage) a panel of configById whose id
    an app knows, and every Plot series enabled (TimestampDatasetsBuilderImpl skips the others)."""
    assert isinstance(document["configById"], dict) and isinstance(document["globalVariables"], dict)
    assert isinstance(document["playbackConfig"]["speed"], (int, float))
    assert isinstance(document["userNodes"], dict) and isinstance(document["layout"], (str, dict))
    assert "version" not in document or document["version"] == 1

    def leaves(node) -> list[str]:
        if isinstance(node, str):
            return [node]
        assert set(node) <= {"first", "second", "direction", "splitPercentage"}, node
        assert node["direction"] in ("row", "column") and 0 < node["splitPercentage"] < 100
        return leaves(node["first"]) + leaves(node["second"])

    ids = leaves(document["layout"])
    assert sorted(ids) == sorted(document["configById"]) and len(set(ids)) == len(ids)
    for panel in ids:
        kind = panel.partition("!")[0]
        assert kind in LICHTBLICK_PANELS, panel
        config = document["configById"][panel]
        assert config["foxglovePanelTitle"] == config["lichtblickPanelTitle"] and config["lichtblickPanelTitle"]
        if kind == "Plot":
            assert config["paths"] and all(s["enabled"] is True and s["timestampMethod"] == "receiveTime"
                                           and s["value"] for s in config["paths"])


def test_the_shipped_layout_is_an_importable_file_and_keeps_its_proportions():
    import json

    from rig_foxglove import layout

    document = json.loads(layout.LAYOUT_FILE.read_text())
    check_importable(document)
    tree = document["layout"]  # three rows of 3:2:2, the first of two panels 2:1, the last of three 2:3:2
    assert (tree["direction"], tree["splitPercentage"], tree["second"]["splitPercentage"]) == ("column", 42.857, 50.0)
    assert (tree["first"]["direction"], tree["first"]["splitPercentage"]) == ("row", 66.667)
    last = tree["second"]["second"]
    assert (last["splitPercentage"], last["second"]["splitPercentage"]) == (28.571, 60.0)


def test_a_layout_for_a_namespace_names_its_topics_and_leaves_the_global_ones(tmp_path):
    import json

    from aofc_rig.cli import main as cli
    from rig_foxglove import layout

    out = tmp_path / "rig2.json"
    assert cli.main(["config", "--layout-ns", "/rig2", str(out)]) == 0
    document = json.loads(out.read_text())
    check_importable(document)
    plotted = [s["value"] for p in layout.plots(document) for s in p["paths"]]
    assert plotted and all(value.startswith("/rig2/") for value in plotted)
    assert [value.removeprefix("/rig2") for value in plotted] == \
        [s["value"] for p in layout.plots(json.loads(layout.text())) for s in p["paths"]]
    configs = dict(layout.panels(document))
    assert configs["DiagnosticSummary!5"]["topicToRender"] == "/diagnostics"  # absolute: not in the namespace
    assert configs["RosOut!6"]["topicToRender"] == "/rosout"
    for bad in (["rig2", str(out)], ["/rig2"], ["/a b", str(out)]):
        assert cli.main(["config", "--layout-ns", *bad]) == 2


def test_the_live_figure_draws_every_plot_of_the_layout_from_frames(tmp_path):
    from rig_common import messages
    from rig_foxglove import layout_plot
    from rig_foxglove.client import Frame, Received

    received, ids = Received(), {}
    for sid, topic in enumerate(topics.SAMPLES, start=1):
        ids["/" + topic.name] = sid
        for k in range(2000):
            values = [np.sin(k / 100.0 + i) for i in range(len(topic.names))]
            received.keep(Frame(sid, 10**18 + k * 10**6, messages.layout(topic).encode(k * 10**6, values)))
    png = layout_plot.draw(received, ids, tmp_path / "live.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
