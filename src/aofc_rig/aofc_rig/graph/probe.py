"""The probe: a node that subscribes to every 1-kHz topic of the loop, keeps the messages as they
arrive (raw delivery keeps the loop fast; from a writer in this process, the (stamp, values) pairs
the hand-off passes), and decodes the raw ones once the run is over."""
from __future__ import annotations

import time
from array import array
from dataclasses import dataclass, field
from typing import Callable, Iterable

from rclpy.node import Node

from aofc_rig.graph.layouts import PROBE_NODE
from rig_common import handoff, messages, topics

OBSERVED = topics.SAMPLES
"""The topics the probe records."""


@dataclass
class Probe:
    """Per-topic records keyed by stamp [ns], and message counts."""

    rows: dict[str, dict[int, tuple[float, ...]]] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    repeated: dict[str, list[int]] = field(default_factory=dict)
    """Per topic, the stamps that arrived more than once (lockstep: resent samples)."""


class ProbeNode(Node):
    def __init__(self) -> None:
        super().__init__(PROBE_NODE)
        self._raw: dict[str, list[bytes | tuple]] = {}
        """Per topic: the messages, as they arrived: bytes, or a writer's (stamp, values) here."""
        self._sampled = array("q")
        """The system time [ns] of each sample's arrival (the run's wall time). An array of
        integers: no object per message for the cyclic GC to scan."""
        self._progress: tuple[int, Callable[[int], None]] | None = None
        """(every how many samples, the callback) of :meth:`report_every`."""
        self._subs = {}
        for topic in OBSERVED:
            self._raw[topic.name] = []
            arrival = self._arrival(topic.name)
            self._subs[topic.name] = handoff.subscribe(self, topic.msg_type, topic.name, arrival, topics.RECORDER_QOS,
                                                       messages.layout(topic).kind, arrival)

    def _arrival(self, name: str):
        store = self._raw[name].append
        if name != topics.ENCODERS.name:
            return store
        times, now, held = self._sampled.append, time.time_ns, self._raw[name]

        def sampled(message: bytes | tuple) -> None:
            times(now())
            store(message)
            if self._progress is not None and len(held) % self._progress[0] == 0:
                self._progress[1](len(held))
        return sampled

    def report_every(self, samples: int, progress: Callable[[int], None]) -> None:
        """Call ``progress`` with the count of samples received at every ``samples``-th of them:
        progress counted in the run's own steps, at any speed of the machine."""
        self._progress = (samples, progress)

    def connected(self, topic_names) -> bool:
        """Every listed subscription has met its publisher."""
        return all(self._subs[name].get_publisher_count() >= 1 for name in topic_names)

    def counter(self, topic_name: str) -> Callable[[], int]:
        """A cheap function giving the messages received so far on that topic."""
        return self._raw[topic_name].__len__

    def sampling_wall_s(self) -> float:
        """The wall time of the samples as they arrived here (:func:`sampling_wall_s`)."""
        return sampling_wall_s(self._sampled)

    def complete(self, steps: int) -> bool:
        """Every observed topic has ``steps`` messages (lockstep: the whole run has arrived)."""
        return all(len(raw) >= steps for raw in self._raw.values())

    def destroy_node(self) -> None:
        handoff.HANDOFF.forget(self)
        super().destroy_node()

    def decode(self) -> Probe:
        """The records, decoded."""
        return decode(self._raw)


def sampling_wall_s(times_ns) -> float:
    """Wall time the plant took per sample times the samples, from system times [ns] of the
    samples in order: the first to the last, scaled by n/(n − 1) (the start-up left out)."""
    n = len(times_ns)
    return (int(times_ns[-1]) - int(times_ns[0])) / 1e9 * n / (n - 1) if n > 1 else 0.0


def decode(received: dict[str, Iterable[bytes | tuple]]) -> Probe:
    """Per observed topic, its messages in the order they arrived, the raw ones decoded."""
    data = Probe()
    for topic in OBSERVED:
        rows = data.rows[topic.name] = {}
        read = messages.layout(topic).read
        count = 0
        for raw in received.get(topic.name, ()):
            count += 1
            message = raw if isinstance(raw, tuple) else read(raw)
            if message is not None:
                if message[0] in rows:
                    data.repeated.setdefault(topic.name, []).append(message[0])
                rows[message[0]] = message[1]
        data.counts[topic.name] = count
    return data
