"""foxglove_node: the graph seen from the Foxglove app, over the Foxglove WebSocket protocol
(the SDK's server, under either of its subprotocol names: rig_foxglove.front), as
foxglove_bridge serves a robot.

Every topic of the rig (rig_common.topics) is a channel (rig_foxglove.channels), and so is every
other topic with a publisher that the bridge discovers (/rosout for the Log panel, a user's own
nodes), every DISCOVER_PERIOD_S; the bridge subscribes to a topic, raw, only while some client
subscribes to its channel, so that an idle bridge costs the graph nothing; the clients'
subscribes and unsubscribes (from the SDK's threads) are followed every FOLLOW_PERIOD_S, by their
net change. The parameters capability lists, gets and sets the nodes' ROS parameters
(rig_foxglove.parameters); a refused change comes back as a warning status with the node's
reason, and the value the node kept. The SDK's own lines go to the console only (``<node>.sdk``).

Run it in a process of its own, never in a loop node's: with a client connected the SDK's
``log()`` has millisecond outliers in the calling process (docs/live-view.md, "Live view").
"""
from __future__ import annotations

import queue
from dataclasses import dataclass
from typing import Callable

import foxglove
from foxglove.websocket import Capability, StatusLevel
from rcl_interfaces.msg import ParameterEvent
from rclpy.logging import get_logger
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden
from rclpy.validate_topic_name import InvalidTopicNameException, validate_topic_name
from rosgraph_msgs.msg import Clock

from rig_bag.definitions import UnknownType
from rig_bag.recorder_node import source_time_ns
from rig_common import cdr, topics
from rig_common.executable import main as node_main
from rig_common.health import OK
from rig_common.node import Group, RigNode, Status
from rig_common.parameters import ParameterError
from rig_common.runtime import steady_clock
from rig_common.schema import param, parameter_set

from . import channels, sdk_log
from .front import Front
from .parameters import SEPARATOR, ParameterBridge, to_foxglove

DISCOVER_PERIOD_S = 1.0
"""Wall time between two looks at the graph's topics for new ones (and ones without a publisher
left): a topic appears in the viewer within a second of its first publisher, as ros2 topic list
would see it."""
FOLLOW_PERIOD_S = 0.05
"""Wall time between two looks at the clients' subscriptions (the executor here has no guard
conditions to be woken by the SDK's threads)."""
STORM_CHANGES = 100
"""Subscription changes by one client within one look that are reported as a subscribe storm."""
TIME_PERIOD_NS = 10_000_000
"""Simulated time between two time messages to the viewers (100 a simulated second: a smooth
clock, a tenth of /clock's rate)."""
DECIMATED = (*topics.SAMPLES, topics.CLOCK)
"""The rig's topics that ``max_rate_hz`` thins: the 1-kHz ones. /diagnostics and /parameter_events
go whole (every message an event; the nodes' diagnostics come in a burst, within one period)."""
BACKLOG = 8192
"""Messages the SDK queues per client (its default is 1024): 1.4 s of six 1-kHz channels, so that
a client held up for a moment (a parameter call on its connection) loses nothing."""


@dataclass(frozen=True)
@parameter_set
class BridgeOptions:
    """Where the bridge listens and what it offers (docs/live-view.md, "Live view")."""

    host: str = param("127.0.0.1", "address to listen on; the default keeps the rig to this host (0.0.0.0: "
                      "anyone who reaches the machine can watch the rig and change its parameters)", read_only=True)
    port: int = param(8765, "TCP port to listen on (8765: Foxglove's default; 0: any free port, logged)",
                      ge=0, le=65535, read_only=True)
    topics: str = param("", "comma-separated topics to offer: rig topics, or any other topic by name, offered once "
                        "discovered (empty: every topic of the graph)", read_only=True)
    max_rate_hz: float = param(0.0, "most messages a second forwarded on each channel (0: every message)", "Hz",
                               ge=0.0, le=1e6)

    def __post_init__(self) -> None:
        if not self.host.strip():
            raise ValueError("host: name an address to listen on, e.g. 127.0.0.1")
        for name in self.others():
            try:
                validate_topic_name(name)
            except InvalidTopicNameException:
                raise ValueError(f"topics: {name!r} is not a ROS topic name") from None

    def names(self) -> list[str]:
        return [name.strip() for name in self.topics.split(",") if name.strip()]

    def rig_topics(self) -> tuple[topics.Topic, ...]:
        """The rig's topics the bridge offers from the start."""
        return tuple(t for t in topics.ALL if not self.topics.strip() or t.name in self.names())

    def others(self) -> list[str]:
        """The names of other topics to offer once discovered, as given (relative ones resolve in the
        bridge's namespace); empty with an empty ``topics``, where every discovered topic is offered."""
        return [name for name in self.names() if name not in {t.name for t in topics.ALL}]


class FoxgloveNode(RigNode):
    PARAMETERS = (Group(BridgeOptions),)
    DIAGNOSTIC = ("foxglove bridge", "rig_foxglove")
    JOINS_LATE = True

    def __init__(self, **kwargs) -> None:
        super().__init__("foxglove_node", **kwargs)
        options = self.params(BridgeOptions)
        self._sim_time: bool = self.get_parameter("use_sim_time").value
        """The graph runs in simulated time (lockstep, or a bag played with its clock): the viewer's
        clock is /clock's, and every message's log time its own stamp or the simulated time at
        which it arrived."""
        self._sim_now_ns, self._time_sent_ns = 0, None
        self._relays: dict[int, channels.Relay] = {}
        for topic in options.rig_topics():
            full_name = self.resolve_topic_name(topic.name)
            self._add(channels.Relay(channels.channel(full_name, topic.type_name), topic.name, topic.msg_type,
                                     topic.qos, options.max_rate_hz, log_time=self._log_time(topic),
                                     decimate=topic in DECIMATED))
        self._rig_names = {relay.channel.topic() for relay in self._relays.values()}
        self._others = ({self.resolve_topic_name(name) for name in options.others()}
                        if options.topics.strip() else None)
        """The full names of the other topics to offer (None: every one discovered)."""
        self._undescribable: set[str] = set()
        """Discovered topics the bridge cannot offer (logged once)."""
        self._changes: queue.SimpleQueue[tuple[int, int, int]] = queue.SimpleQueue()
        self._watched: set[str] = set()
        self._parameter_bridge = ParameterBridge(self.context, self._refused, self.get_logger())
        # The SDK's lines and the front's on the console only: they come from those threads at any
        # moment, also while Ctrl-C shuts the context down, and through /rosout they then failed
        # ("Failed to publish log message to rosout": 5 of 40 stops with a client leaving at that
        # moment, even with the context checked before each line; docs/live-view.md)
        console = get_logger(f"{self.get_logger().name}.sdk")
        sdk_log.forward_to(console)
        try:  # the port's front takes both subprotocol names (rig_foxglove.front)
            self._front = Front(options.host, options.port, console.info)
        except OSError as error:
            self._parameter_bridge.close()
            raise ParameterError(f"port {options.port} on {options.host}: {error.strerror or error}") from None
        try:
            self._server = foxglove.start_server(
                name=f"rig {self.get_fully_qualified_name()}", host="127.0.0.1", port=0,
                capabilities=[Capability.Parameters, *([Capability.Time] if self._sim_time else [])],
                server_listener=self, message_backlog_size=BACKLOG)
        except RuntimeError as error:
            self._front.close()
            self._parameter_bridge.close()
            raise ParameterError(f"the Foxglove server: {str(error).removeprefix('FoxgloveError: ')}") from None
        self._front.serve(self._server.port)
        self.url = f"ws://{options.host}:{self._front.port}"
        self.create_timer(FOLLOW_PERIOD_S, self._follow_clients, clock=steady_clock())
        self.create_timer(DISCOVER_PERIOD_S, self._discover, clock=steady_clock())
        self._discover()  # this process's own topics (its /rosout) at once; the graph's as it is discovered
        self.create_subscription(ParameterEvent, topics.PARAMETER_EVENTS.name, self._parameter_event,
                                 topics.PARAMETER_EVENTS.qos)
        if self._sim_time:
            self.create_subscription(Clock, topics.CLOCK.name, self._clock_tick, topics.CLOCK.qos, raw=True)
        self.get_logger().info(f"serving {self.url}: {len(self._relays)} channels "
                               "(Foxglove: Open connection, Foxglove WebSocket)")

    def _add(self, relay: channels.Relay) -> None:
        self._relays[relay.channel.id()] = relay
        if relay.history is not None:  # read from the start, for the clients that come later
            self._subscribe(relay)

    def _subscribe(self, relay: channels.Relay) -> None:
        relay.subscription = self.create_subscription(relay.msg_type, relay.name, relay.forward, relay.qos, raw=True)

    def _discover(self) -> None:
        """Offer every topic with a publisher that is not yet a channel (and not hidden, nor left out
        by ``topics``); close the channel of a discovered topic that has no publisher left."""
        offered = {relay.channel.topic(): relay for relay in self._relays.values()}
        for name, types in self.get_topic_names_and_types():
            if name in offered or name in self._undescribable or topic_or_service_is_hidden(name) \
                    or (self._others is not None and name not in self._others):
                continue
            publishers = self.get_publishers_info_by_topic(name)
            if not publishers:
                continue
            try:
                if len(types) != 1:
                    raise UnknownType(f"published with {len(types)} types, {types}")
                relay = channels.Relay.discovered(name, types[0], publishers, log_time=self._log_time(None),
                                                  max_rate_hz=self.params(BridgeOptions).max_rate_hz)
            except UnknownType as error:
                self._undescribable.add(name)
                self.get_logger().warning(f"not offering {name}: {error}")
                continue
            self._add(relay)
        for name, relay in offered.items():
            if name not in self._rig_names and not self.count_publishers(name):
                self._close(relay)

    def _close(self, relay: channels.Relay) -> None:
        """A discovered topic's end: its channel unadvertised, its subscription (if any) gone."""
        del self._relays[relay.channel.id()]
        if relay.subscription is not None:
            self.destroy_subscription(relay.subscription)
        relay.channel.close()

    def _log_time(self, topic: topics.Topic | None) -> Callable[[bytes], int] | None:
        """How a message of ``topic`` (None: a topic outside the rig) is timed for the viewer: None
        (its arrival, wall clock) in real time; in simulated time its own stamp where the loop
        stamps it in simulated time (the samples, /clock), else the simulated time it arrived at."""
        if not self._sim_time:
            return None
        if topic in topics.SAMPLES or topic is topics.CLOCK:
            return source_time_ns
        return lambda raw: self._sim_now_ns

    def _clock_tick(self, raw: bytes) -> None:
        """Simulated time: the viewer's clock, every TIME_PERIOD_NS of it (and on a jump back)."""
        ns = cdr.read_clock(raw)
        if ns is None:
            return
        self._sim_now_ns = ns
        if self._time_sent_ns is None or not 0 <= ns - self._time_sent_ns < TIME_PERIOD_NS:
            self._server.broadcast_time(ns)
            self._time_sent_ns = ns

    # -- the SDK's listener (called from its threads)
    def on_subscribe(self, client, channel) -> None:
        self._changes.put((channel.id, 1, client.id))

    def on_unsubscribe(self, client, channel) -> None:
        self._changes.put((channel.id, -1, client.id))

    def on_get_parameters(self, client, param_names: list[str], request_id: str | None = None):
        return self._guarded(lambda: self._parameter_bridge.get(param_names), "get parameters")

    def on_set_parameters(self, client, parameters, request_id: str | None = None):
        return self._guarded(lambda: self._parameter_bridge.set(parameters), "set parameters")

    def on_parameters_subscribe(self, param_names: list[str]) -> None:
        self._watched.update(param_names)

    def on_parameters_unsubscribe(self, param_names: list[str]) -> None:
        self._watched.difference_update(param_names)

    def _guarded(self, call, what: str):
        """An error in a call from the SDK is a line on the log and no answer, never an exception
        into the SDK's thread."""
        try:
            return call()
        except Exception as error:  # noqa: BLE001 (whatever it is, the bridge serves on)
            self.get_logger().error(f"{what}: {type(error).__name__}: {error}", throttle_duration_sec=1.0)
            return []

    def _refused(self, text: str) -> None:
        self.get_logger().warning(text)
        self._server.publish_status(text, StatusLevel.Warning)

    # -- the executor's thread
    def _follow_clients(self) -> None:
        """Apply the net change of the clients' subscriptions since the last look."""
        by_client: dict[int, int] = {}
        joined: dict[tuple[int, int], int] = {}
        while True:
            try:
                channel_id, change, client_id = self._changes.get_nowait()
            except queue.Empty:
                break
            if channel_id in self._relays:
                self._relays[channel_id].clients += change
                joined[channel_id, client_id] = joined.get((channel_id, client_id), 0) + change
            by_client[client_id] = by_client.get(client_id, 0) + 1
        if not by_client:
            return
        for (channel_id, client_id), change in joined.items():
            if change > 0:
                # the SDK's Python Client names no sink id; with the server the process's only sink,
                # each client's sink id is its client id (both counted from 1; tests/system/test_foxglove.py)
                self._relays[channel_id].replay(sink_id=client_id)
        for client_id, count in by_client.items():
            if count >= STORM_CHANGES:
                self.get_logger().warning(f"client {client_id}: {count} subscription changes within "
                                          f"{1000 * FOLLOW_PERIOD_S:.0f} ms (a subscribe storm); the bridge "
                                          "follows their net change", throttle_duration_sec=1.0)
        for relay in self._relays.values():
            wanted = relay.clients > 0 or relay.history is not None
            if wanted and relay.subscription is None:
                self._subscribe(relay)
            elif not wanted and relay.subscription is not None:
                self.destroy_subscription(relay.subscription)
                relay.subscription = None

    def _parameter_event(self, event: ParameterEvent) -> None:
        """Tell the clients that watch a parameter of its new value (changed by anyone)."""
        watched = [q for q in [*event.new_parameters, *event.changed_parameters]
                   if event.node + SEPARATOR + q.name in self._watched]
        changed = [p for q in watched if (p := to_foxglove(event.node, q.name, q.value)) is not None]
        if changed:
            self._server.publish_parameter_values(changed)

    def parameters_changed(self, value, prepared) -> None:
        if isinstance(value, BridgeOptions):
            for relay in self._relays.values():
                relay.set_rate(value.max_rate_hz)

    def status(self, now: int) -> Status:
        subscribed = [r for r in self._relays.values() if r.subscription is not None]
        values = {"url": self.url, "subscribed channels": str(len(subscribed)),
                  **{f"forwarded {r.channel.topic()}": str(r.forwarded) for r in self._relays.values()},
                  "skipped (max_rate_hz)": str(sum(r.skipped for r in self._relays.values()))}
        return OK, [], values

    def destroy_node(self) -> None:
        self._front.close()
        self._server.stop()
        for relay in self._relays.values():
            relay.channel.close()
        self._parameter_bridge.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return node_main("foxglove_node", FoxgloveNode, args)
