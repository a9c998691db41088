"""The probe: a node that subscribes to every 1-kHz topic of the loop, keeps the raw messages
as they arrive (raw delivery keeps the loop fast), and decodes them once the run is over."""
from __future__ import annotations

import time
from array import array
from dataclasses import dataclass, field
from typing import Callable, Iterable

import numpy as np
from rclpy.node import Node

from rig_common import messages, topics

OBSERVED = topics.SAMPLES
"""The topics the probe records."""


@dataclass
class Probe:
    """Per-topic records keyed by stamp [ns], their first arrival (system time [ns]), and
    message counts."""

    rows: dict[str, dict[int, tuple[float, ...]]] = field(default_factory=dict)
    arrivals: dict[str, dict[int, int]] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    repeated: dict[str, list[int]] = field(default_factory=dict)
    """Per topic, the stamps that arrived more than once (lockstep: resent samples)."""

    def latencies(self) -> tuple[np.ndarray, np.ndarray]:
        """(stamps, latencies): for each answered sample in stamp order, the arrival of its applied
        voltage minus its stamp [ns] (meaningful in realtime, where stamps are wall time)."""
        applied, samples = self.arrivals[topics.APPLIED.name], self.rows[topics.ENCODERS.name]
        pairs = sorted((ns, arrival - ns) for ns, arrival in applied.items() if ns in samples)
        return np.array([ns for ns, _ in pairs], dtype=np.int64), np.array([lat for _, lat in pairs])


class ProbeNode(Node):
    def __init__(self) -> None:
        super().__init__("rig_probe")
        self._raw: dict[str, list[bytes]] = {}
        """Per topic: the messages, as they arrived."""
        self._arrivals: dict[str, array] = {}
        """Per topic: the system time [ns] of each arrival. Kept apart from the messages, as
        integers in an array: no object per message that the cyclic GC has to scan (a (message,
        time) tuple each made a full collection of a 10-s run take 64 ms)."""
        self._subs = {}
        for topic in OBSERVED:
            self._raw[topic.name], self._arrivals[topic.name] = [], array("q")
            self._subs[topic.name] = self.create_subscription(topic.msg_type, topic.name, self._arrival(topic.name),
                                                              topics.RECORDER_QOS, raw=True)

    def _arrival(self, name: str):
        store, times, now = self._raw[name].append, self._arrivals[name].append, time.time_ns

        def arrived(raw: bytes) -> None:
            times(now())
            store(raw)
        return arrived

    def connected(self, topic_names) -> bool:
        """Every listed subscription has met its publisher."""
        return all(self._subs[name].get_publisher_count() >= 1 for name in topic_names)

    def counter(self, topic_name: str) -> Callable[[], int]:
        """A cheap function giving the messages received so far on that topic."""
        return self._raw[topic_name].__len__

    def sampling_wall_s(self) -> float:
        """Wall time the plant took per sample times the samples: from the first sample's arrival
        here to the last's, scaled by n/(n − 1) (the start-up of the processes left out)."""
        times = self._arrivals[topics.ENCODERS.name]
        n = len(times)
        return (times[-1] - times[0]) / 1e9 * n / (n - 1) if n > 1 else 0.0

    def complete(self, steps: int) -> bool:
        """Every observed topic has ``steps`` messages (lockstep: the whole run has arrived)."""
        return all(len(raw) >= steps for raw in self._raw.values())

    def decode(self) -> Probe:
        """The records, decoded."""
        return decode({name: zip(self._raw[name], self._arrivals[name], strict=True) for name in self._raw})


def decode(received: dict[str, Iterable[tuple[bytes, int]]]) -> Probe:
    """Per observed topic, its (raw message, arrival [ns]) in the order they arrived, decoded."""
    data = Probe()
    for topic in OBSERVED:
        rows = data.rows[topic.name] = {}
        arrivals = data.arrivals[topic.name] = {}
        read = messages.layout(topic).read
        count = 0
        for raw, arrival in received.get(topic.name, ()):
            count += 1
            message = read(raw)
            if message is not None:
                if message[0] in rows:
                    data.repeated.setdefault(topic.name, []).append(message[0])
                rows[message[0]] = message[1]
                arrivals.setdefault(message[0], arrival)
        data.counts[topic.name] = count
    return data
