"""CDR (little-endian, XCDR1) encoding and decoding of sensor_msgs/JointState and
rosgraph_msgs/Clock, and the canonical encoding of rcl_interfaces/ParameterEvent.

rclpy turns every received message into Python objects (~15 µs for a JointState, three
nested constructors); the loop's nodes instead take raw delivery and decode with
:class:`JointStateLayout` (~0.5 µs when the names are the expected ones), and publish
the bytes it encodes.
The byte layout is the one rmw_fastrtps produces; tests/unit/test_cdr.py checks both directions
against rclpy's own serialization.
"""
from __future__ import annotations

import re
import struct
from typing import NamedTuple

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE
NS_PER_S = 1_000_000_000
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


def encode_clock(ns: int) -> bytes:
    """A rosgraph_msgs/Clock for time ``ns`` [ns] (its one field, a builtin_interfaces/Time)."""
    return ENCAPSULATION + _STAMP.pack(*divmod(ns, NS_PER_S))


CLOCK_KIND = "rosgraph_msgs/Clock"
"""A /clock message's value in the in-process hand-off: its time [ns] (rig_common.handoff)."""


def read_clock(raw: bytes) -> int | None:
    """The time [ns] of a serialized rosgraph_msgs/Clock; None if the bytes are not one."""
    if len(raw) != 4 + _STAMP.size or raw[:2] != b"\x00\x01":
        return None
    sec, nanosec = _STAMP.unpack_from(raw, 4)
    return sec * NS_PER_S + nanosec


class DecodedJointState(NamedTuple):
    stamp_ns: int
    names: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


def _pad(offset: int, alignment: int) -> int:
    return (-offset) % alignment


class JointStateLayout:
    """The serialized form of a JointState with fixed names and one filled field
    ("position", "velocity" or "effort"), the others empty, frame_id empty.

    :meth:`read` recognises that form with one compiled pattern, padding bytes excepted:
    serializers leave them uninitialised."""

    def __init__(self, names: tuple[str, ...], field: str) -> None:
        if field not in ("position", "velocity", "effort"):
            raise ValueError(f"unknown JointState field {field!r}")
        self.kind = ("sensor_msgs/JointState", tuple(names), field)
        """What a (stamp, values) pair of this layout is: the in-process hand-off passes such values
        between a writer and a reader of the same kind (rig_common.handoff)."""
        self._n = len(names)
        self._values = struct.Struct(f"<{self._n}d")
        filled = ("position", "velocity", "effort").index(field)
        # (bytes, significant) runs of the payload after the stamp; values are a None run
        runs: list[tuple[bytes | None, bool]] = []
        offset = 8

        def put(data: bytes, significant: bool = True) -> None:
            nonlocal offset
            runs.append((data, significant))
            offset += len(data)

        def align(alignment: int) -> None:
            put(b"\x00" * _pad(offset, alignment), significant=False)

        put(_U32.pack(1) + b"\x00")  # frame_id ""
        align(4)
        put(_U32.pack(self._n))
        for name in names:
            align(4)
            data = name.encode() + b"\x00"
            put(_U32.pack(len(data)) + data)
        for i in range(3):
            count = self._n if i == filled else 0
            align(4)
            put(_U32.pack(count))
            if count:
                align(8)
                self._values_at = 4 + offset
                runs.append((None, True))
                offset += 8 * count
        self._runs = runs
        self._pattern = re.compile(self._pattern_bytes(), re.DOTALL)
        split = next((i for i, (data, _) in enumerate(runs) if data is None), len(runs))
        self._before = b"".join(data for data, _ in runs[:split])
        self._after = b"".join(data for data, _ in runs[split + 1:])

    def _pattern_bytes(self) -> bytes:
        parts = [b"\x00\x01..", b"." * 8]
        for data, significant in self._runs:
            if data is None:
                parts.append(b"." * (8 * self._n))
            elif significant:
                parts.append(re.escape(data))
            else:
                parts.append(b"." * len(data))
        return b"".join(parts)

    def encode(self, stamp_ns: int, values) -> bytes:
        sec, nanosec = divmod(stamp_ns, NS_PER_S)
        return b"".join((ENCAPSULATION, _STAMP.pack(sec, nanosec), self._before, self._values.pack(*values),
                         self._after))

    def encode_value(self, value: tuple[int, tuple[float, ...]]) -> bytes:
        """:meth:`encode` of a (stamp [ns], values) pair."""
        return self.encode(*value)

    def read(self, raw: bytes) -> tuple[int, tuple[float, ...]] | None:
        """(stamp [ns], values) when ``raw`` has exactly this layout's names and field; None
        otherwise (:func:`decode_joint_state` tells what it holds)."""
        if self._pattern.match(raw) is None:
            return None
        sec, nanosec = _STAMP.unpack_from(raw, 4)
        return sec * NS_PER_S + nanosec, (self._values.unpack_from(raw, self._values_at) if self._n else ())


def decode_joint_state(raw: bytes) -> DecodedJointState:
    """Parse a serialized JointState; ValueError if the bytes are not one."""
    if raw[:2] != b"\x00\x01" or len(raw) < 16:
        raise ValueError("not a little-endian CDR JointState")
    data = memoryview(raw)[4:]
    try:
        sec, nanosec = _STAMP.unpack_from(data, 0)
        offset = 8
        (n,) = _U32.unpack_from(data, offset)
        offset += 4 + n  # frame_id, ignored
        offset += _pad(offset, 4)
        (count,) = _U32.unpack_from(data, offset)
        offset += 4
        names = []
        for _ in range(count):
            offset += _pad(offset, 4)
            (n,) = _U32.unpack_from(data, offset)
            names.append(bytes(data[offset + 4:offset + 3 + n]).decode())
            offset += 4 + n
        arrays = []
        for _ in range(3):
            offset += _pad(offset, 4)
            (n,) = _U32.unpack_from(data, offset)
            offset += 4
            if n:
                offset += _pad(offset, 8)
                arrays.append(struct.unpack_from(f"<{n}d", data, offset))
                offset += 8 * n
            else:
                arrays.append(())
    except (struct.error, UnicodeDecodeError) as error:
        raise ValueError(f"malformed JointState: {error}") from None
    return DecodedJointState(sec * NS_PER_S + nanosec, tuple(names), *arrays)


class _Writer:
    """Canonical CDR: each primitive at its natural alignment from the payload's start, padding
    zero, nothing after the last field."""

    def __init__(self) -> None:
        self.data = bytearray()

    def put(self, fmt: str, *values) -> None:
        size = struct.calcsize("<" + fmt[-1])
        self.data += bytes(_pad(len(self.data), size))
        self.data += struct.pack("<" + fmt, *values)

    def string(self, text: str) -> None:
        raw = text.encode() + b"\x00"
        self.put("I", len(raw))
        self.data += raw

    def sequence(self, fmt: str, values) -> None:
        self.put("I", len(values))
        if values:
            self.put(f"{len(values)}{fmt}", *values)


def _parameter_value(w: _Writer, v) -> None:
    """rcl_interfaces/ParameterValue, its fields in the order of its .msg."""
    w.put("B", v.type)
    w.put("?", v.bool_value)
    w.put("q", v.integer_value)
    w.put("d", v.double_value)
    w.string(v.string_value)
    w.sequence("B", [b if isinstance(b, int) else b[0] for b in v.byte_array_value])
    w.sequence("?", list(v.bool_array_value))
    w.sequence("q", list(v.integer_array_value))
    w.sequence("d", list(v.double_array_value))
    w.put("I", len(v.string_array_value))
    for text in v.string_array_value:
        w.string(text)


def encode_parameter_event(event) -> bytes:
    """An rcl_interfaces/ParameterEvent (any object with its fields) as canonical CDR: what a
    strict reader expects to the byte, which rclpy's serialize_message is not (its buffer runs
    past the message, with bytes of no meaning: 168 for a message of 148)."""
    w = _Writer()
    w.put("iI", event.stamp.sec, event.stamp.nanosec)
    w.string(event.node)
    for parameters in (event.new_parameters, event.changed_parameters, event.deleted_parameters):
        w.put("I", len(parameters))
        for parameter in parameters:
            w.string(parameter.name)
            _parameter_value(w, parameter.value)
    return ENCAPSULATION + bytes(w.data)
