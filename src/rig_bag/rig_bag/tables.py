"""A bag's topics as tables (`rig bag export`): one row per message, one column per field.

Columns are named as Foxglove's message paths name a field (``header.stamp.sec``,
``status[0].values[1].key``), so that a plot in the app and a column in pandas say the same thing.
A loop topic of the rig (a JointState with fixed entry names) has a column per entry, named as
the topic table names it (``disk3``, ``u_nn``), and no copy of the names in every row. Every
table starts with RECEIVE_TIME and STAMP.
"""
from __future__ import annotations

import array
import heapq
import itertools
import pickle
import tempfile
from typing import IO, Callable, Iterator, Protocol

import numpy as np
from rclpy.serialization import deserialize_message

from rig_common import cdr, messages, topics

from .bag import BagError
from .definitions import UnknownType, message_class
from .reader import BagInfo, iter_messages

RECEIVE_TIME = "receive_time_ns"
"""When the recorder received the message: the MCAP log time [ns] (wall clock, or the simulated
time in a lockstep bag, as `rig bag info` counts it)."""
STAMP = "stamp_ns"
"""The message's own stamp [ns]: its header's, a Log's or a Clock's time; empty where it has none."""

Columns = dict[str, list]
Kinds = dict[str, type]
"""Per column, the Python type of its values in every row of the table (bool, int, float or str)."""
BATCH_ROWS = 10_000
"""Rows a table holds before it hands them to its sink as one batch (an Arrow record batch)."""
SPILL_ROWS = 1_000
"""Rows of a topic whose columns change (/diagnostics) held before they go to a temporary file
until its columns are known: a DiagnosticArray row holds dozens of strings, some kB, and an hour's
bag has 19,000 of them."""


class Sink(Protocol):
    """Where one topic's table goes, batch by batch (aofc_rig.export writes a file); ``kinds``, if
    given, are the types of the whole table's columns, which its first batch may not show (a column
    empty there)."""

    def write(self, columns: Columns, kinds: Kinds | None = None) -> None: ...

    def discard(self) -> None: ...

    def close(self) -> None: ...


class _Samples:
    """A loop topic read by its fixed layout (rig_common.cdr), 30 times faster than rclpy's
    conversion; ``add`` is False for a message that does not have the topic's layout. Its columns
    are the same in every row, so it is written a batch at a time."""

    streams = True

    def __init__(self, topic: topics.Topic) -> None:
        self._read, self._names = messages.layout(topic).read, topic.names
        self._rows: list[tuple] = []

    def __len__(self) -> int:
        return len(self._rows)

    def add(self, log_time: int, raw: bytes) -> bool:
        message = self._read(raw)
        if message is None:
            return False
        self._rows.append((log_time, message[0], *message[1]))
        return True

    def take(self) -> Columns:
        """The rows so far as columns; they are forgotten."""
        names = (RECEIVE_TIME, STAMP, *self._names)
        rows, self._rows = self._rows, []
        return {name: [row[i] for row in rows] for i, name in enumerate(names)}

    def rest(self) -> Iterator[tuple[Columns, Kinds | None]]:
        """The rows not yet taken, once every message is read."""
        yield self.take(), None


def fixed_shape(message_type: type) -> bool:
    """Whether every message of the type has the same fields (no sequence at any depth): then every
    row of its table has the same columns."""
    for kind in message_type.get_fields_and_field_types().values():
        if kind.startswith("sequence<") or kind.endswith("[]"):
            return False
        base = kind.split("[")[0]
        if "/" in base and not fixed_shape(message_class(base)):
            return False
    return True


class _Fields:
    """Any message: deserialized by rclpy and flattened to its message paths; a column is empty
    in the rows of messages that lack its path (a shorter array). A type of a fixed shape is
    written a batch at a time; the others' columns are known only once every message is read, so
    their rows go to a temporary file SPILL_ROWS at a time, and to the sink at the end
    (/diagnostics and /parameter_events: a few a second, which an hour's bag makes 100 MB)."""

    def __init__(self, type_name: str) -> None:
        try:
            self._type = message_class(type_name)
        except UnknownType as error:
            raise BagError(str(error)) from None
        self.streams = fixed_shape(self._type)
        self._rows: list[dict[str, object]] = []
        self._names = dict.fromkeys([RECEIVE_TIME, STAMP])
        self._kinds: dict[str, set[type]] = {}
        self._spilled: IO[bytes] | None = None

    def __len__(self) -> int:
        return len(self._rows)

    def add(self, log_time: int, raw: bytes) -> bool:
        message = deserialize_message(raw, self._type)
        row = {RECEIVE_TIME: log_time, STAMP: stamp_ns(message), **dict(flatten(message))}
        self._rows.append(row)
        if not self.streams:
            for name, value in row.items():
                self._names[name] = None
                if value is not None:
                    self._kinds.setdefault(name, set()).add(type(value))
            if len(self._rows) >= SPILL_ROWS:
                self._spill()
        return True

    def take(self) -> Columns:
        names = dict.fromkeys([RECEIVE_TIME, STAMP])
        for row in self._rows:
            names.update(dict.fromkeys(row))
        rows, self._rows = self._rows, []
        return {name: [row.get(name) for row in rows] for name in names}

    def _spill(self) -> None:
        if self._spilled is None:
            self._spilled = tempfile.TemporaryFile(prefix="rig-table-")
        pickle.dump(self.take(), self._spilled, protocol=pickle.HIGHEST_PROTOCOL)

    def rest(self) -> Iterator[tuple[Columns, Kinds | None]]:
        """The rows not yet taken, once every message is read: a topic whose columns change in
        batches of its final columns (empty where a row lacks one), with their types."""
        if self.streams:
            yield self.take(), None
            return
        kinds = {name: kind for name, seen in self._kinds.items() if (kind := _kind(seen)) is not None}
        spilled, self._spilled = self._spilled, None
        last = self.take()
        for batch in itertools.chain(() if spilled is None else _unspilled(spilled), [last]):
            rows = len(batch[RECEIVE_TIME])
            yield {name: batch.get(name, [None] * rows) for name in self._names}, kinds


def _unspilled(file: IO[bytes]) -> Iterator[Columns]:
    """The batches :meth:`_Fields._spill` wrote, in order; the file closed (and gone) after them."""
    file.seek(0)
    with file:
        while True:
            try:
                yield pickle.load(file)
            except EOFError:
                return


def _kind(seen: set[type]) -> type | None:
    """A column's type from those of its values: the one, float for ints and floats, else None."""
    if len(seen) == 1:
        return next(iter(seen))
    return float if seen == {int, float} else None


def stamp_ns(message) -> int | None:
    header = getattr(message, "header", None)
    time = header.stamp if header is not None else getattr(message, "stamp", getattr(message, "clock", None))
    return time.sec * cdr.NS_PER_S + time.nanosec if hasattr(time, "nanosec") else None


def flatten(message, prefix: str = "") -> Iterator[tuple[str, object]]:
    """(message path, value) of every primitive field of ``message``, depth first."""
    for name in message.get_fields_and_field_types():
        yield from _values(prefix + name, getattr(message, name))


def _values(path: str, value) -> Iterator[tuple[str, object]]:
    if hasattr(value, "get_fields_and_field_types"):
        yield from flatten(value, path + ".")
    elif isinstance(value, (list, tuple, array.array, np.ndarray)):
        for i, item in enumerate(value):
            yield from _values(f"{path}[{i}]", item)
    elif isinstance(value, bytes):  # a byte field: one byte
        yield path, value[0]
    else:
        yield path, value.item() if isinstance(value, np.generic) else value


Seen = Callable[[str, "int | None", bool], None]
"""by_stamp's hook, called for every message of a loop topic as it is read: (topic name, its stamp
or None for a message of another layout, whether the topic already has a message at that stamp)."""


def by_stamp(info: BagInfo, loop: tuple[topics.Topic, ...], seen: Seen | None = None
             ) -> Iterator[tuple[int, dict[str, tuple]]]:
    """(stamp, {topic name: values}) for every stamp any of the loop topics has, in stamp order,
    each stamp once with every message the bag has at it (the last, if one came twice), read by the
    topics' fixed layouts (a message of another layout is left out), streamed: each topic's messages
    arrive in stamp order (one writer each, delivered in order), so a stamp is complete once every
    topic the bag holds messages of has gone past it; only the stamps in between are held.
    ``seen`` (:data:`Seen`) hears of every message before it is grouped."""
    layouts = {"/" + t.name: (t.name, messages.layout(t).read) for t in loop}
    counts = {t.name: t.count for t in info.topics}
    present = [name for name in layouts if counts.get(name, 0)]
    newest = dict.fromkeys(present, -1)
    pending: dict[int, dict[str, tuple]] = {}
    order: list[int] = []
    for channel, _, message in iter_messages(info, topics=present):
        name, read = layouts[channel.topic]
        found = read(message.data)
        if seen is not None:
            seen(name, None if found is None else found[0], found is not None and name in pending.get(found[0], ()))
        if found is None:
            continue
        stamp, values = found
        if stamp not in pending:
            pending[stamp] = {}
            heapq.heappush(order, stamp)
        pending[stamp][name] = values
        if stamp > newest[channel.topic]:
            newest[channel.topic] = stamp
            complete_before = min(newest.values())
            while order and order[0] < complete_before:
                first = heapq.heappop(order)
                yield first, pending.pop(first)
    while order:
        first = heapq.heappop(order)
        yield first, pending.pop(first)


def _builder(name: str, type_name: str, by_layout: bool):
    loop = {"/" + t.name: t for t in topics.SAMPLES}.get(name)
    return _Samples(loop) if by_layout and loop is not None and type_name == loop.type_name else _Fields(type_name)


def _pass(info: BagInfo, builders: dict, sinks: dict[str, Sink], rows: dict[str, int]) -> set[str]:
    """Every message of the builders' topics into their tables, a batch at a time where the
    builder streams; the topics whose layout a message broke (their sinks discarded)."""
    broken: set[str] = set()
    for channel, _, message in iter_messages(info, topics=list(builders)):
        name = channel.topic
        if name in broken:
            continue
        builder = builders[name]
        if not builder.add(message.log_time, message.data):
            broken.add(name)
            sinks[name].discard()
            rows[name] = 0
            continue
        rows[name] += 1
        if builder.streams and len(builder) >= BATCH_ROWS:
            sinks[name].write(builder.take())
    for name, builder in builders.items():
        if name not in broken:
            for columns, kinds in builder.rest():
                sinks[name].write(columns, kinds)
    return broken


def tables(info: BagInfo, names: list[str], sink: Callable[[str], Sink]) -> dict[str, int]:
    """The table of each topic named (full names, all in the bag), read in one pass and handed to
    ``sink(topic)`` batch by batch; a loop topic with a message of another layout (another
    publisher's) is read again, field by field. Returns each table's rows."""
    kinds = {t.name: t.type_name for t in info.topics}
    builders = {name: _builder(name, kinds[name], True) for name in names}
    sinks = {name: sink(name) for name in names}
    rows = dict.fromkeys(names, 0)
    try:
        again = _pass(info, builders, sinks, rows)
        if again:
            _pass(info, {name: _builder(name, kinds[name], False) for name in sorted(again)}, sinks, rows)
    finally:
        for s in sinks.values():
            s.close()
    return rows
