"""Reading, checking and recovering the bags that :mod:`rig_bag.bag` writes (and rosbag2's).

Every problem is a :class:`BagError` with one line that names it: not a bag, no metadata,
an unfinished or damaged MCAP, a profile other than ros2, a foreign encoding.
"""
from __future__ import annotations

from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Iterator, TypeVar

import yaml
from mcap.reader import make_reader
from mcap.records import Channel, Header, Message, Schema
from mcap.stream_reader import StreamReader

from .bag import METADATA_FILE, BagError, BagWriter, TopicInfo

T = TypeVar("T")

MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class TopicSummary:
    name: str
    type_name: str
    count: int
    qos_profiles: list
    type_hash: str
    first_ns: int | None = None
    """Log time of the topic's first message [ns] (None unless :func:`read_info` verified the bag)."""
    last_ns: int | None = None
    """Log time of its last message [ns] (likewise)."""

    @property
    def rate_hz(self) -> float | None:
        """Messages per second over the topic's own span, (count − 1) / (last − first log time): a
        topic that starts late or stops early is not diluted by the bag's span. None for fewer than
        two messages, a zero span or an unverified bag."""
        if self.first_ns is None or self.last_ns is None or self.count < 2 or self.last_ns <= self.first_ns:
            return None
        return (self.count - 1) / ((self.last_ns - self.first_ns) / 1e9)


@dataclass(frozen=True)
class BagInfo:
    path: Path
    mcap: Path
    start_ns: int
    end_ns: int
    topics: list[TopicSummary]

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics)


def _mcap_path(path: Path) -> Path:
    """The .mcap of a bag directory (from its metadata.yaml), or the file itself."""
    if path.is_file():
        return path
    if not path.is_dir():
        raise BagError(f"{path}: no such bag (neither a bag directory nor an .mcap file)")
    meta = path / METADATA_FILE
    if meta.is_file():
        try:
            files = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]["relative_file_paths"]
        except (yaml.YAMLError, KeyError, TypeError) as error:
            raise BagError(f"{meta}: not a rosbag2 metadata file ({type(error).__name__})") from None
        if not files:
            raise BagError(f"{meta}: lists no files")
        return path / files[0]
    found = sorted(path.glob("*.mcap"))
    if not found:
        raise BagError(f"{path}: no metadata.yaml and no .mcap file")
    return found[0]


def _check_header(mcap: Path) -> None:
    with open(mcap, "rb") as f:
        head = f.read(len(MAGIC))
    if head != MAGIC:
        raise BagError(f"{mcap}: not an MCAP file (bad magic bytes)")


PROGRESS_EVERY = 10_000
"""Messages read between two calls of the progress callback (:func:`reporting`)."""
_progress: ContextVar[Callable[[int, int], None] | None] = ContextVar("bag_progress", default=None)


@contextmanager
def reporting(progress: Callable[[int, int], None]) -> Iterator[None]:
    """Within the block, every pass over a bag's messages (:func:`read_info`'s check,
    :func:`iter_messages`) calls ``progress(messages read, messages of the pass)`` every
    PROGRESS_EVERY messages and at its end: a big bag's progress, counted in messages."""
    token = _progress.set(progress)
    try:
        yield
    finally:
        _progress.reset(token)


def _counted(messages: Iterable[T], total: int) -> Iterator[T]:
    """``messages``, reporting their count to the block's progress callback, if any."""
    progress = _progress.get()
    if progress is None:
        yield from messages
        return
    done = 0
    for message in messages:
        yield message
        done += 1
        if done % PROGRESS_EVERY == 0:
            progress(done, total)
    progress(done, total)


def read_info(path: Path, verify: bool = True) -> BagInfo:
    """The bag's topics, counts and time span, from the MCAP summary; BagError if it is not a
    complete ros2 MCAP bag. ``verify`` also reads every chunk once, so that its CRC catches
    damage before anything acts on the bag, and notes each topic's first and last log time."""
    path = Path(path)
    mcap = _mcap_path(path)
    if not mcap.is_file():
        raise BagError(f"{mcap}: listed in metadata.yaml but missing")
    _check_header(mcap)
    try:
        with open(mcap, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            header = reader.get_header()
            summary = reader.get_summary()
            spans: dict[int, tuple[int, int]] = {}
            if verify and header.profile == "ros2" and summary is not None:
                for _, channel, message in _counted(reader.iter_messages(), summary.statistics.message_count):
                    first, last = spans.get(channel.id, (message.log_time, message.log_time))
                    spans[channel.id] = (min(first, message.log_time), max(last, message.log_time))
    except Exception as error:  # a damaged file can fail the parser anywhere
        raise BagError(f"{mcap}: damaged MCAP ({type(error).__name__}); try `rig bag recover`") from None
    if header.profile != "ros2":
        raise BagError(f"{mcap}: MCAP profile {header.profile!r}, not a ROS 2 bag (profile 'ros2')")
    if summary is None or summary.statistics is None:
        raise BagError(f"{mcap}: unfinished MCAP (no summary); run `rig bag recover {path} NEW_BAG`")
    topics = []
    for channel in summary.channels.values():
        schema = summary.schemas.get(channel.schema_id)
        if channel.message_encoding != "cdr" or schema is None or schema.encoding != "ros2msg":
            raise BagError(f"{mcap}: channel {channel.topic} is not ROS 2 CDR with a ros2msg schema")
        try:
            qos = yaml.safe_load(channel.metadata.get("offered_qos_profiles", "[]")) or []
        except yaml.YAMLError:
            raise BagError(f"{mcap}: channel {channel.topic} has unreadable offered_qos_profiles") from None
        topics.append(TopicSummary(channel.topic, schema.name,
                                   summary.statistics.channel_message_counts.get(channel.id, 0), qos,
                                   channel.metadata.get("topic_type_hash", ""), *spans.get(channel.id, (None, None))))
    stats = summary.statistics
    return BagInfo(path, mcap, stats.message_start_time, stats.message_end_time, topics)


def iter_messages(info: BagInfo, topics: list[str] | None = None) -> Iterator[tuple[Channel, Schema, Message]]:
    """(channel, schema, message) in log-time order from a bag :func:`read_info` has checked;
    each chunk's CRC is checked as it is read."""
    with open(info.mcap, "rb") as f:
        try:
            reader = make_reader(f, validate_crcs=True)
            total = sum(t.count for t in info.topics if topics is None or t.name in topics)
            for schema, channel, message in _counted(reader.iter_messages(topics=topics, log_time_order=True), total):
                yield channel, schema, message
        except Exception as error:  # a damaged file can fail the parser anywhere
            raise BagError(f"{info.mcap}: damaged MCAP ({type(error).__name__}); try `rig bag recover`") from None


def select(info: BagInfo, topics) -> list[TopicSummary]:
    """The bag's topics that ``topics`` names (a leading / optional; none: all of them), in the bag's
    order; BagError naming any that the bag lacks (`--topics` of `rig bag play` and `rig bag export`)."""
    names = {t if t.startswith("/") else "/" + t for t in topics}
    unknown = names - {t.name for t in info.topics}
    if unknown:
        raise BagError(f"--topics: not in the bag: {sorted(unknown)}; it has {[t.name for t in info.topics]}")
    return [t for t in info.topics if not names or t.name in names]


def recover(source: Path, target: Path) -> BagInfo:
    """Rebuild a complete, indexed bag at ``target`` from what an interrupted recording left:
    every whole record up to the first damaged or missing byte."""
    source, target = Path(source), Path(target)
    mcap = _mcap_path(source)
    if not mcap.is_file():
        raise BagError(f"{mcap}: missing")
    if target.resolve() == source.resolve() or target.resolve() == mcap.resolve():
        raise BagError("recover writes a new bag: OUT must differ from IN")
    _check_header(mcap)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    with open(mcap, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False, validate_crcs=True).records:
                if isinstance(record, Header) and record.profile != "ros2":
                    raise BagError(f"{mcap}: MCAP profile {record.profile!r}, not a ROS 2 bag (profile 'ros2')")
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
        except BagError:
            raise
        except Exception:  # the first damaged or missing byte: the end of what survived
            pass
    if not channels:
        raise BagError(f"{mcap}: nothing recoverable (no channel records)")
    infos = {}
    for cid, channel in channels.items():
        schema = schemas.get(channel.schema_id)
        if schema is None or schema.encoding != "ros2msg" or channel.message_encoding != "cdr":
            raise BagError(f"{mcap}: channel {channel.topic} is not ROS 2 CDR with a ros2msg schema")
        try:
            qos = yaml.safe_load(channel.metadata.get("offered_qos_profiles", "[]")) or []
        except yaml.YAMLError:
            raise BagError(f"{mcap}: channel {channel.topic} has unreadable offered_qos_profiles") from None
        infos[cid] = TopicInfo(channel.topic, schema.name, schema.data.decode(), tuple(qos),
                               channel.metadata.get("topic_type_hash", ""))
    writer = BagWriter(target, list(infos.values()))
    for message in sorted(messages, key=lambda m: m.log_time):
        if message.channel_id in infos:
            writer.write(infos[message.channel_id].name, message.data, message.log_time, message.publish_time)
    writer.close()
    return read_info(target)
