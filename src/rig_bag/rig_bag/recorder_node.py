"""recorder_node: records the rig's topics, serialized as they arrive, into a bag directory.

log time = the recorder's receive time (the system clock, or with use_sim_time the latest
/clock it has received), publish time = the message's own stamp (the header stamp, or the time of a /clock
message). The open chunk is flushed every ``flush_period_s``, so that a killed recorder loses
at most that much; SIGINT/SIGTERM finish the file and write metadata.yaml.
"""
from __future__ import annotations

import struct
import time
from dataclasses import dataclass
from pathlib import Path

from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from rig_common import cdr, handoff, topics
from rig_common.executable import main as node_main
from rig_common.health import OK
from rig_common.node import Group, RigNode, Status
from rig_common.parameters import ParameterError
from rig_common.runtime import steady_clock
from rig_common.schema import param, parameter_set

from .bag import BagError, BagWriter, TopicInfo
from .parameter_log import ParameterSnapshots
from .storage import DEFAULT_PRESET, PRESETS

SNAPSHOT_PERIOD_S = 1.0
"""Wall time between two looks for nodes whose parameters the bag does not hold yet."""
DRAIN_FLUSH_EVERY = 1000
"""Messages written at the stop (:meth:`RecorderNode.drain`) between two flushes: a long drain (a slow
machine's) shows on disk that it goes on (the run's stop gives a recorder time while its bag grows:
aofc_rig.graph.composition.stop), and a kill loses at most these."""
_STAMP = struct.Struct("<iI")
LAST_STAMP = "last stamp "
"""The key prefix of the recorder's /diagnostics values that give, per topic, the stamp of the
latest message it wrote [ns]: a reader waits on them until the bag holds a run's last messages
(each writer's messages arrive in order)."""


def source_time_ns(data: bytes) -> int:
    """The stamp at the start of every rig topic's type (Header.stamp, or Clock.clock) [ns]."""
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


@dataclass(frozen=True)
@parameter_set
class RecorderOptions:
    """What to record, how often to flush (the most a SIGKILL can lose), and how to subscribe:
    reliably by default, as `ros2 bag record` does to reliable publishers, so that a sample it
    missed for a moment is repaired; in a realtime run it is scheduled so that it keeps up
    (aofc_rig.graph.layouts.OBSERVER_PRIORITY), and best_effort was measured (docs/performance.md, "Real time")."""

    bag: str = param("", "bag directory to create (must not exist or be empty); required", read_only=True)
    topics: str = param("", "comma-separated rig topics to record (empty: all)", read_only=True)
    flush_period_s: float = param(0.5, "wall time between chunk flushes: the most a SIGKILL can lose", "s",
                                  gt=0.0, le=1.0, read_only=True)
    reliability: str = param("reliable", "how it subscribes: reliable (the loop's writers repair what it missed) "
                             "or best_effort (they never do: what it misses is lost)",
                             choices=("reliable", "best_effort"), read_only=True)
    storage_preset_profile: str = param(DEFAULT_PRESET, "chunk compression, named as rosbag2's MCAP storage presets "
                                        "(lz4: rosbag2's storage config compression Lz4)",
                                        choices=tuple(PRESETS), read_only=True)
    max_bag_size: int = param(0, "split the bag into a new file once the open one holds this many bytes "
                              "(0: never), as ros2 bag record --max-bag-size", "B", ge=0, read_only=True)
    max_bag_duration: int = param(0, "split the bag into a new file once the open one spans this many seconds "
                                  "(0: never), as ros2 bag record --max-bag-duration", "s", ge=0, read_only=True)

    def __post_init__(self) -> None:
        topics.chosen(self.topics)  # refuses a name that is not a rig topic


class RecorderNode(RigNode):
    PARAMETERS = (Group(RecorderOptions),)
    DIAGNOSTIC = ("bag", "rig_bag")
    TELLS_SIMULATED_TIME = True
    """With use_sim_time, its statuses follow the /clock it reads itself (rig_common.diagnostics)."""

    def __init__(self, **kwargs) -> None:
        super().__init__("recorder_node", **kwargs)
        self._options = self.params(RecorderOptions)
        if not self._options.bag:
            raise ParameterError("bag: name the directory to record into, e.g. -p bag:=bags/run1")
        chosen = topics.chosen(self._options.topics)
        infos = [TopicInfo.of(self.resolve_topic_name(t.name), t.type_name, t.qos) for t in chosen]
        options = self._options
        try:
            self._bag = BagWriter(Path(options.bag), infos, options.storage_preset_profile, options.max_bag_size,
                                  options.max_bag_duration, on_new_file=self._restate_parameters)
        except (BagError, OSError) as error:
            raise ParameterError(f"bag: {error}") from None
        self.snapshots: ParameterSnapshots | None = None
        """What it knows of the nodes' parameters (when it records /parameter_events)."""
        qos = topics.RECORDER_QOS
        if self._options.reliability == "best_effort":
            qos = QoSProfile(history=qos.history, depth=qos.depth, reliability=ReliabilityPolicy.BEST_EFFORT,
                             durability=qos.durability)
        self.last_stamps: dict[str, int] = {}
        """Per topic, the stamp of the latest message written (its publish time) [ns]."""
        self.repeats: dict[str, int] = {}
        """Per topic, messages not written because they repeat the one before them byte for byte:
        the plant's lockstep resends of a sample whose answer was late (every rig topic is stamped,
        so nothing else repeats), so that a lockstep bag is the same however fast the machine."""
        self.drained = 0
        """Messages still waiting in the readers when the recorder stopped, written then (:meth:`drain`)."""
        self._readers: list[tuple[object, object]] = []
        self._stopped = False
        self._simulated_ns = 0
        """use_sim_time: the latest /clock received [ns], in the order of the messages (the hand-off
        cannot reach rclpy's own /clock reader, whose time would lag the loop's messages)."""
        if self.get_parameter("use_sim_time").value:
            handoff.subscribe(self, Clock, topics.CLOCK.name, self._clock_tick, topics.CLOCK.qos)
        for topic, info in zip(chosen, infos, strict=True):
            record = self._writer(info.name)
            if topic is topics.PARAMETER_EVENTS:
                record = self._parameter_recorder(record)
            # No message-lost event: rmw_fastrtps 8.4.3 takes it under a lock that Fast DDS's receive
            # thread takes in the other order (ros2/rmw_fastrtps#890), which wedged the recorder
            # and, through its shared-memory port, the loop (docs/bags.md, "Nothing lost")
            self._readers.append((handoff.subscribe(self, topic.msg_type, topic.name, record, qos), record))
        self.create_timer(self._options.flush_period_s, self._bag.flush, clock=steady_clock())

    def status(self, now: int) -> Status:
        recorded = {f"recorded {k}": str(v) for k, v in self.recorded().items()}
        last = {f"{LAST_STAMP}{k}": str(v) for k, v in self.last_stamps.items()}
        repeats = {f"repeats not written {k}": str(v) for k, v in self.repeats.items()}
        return OK, [], {"bag": str(self._bag.directory), **recorded, **last, **repeats}

    def _writer(self, name: str):
        write, last, repeats = self._bag.write, self.last_stamps, self.repeats
        # without simulated time the ROS clock is the system clock: read it directly (~3 us less a message)
        now = self._simulated_now if self.get_parameter("use_sim_time").value else time.time_ns
        previous = b""

        def record(data: bytes) -> None:
            nonlocal previous
            if data == previous:  # a lockstep resend: the sample, and /clock with it, sent again unchanged
                repeats[name] = repeats.get(name, 0) + 1
                return
            previous = data
            stamp = last[name] = source_time_ns(data)
            write(name, data, now(), stamp)
        return record

    def _clock_tick(self, data: bytes) -> None:
        ns = cdr.read_clock(data)
        if ns is not None and ns > self._simulated_ns:
            self._simulated_ns = ns
            self.diagnostics.at(ns)

    def _simulated_now(self) -> int:
        return self._simulated_ns

    def drain(self) -> int:
        """Write what the readers hold that the executor has not taken yet (a message whose
        notification it has not handled when the recorder stops), with the stop's time as their
        log time; how many."""
        taken = 0
        for subscription, record in self._readers:
            while not handoff.HANDOFF.detached(subscription):
                with subscription.handle:
                    message = subscription.handle.take_message(subscription.msg_type, subscription.raw)
                if message is None:
                    break
                record(message[0])
                taken += 1
                if taken % DRAIN_FLUSH_EVERY == 0:
                    self._bag.flush()
        self.drained += taken
        return taken

    def stopped(self) -> None:
        self.drain()  # before the summary, which counts them; what comes after it is not written
        self._stopped = True
        super().stopped()

    def _restate_parameters(self, log_time_ns: int) -> None:
        """A new file of a split bag starts with every node's parameters as they are, so that the file
        read alone knows them (rig_bag.parameter_log.parameters_in reads a restated value as no change)."""
        if self.snapshots is not None:
            name = self.resolve_topic_name(topics.PARAMETER_EVENTS.name)
            for data in self.snapshots.current():
                self._bag.write(name, data, log_time_ns, source_time_ns(data))

    def _parameter_recorder(self, record):
        """Record /parameter_events, and ask every node for the parameters it was not heard declaring."""
        snapshots = self.snapshots = ParameterSnapshots(self, record)
        self.create_timer(SNAPSHOT_PERIOD_S, snapshots.poll, clock=steady_clock())
        return snapshots.record_event

    def recorded(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        return self._bag.counts()

    def summary(self) -> str:
        """What the bag holds and where, instead of the loop nodes' samples and deadlines, which a
        recorder has none of; and what it received and did not write (hidden nodes' parameter
        events, lockstep resends). Every message it received is written otherwise: what it never received it
        cannot count (the run's record says what its bag lacks: aofc_rig.graph.record)."""
        counts = self.recorded()
        per_topic = ", ".join(f"{name} {count}" for name, count in counts.items())
        left_out = self.snapshots.left_out if self.snapshots is not None else 0
        return (f"wrote {sum(counts.values())} messages to {self._bag.directory.absolute()} ({per_topic})"
                + (f", {self.drained} of them still in the readers at the stop" if self.drained else "")
                + (f", left out {left_out} parameter events of hidden nodes" if left_out else "")
                + (f", left out {sum(self.repeats.values())} messages sent again unchanged (lockstep resends)"
                   if self.repeats else ""))

    def close(self) -> Path:
        """Write what the readers still hold (unless :meth:`stopped` has, and said so), and finish the
        bag (idempotent); returns its directory."""
        if not (self._bag.closed or self._stopped):
            self.drain()
        return self._bag.close()

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return node_main("recorder_node", RecorderNode, args)
