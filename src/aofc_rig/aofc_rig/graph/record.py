"""The record a realtime run's figures come from, and the check that it is complete.

A realtime process run is recorded by a recorder_node process of its own (aofc_rig.graph.plan); its
bag, read back, takes the place of the probe's records. Whatever observed the run, its record is
checked against the plant's own record of its loop (rig_common.health.LoopRecord): every sample
the plant published, and the command, internals and applied voltage of every sample whose
voltage came back, must be there. A record with less would give metrics of part of the run.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from aofc_rig.graph.probe import OBSERVED, Probe, decode
from rig_bag import reader
from rig_bag.recorder_node import LAST_STAMP
from rig_common import topics
from rig_common.health import LoopRecord

SAMPLED = (topics.ENCODERS.name, topics.GROUND_TRUTH_TOPIC.name)
"""What the plant publishes for every sample."""
ANSWERED = (topics.COMMAND.name, topics.INTERNALS_TOPIC.name, topics.APPLIED.name)
"""What the loop publishes for every sample it answers."""
RECORDER_STATUS = "recorder_node: bag"


def from_bag(path: Path) -> Probe:
    """A bag's loop topics as the probe would have received them."""
    names = {"/" + t.name: t.name for t in OBSERVED}
    received: dict[str, list[bytes]] = {name: [] for name in names.values()}
    for channel, _, message in reader.iter_messages(reader.read_info(path), topics=list(names)):
        received[names[channel.topic]].append(message.data)
    return decode(received)


def missing(data: Probe, loop: LoopRecord) -> dict[str, int]:
    """Per loop topic, how many of the messages the plant's record says the run published are not
    in ``data`` (empty: the record is complete). The reference is not checked: its messages answer
    no sample."""
    sampled, answered = loop.closed.stamp_ns, loop.closed.answered
    lost = {}
    for names, stamps in ((SAMPLED, sampled), (ANSWERED, answered)):
        for name in names:
            held = np.fromiter(data.rows.get(name, {}), dtype=np.int64)
            count = int(np.count_nonzero(~np.isin(stamps, held)))
            if count:
                lost[name] = count
    return lost


def describe(lost: dict[str, int], loop: LoopRecord, where: str) -> str:
    """One line: what the record lacks."""
    parts = [f"{count} of {len(loop.closed.stamp_ns) if name in SAMPLED else len(loop.closed.answered)} "
             f"on /{name}" for name, count in lost.items()]
    return f"the run's record ({where}) is incomplete: it lacks {', '.join(parts)}"


class RecorderWatch(Node):
    """The `rig` process's view of a recorder process: its latest /diagnostics values (how much it
    wrote, the latest stamp per topic), and the graph."""

    def __init__(self) -> None:
        super().__init__("_rig_recorder_watch")
        self.values: dict[str, str] = {}
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name, self._on_status, topics.DIAGNOSTICS.qos)

    def _on_status(self, message: DiagnosticArray) -> None:
        for status in message.status:
            if status.name == RECORDER_STATUS:
                self.values = {kv.key: kv.value for kv in status.values}

    def recorded(self, name: str) -> int:
        """Messages written on loop topic ``name`` so far (as of the recorder's latest status)."""
        return int(self.values.get(f"recorded /{name}", 0))

    def holds(self, last: dict[str, int]) -> bool:
        """The recorder has written, per loop topic, a message stamped at or after ``last[topic]``."""
        return all(int(self.values.get(f"{LAST_STAMP}/{name}", -1)) >= stamp for name, stamp in last.items())


def last_stamps(loop: LoopRecord) -> dict[str, int]:
    """Per checked topic, the stamp of the run's last message there (the plant's record)."""
    closed = loop.closed
    last = {}
    for names, stamps in ((SAMPLED, closed.stamp_ns), (ANSWERED, closed.answered)):
        for name in names:
            if len(stamps):
                last[name] = int(stamps[-1])
    return last
