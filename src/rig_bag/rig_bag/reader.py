"""Reading, checking and recovering the bags that :mod:`rig_bag.bag` writes (and rosbag2's).

Every problem is a :class:`BagError` with one line that names it: not a bag, no metadata,
an unfinished or damaged MCAP, a profile other than ros2, a foreign encoding.
"""
from __future__ import annotations

from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Iterable, Iterator, TypeVar

import yaml
from mcap.reader import make_reader
from mcap.records import Channel, Header, Message, Schema
from mcap.stream_reader import StreamReader

from .bag import METADATA_FILE, BagError, BagWriter, TopicInfo

MAGIC = b"\x89MCAP0\r\n"
CHUNK_COMPRESSIONS = {"": "none", "lz4": "lz4", "zstd": "zstd"}
"""The chunk compressions the mcap reader decompresses: a chunk record's name for each."""
READS = ", ".join(CHUNK_COMPRESSIONS.values())
PROGRESS_EVERY = 10_000
"""Messages read between two calls of the progress callback (:func:`reporting`)."""
_progress: ContextVar[Callable[[int, int], None] | None] = ContextVar("bag_progress", default=None)
T = TypeVar("T")


@contextmanager
def reporting(progress: Callable[[int, int], None]) -> Iterator[None]:
    """Within the block, every pass over a bag's messages (:func:`read_info`'s check of each
    file, :func:`iter_messages`) calls ``progress(messages read, messages of the pass)`` every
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
    files: tuple[Path, ...]
    """The bag's MCAP files that are there, in order (a split bag has several)."""
    start_ns: int
    end_ns: int
    topics: list[TopicSummary]
    missing: tuple[Path, ...] = ()
    """Files metadata.yaml lists that are not there: the bag is read without them."""

    @property
    def mcap(self) -> Path:
        """The first file."""
        return self.files[0]

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics)


def _metadata(meta: Path) -> dict:
    try:
        info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        files = list(info["relative_file_paths"])
    except (yaml.YAMLError, KeyError, TypeError) as error:
        raise BagError(f"{meta}: not a rosbag2 metadata file ({type(error).__name__})") from None
    if not files:
        raise BagError(f"{meta}: lists no files")
    compression = (info.get("compression_format") or "", info.get("compression_mode") or "")
    if any(c.lower() not in ("", "none") for c in compression):
        raise BagError(f"{meta}: compression_format {compression[0]!r}, compression_mode {compression[1]!r}: "
                       "rosbag2's file or message compression, which rig does not read (it reads MCAP chunks "
                       f"compressed with {READS})")
    return info


def _index(mcap: Path) -> tuple[int, str]:
    """A split file's place in its bag: the number after the last underscore (rosbag2's names)."""
    number = mcap.stem.rpartition("_")[2]
    return (int(number), mcap.name) if number.isdigit() else (-1, mcap.name)


def bag_files(path: Path) -> tuple[list[Path], list[Path]]:
    """The MCAP files of a bag directory in order of their index: those metadata.yaml lists and any
    other .mcap in it (the open file of a split recording that was killed: metadata.yaml lists the
    files finished before it), or the file itself; and the listed ones that are missing."""
    if path.is_file():
        return [path], []
    if not path.is_dir():
        raise BagError(f"{path}: no such bag (neither a bag directory nor an .mcap file)")
    meta = path / METADATA_FILE
    found = set(path.glob("*.mcap"))
    if meta.is_file():
        listed = [path / Path(name).name for name in _metadata(meta)["relative_file_paths"]]
        missing = [f for f in listed if not f.is_file()]
        if not found:
            raise BagError(f"{meta}: lists {', '.join(f.name for f in listed)}, and none of them is there")
        return sorted(found, key=_index), missing
    if not found:
        raise BagError(f"{path}: no metadata.yaml and no .mcap file")
    return sorted(found, key=_index), []


def _check_header(mcap: Path) -> None:
    with open(mcap, "rb") as f:
        head = f.read(len(MAGIC))
    if head != MAGIC:
        raise BagError(f"{mcap}: not an MCAP file (bad magic bytes)")


def _damaged(mcap: Path, error: Exception) -> BagError:
    return BagError(f"{mcap}: damaged MCAP ({type(error).__name__}); try `rig bag recover`")


def _qos_of(mcap: Path, channel: Channel) -> list:
    try:
        return yaml.safe_load(channel.metadata.get("offered_qos_profiles", "[]")) or []
    except yaml.YAMLError:
        raise BagError(f"{mcap}: channel {channel.topic} has unreadable offered_qos_profiles") from None


def _ros2_channel(mcap: Path, channel: Channel, schema: Schema | None) -> None:
    if channel.message_encoding != "cdr" or schema is None or schema.encoding != "ros2msg":
        raise BagError(f"{mcap}: channel {channel.topic} is not ROS 2 CDR with a ros2msg schema")


def _file_info(mcap: Path, verify: bool) -> tuple[int, int, list[TopicSummary]]:
    """One file's log-time span and topics (counts, and with ``verify`` their spans)."""
    _check_header(mcap)
    try:
        with open(mcap, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            header = reader.get_header()
            summary = reader.get_summary()
    except Exception as error:  # a damaged file can fail the parser anywhere
        raise _damaged(mcap, error) from None
    if header.profile != "ros2":
        raise BagError(f"{mcap}: MCAP profile {header.profile!r}, not a ROS 2 bag (profile 'ros2')")
    if summary is None or summary.statistics is None:
        raise BagError(f"{mcap}: unfinished MCAP (no summary); run `rig bag recover {mcap.parent} NEW_BAG`")
    unknown = sorted({c.compression for c in summary.chunk_indexes} - set(CHUNK_COMPRESSIONS))
    if unknown:
        raise BagError(f"{mcap}: chunks compressed with {', '.join(map(repr, unknown))}, which this reader "
                       f"does not decompress (it reads {READS})")
    spans: dict[int, tuple[int, int]] = {}
    if verify:
        try:
            with open(mcap, "rb") as f:
                messages = make_reader(f, validate_crcs=True).iter_messages()
                for _, channel, message in _counted(messages, summary.statistics.message_count):
                    first, last = spans.get(channel.id, (message.log_time, message.log_time))
                    spans[channel.id] = (min(first, message.log_time), max(last, message.log_time))
        except Exception as error:
            raise _damaged(mcap, error) from None
    topics = []
    for channel in summary.channels.values():
        schema = summary.schemas.get(channel.schema_id)
        _ros2_channel(mcap, channel, schema)
        topics.append(TopicSummary(channel.topic, schema.name,
                                   summary.statistics.channel_message_counts.get(channel.id, 0), _qos_of(mcap, channel),
                                   channel.metadata.get("topic_type_hash", ""), *spans.get(channel.id, (None, None))))
    stats = summary.statistics
    return stats.message_start_time, stats.message_end_time, topics


def _merged(a: TopicSummary, b: TopicSummary) -> TopicSummary:
    """One topic over two files."""
    firsts = [t for t in (a.first_ns, b.first_ns) if t is not None]
    lasts = [t for t in (a.last_ns, b.last_ns) if t is not None]
    return replace(a, count=a.count + b.count, first_ns=min(firsts, default=None), last_ns=max(lasts, default=None))


def read_info(path: Path, verify: bool = True) -> BagInfo:
    """The bag's topics, counts and time span over all its files, from their MCAP summaries;
    BagError if a file is not a complete ros2 MCAP bag. ``verify`` also reads every chunk once, so
    that its CRC catches damage before anything acts on the bag, and notes each topic's first and
    last log time. A file that metadata.yaml lists and that is missing is left out (``missing``)."""
    path = Path(path)
    files, missing = bag_files(path)
    topics: dict[str, TopicSummary] = {}
    starts, ends = [], []
    for mcap in files:
        start, end, found = _file_info(mcap, verify)
        if any(t.count for t in found):
            starts.append(start)
            ends.append(end)
        for topic in found:
            known = topics.get(topic.name)
            if known is not None and known.type_name != topic.type_name:
                raise BagError(f"{mcap}: {topic.name} is {topic.type_name} here, {known.type_name} in {files[0].name}")
            topics[topic.name] = topic if known is None else _merged(known, topic)
    return BagInfo(path, tuple(files), min(starts, default=0), max(ends, default=0), list(topics.values()),
                   tuple(missing))


def iter_messages(info: BagInfo, topics: list[str] | None = None) -> Iterator[tuple[Channel, Schema, Message]]:
    """(channel, schema, message) in log-time order from a bag :func:`read_info` has checked, file
    after file (a split bag's files follow each other in time); each chunk's CRC is checked as it
    is read, one chunk at a time."""
    total = sum(t.count for t in info.topics if topics is None or t.name in topics)
    yield from _counted(_messages(info, topics), total)


def _messages(info: BagInfo, topics: list[str] | None) -> Iterator[tuple[Channel, Schema, Message]]:
    for mcap in info.files:
        with open(mcap, "rb") as f:
            try:
                reader = make_reader(f, validate_crcs=True)
                for schema, channel, message in reader.iter_messages(topics=topics, log_time_order=True):
                    yield channel, schema, message
            except Exception as error:  # a damaged file can fail the parser anywhere
                raise _damaged(mcap, error) from None


def select(info: BagInfo, topics) -> list[TopicSummary]:
    """The bag's topics that ``topics`` names (a leading / optional; none: all of them), in the bag's
    order; BagError naming any that the bag lacks (`--topics` of `rig bag play` and `rig bag export`)."""
    names = {t if t.startswith("/") else "/" + t for t in topics}
    unknown = names - {t.name for t in info.topics}
    if unknown:
        raise BagError(f"--topics: not in the bag: {sorted(unknown)}; it has {[t.name for t in info.topics]}")
    return [t for t in info.topics if not names or t.name in names]


def _surviving(mcap: Path) -> Iterator[Schema | Channel | Message]:
    """The schema, channel and message records of one file up to its first damaged or missing
    byte: every whole chunk before a truncated or damaged one."""
    with open(mcap, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False, validate_crcs=True).records:
                if isinstance(record, Header) and record.profile != "ros2":
                    raise BagError(f"{mcap}: MCAP profile {record.profile!r}, not a ROS 2 bag (profile 'ros2')")
                if isinstance(record, (Schema, Channel, Message)):
                    yield record
        except BagError:
            raise
        except Exception:  # the first damaged or missing byte: the end of what survived
            return


def _topic_info(mcap: Path, channel: Channel, schema: Schema | None) -> TopicInfo:
    _ros2_channel(mcap, channel, schema)
    return TopicInfo(channel.topic, schema.name, schema.data.decode(), tuple(_qos_of(mcap, channel)),
                     channel.metadata.get("topic_type_hash", ""))


def recover(source: Path, target: Path) -> BagInfo:
    """Rebuild a complete, indexed bag at ``target`` from what an interrupted recording left: of
    each of its files, every whole record up to the first damaged or missing byte, one file of
    ``target`` for each (a split bag stays split as it was), streamed, each message written as read."""
    source, target = Path(source), Path(target)
    files, _ = bag_files(source)
    if target.resolve() == source.resolve() or any(target.resolve() == f.resolve() for f in files):
        raise BagError("recover writes a new bag: OUT must differ from IN")
    for mcap in files:
        _check_header(mcap)
    writer: BagWriter | None = None
    for mcap in files:
        schemas: dict[int, Schema] = {}
        names: dict[int, str] = {}
        if writer is not None:
            writer.split()
        for record in _surviving(mcap):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                info = _topic_info(mcap, record, schemas.get(record.schema_id))
                writer = BagWriter(target, []) if writer is None else writer
                if info.name not in writer.counts():
                    writer.add_topic(info)
                names[record.id] = info.name
            elif record.channel_id in names:
                writer.write(names[record.channel_id], record.data, record.log_time, record.publish_time)
    if writer is None:
        raise BagError(f"{source}: nothing recoverable (no channel records)")
    writer.close()
    return read_info(target)
