"""The record a realtime run's figures come from, and the check that it is complete.

A realtime process run is recorded by a recorder_node process of its own (aofc_rig.graph.plan); its
bag, read back, takes the place of the probe's records: streamed (:class:`Streamed`), so that an
hour's bag is read at a memory of what the figures keep (the trajectory, each topic's stamps) and
not of its 21 million messages. Whatever observed the run, its record is checked against the
plant's own record of its loop (rig_common.health.LoopRecord): every sample the plant published,
and the command, internals and applied voltage of every sample whose voltage came back, must be
there. A record with less would give metrics of part of the run.
"""
from __future__ import annotations

import shutil
import sys
import time
from array import array
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from aofc_experiments.scenarios import Scenario
from aofc_experiments.trajectory import Trajectory
from aofc_rig.graph.plan import GraphError
from aofc_rig.graph.probe import OBSERVED, Probe, decode
from aofc_rig.graph.rows import trajectory, trajectory_rows
from rig_bag import reader
from rig_bag.reader import BagError, BagInfo
from rig_bag.recorder_node import LAST_STAMP
from rig_bag.tables import by_stamp
from rig_common import topics
from rig_common.health import LoopRecord

SAMPLED = (topics.ENCODERS.name, topics.GROUND_TRUTH_TOPIC.name)
"""What the plant publishes for every sample."""
ANSWERED = (topics.COMMAND.name, topics.INTERNALS_TOPIC.name, topics.APPLIED.name)
"""What the loop publishes for every sample it answers."""
RECORDER_STATUS = "recorder_node: bag"
STATUS_SILENCE_S = 5.0
"""[s] A recorder that sends no status for this long (it sends one a second) is stuck or gone."""


def from_bag(path: Path) -> Probe:
    """A bag's loop topics as the probe would have received them, every message held (what
    :class:`Streamed` falls back on)."""
    names = {"/" + t.name: t.name for t in OBSERVED}
    received: dict[str, list[bytes]] = {name: [] for name in names.values()}
    for channel, _, message in reader.iter_messages(reader.read_info(path), topics=list(names)):
        received[names[channel.topic]].append(message.data)
    return decode(received)


@dataclass
class Record:
    """A run's record as its figures take it: the trajectory (aofc_rig.graph.rows), and per loop
    topic its messages (a resent sample counts twice), the stamps it holds more than once (in the
    order they came) and its distinct stamps, sorted [ns]."""

    trajectory: Trajectory
    counts: dict[str, int]
    repeated: dict[str, list[int]]
    received: dict[str, np.ndarray]

    @classmethod
    def of(cls, data: Probe, scenario: Scenario, lockstep: bool) -> "Record":
        """A probe's records (or :func:`from_bag`'s)."""
        return cls(trajectory(scenario, data.rows, lockstep), data.counts, data.repeated,
                   {name: np.array(sorted(rows), dtype=np.int64) for name, rows in data.rows.items()})


def recover_killed(bag: Path, stalled_s: float) -> None:
    """A recorder killed before it finished its bag (it wrote nothing for ``stalled_s`` after it was
    asked to stop) left the bag without its summary, its last chunk perhaps cut: rebuild it in place
    from every whole chunk (rig_bag.reader.recover), so that no damaged bag is left, and say so. What
    the bag then lacks, the run's record check names."""
    rebuilt = bag.with_name(bag.name + ".recovering")
    shutil.rmtree(rebuilt, ignore_errors=True)
    try:
        info = reader.recover(bag, rebuilt)
    except BagError as error:
        raise GraphError(f"the recorder was killed before it finished {bag}, which cannot be rebuilt: "
                         f"{error}") from None
    shutil.rmtree(bag)
    rebuilt.rename(bag)
    print(f"rig: warning: the recorder wrote nothing for {stalled_s:g} s after it was asked to stop and was "
          f"killed; its bag was rebuilt from what it had written ({sum(t.count for t in info.topics)} messages)",
          file=sys.stderr)


def read_back(path: Path, scenario: Scenario, lockstep: bool, with_trajectory: bool = True) -> Record:
    """A recorder's bag of the run, streamed (:class:`Streamed`); read whole (:func:`from_bag`) if a
    topic of it is out of stamp order, which the streaming cannot group as the probe's records do.
    ``with_trajectory=False``: the record's trajectory is empty (GraphPlan.trajectory)."""
    stream = Streamed(path)
    try:
        groups = stream.groups()
        rows = trajectory_rows(scenario, groups, lockstep) if with_trajectory else iter(())
        kept = Trajectory.from_rows(scenario, rows)
        for _ in groups:  # without the trajectory: the counts and stamps all the same
            pass
    except OutOfOrder:
        return Record.of(from_bag(path), scenario, lockstep)
    return Record(kept, *stream.held())


class OutOfOrder(Exception):
    """A loop topic's message stamped at or before a stamp already given whole."""


class Streamed:
    """A bag's loop topics by stamp (rig_bag.tables.by_stamp), counted as they stream by: the same
    groups and counts as :func:`from_bag`'s records, but for a bag with a topic out of stamp order,
    which raises OutOfOrder (by_stamp would give a stamp twice; the caller reads it whole instead)."""

    def __init__(self, path: Path) -> None:
        self._info: BagInfo = reader.read_info(path, verify=False)  # each chunk's CRC is checked as it is read
        self._counts = {t.name: 0 for t in OBSERVED}
        self._repeated: dict[str, list[int]] = {}
        self._received = {t.name: array("q") for t in OBSERVED}  # 8 bytes a stamp
        self._given = -1  # the latest stamp given whole

    def _seen(self, name: str, stamp: int | None, repeat: bool) -> None:
        self._counts[name] += 1
        if stamp is not None and stamp <= self._given:
            raise OutOfOrder(f"/{name}: a message stamped {stamp} ns after {self._given} ns")
        if repeat:
            self._repeated.setdefault(name, []).append(stamp)

    def groups(self) -> Iterator[tuple[int, dict[str, tuple]]]:
        """(stamp, {topic name: values}) in stamp order, each stamp once (its last values)."""
        for ns, group in by_stamp(self._info, OBSERVED, self._seen):
            self._given = ns
            for name in group:
                self._received[name].append(ns)
            yield ns, group

    def held(self) -> tuple[dict[str, int], dict[str, list[int]], dict[str, np.ndarray]]:
        """Once :meth:`groups` has gone through the bag: per topic its messages, its repeated stamps,
        its distinct stamps (as :class:`Record` has them)."""
        return self._counts, self._repeated, {name: np.frombuffer(stamps, dtype=np.int64)
                                              for name, stamps in self._received.items()}


def missing(received: dict[str, np.ndarray], loop: LoopRecord) -> dict[str, int]:
    """Per loop topic, how many of the messages the plant's record says the run published are not
    among the stamps ``received`` (sorted, distinct; empty: the record is complete). The reference
    is not checked: its messages answer no sample."""
    sampled, answered = loop.closed.stamp_ns, loop.closed.answered
    lost = {}
    for names, stamps in ((SAMPLED, sampled), (ANSWERED, answered)):
        for name in names:
            held = received.get(name, np.empty(0, dtype=np.int64))
            at = np.minimum(np.searchsorted(held, stamps), max(len(held) - 1, 0))
            found = held[at] == stamps if len(held) else np.zeros(len(stamps), dtype=bool)
            count = int(np.count_nonzero(~found))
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
        self.heard_at = time.monotonic()
        """When the latest status came (monotonic [s]; the watch's start before the first)."""
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name, self._on_status, topics.DIAGNOSTICS.qos)

    def _on_status(self, message: DiagnosticArray) -> None:
        for status in message.status:
            if status.name == RECORDER_STATUS:
                self.values = {kv.key: kv.value for kv in status.values}
                self.heard_at = time.monotonic()

    def stalled(self) -> str:
        """Why a count of the recorder's stands still, as far as its statuses tell: it sends none
        (the recorder is stuck or gone), or it still does (nothing new reaches it)."""
        silent_s = time.monotonic() - self.heard_at
        if silent_s > STATUS_SILENCE_S:
            return f"the recorder, which counts them, has sent no status for {silent_s:.0f} s"
        return "the recorder, which counts them, still reports: nothing new reaches it"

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
