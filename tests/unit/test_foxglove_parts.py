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
    relay = Relay(topics.ENCODERS, channel(topics.ENCODERS, "/rate_test"), 50.0, clock=lambda: now[0])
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
    panels = [item["content"] for row in json.loads(text)["content"]["items"] for item in row["content"]["items"]]
    assert [p["panelType"] for p in panels] == ["Plot", "Plot", "Plot", "Plot", "DiagnosticsSummary", "Parameters"]
    plotted = [s["value"] for p in layout.plots(json.loads(text)) for s in p["config"]["paths"]]
    named = {(t.name, t.names[i]) for t, i in map(layout.entry, plotted)}
    assert named == {("reference", "disk3"), ("encoders", "disk3"), ("controller/internals", "y_m"),
                     ("motor/command", "motor"), ("motor/applied", "motor"), ("controller/internals", "u_lc"),
                     ("controller/internals", "u_dc"), ("controller/internals", "u_nn"),
                     ("controller/internals", "e_1"), ("controller/internals", "e_hat1")}
    for bad in ("/encoders.position[3]", "/encoders.effort[0]", "/odom.position[0]", "/encoders.position[x]"):
        with pytest.raises(ValueError):
            layout.entry(bad)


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
