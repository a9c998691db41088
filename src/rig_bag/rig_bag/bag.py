"""Writing a rosbag2-compatible bag: a directory with its MCAP files and their metadata.yaml.

Each MCAP file follows the `ros2` profile as rosbag2_storage_mcap writes it (one Schema per
message type, encoding `ros2msg`, with the full definition text; channels with message
encoding `cdr` and metadata `offered_qos_profiles` and `topic_type_hash`), chunked with
message indexes and a summary, its chunks compressed as the storage preset says (PRESETS).
A bag is split, as rosbag2's SequentialWriter splits it, into files named
``<directory name>_<index>.mcap`` once a file reaches ``max_bag_size`` bytes or spans
``max_bag_duration`` seconds. `metadata.yaml` follows rosbag2's version-9 schema (every file with
its start, duration and count) and is written from the same counts and times, so that the two
always agree.
"""
from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import yaml
from mcap.writer import CompressionType, Writer
from rclpy.qos import QoSProfile

from . import definitions
from .qos import qos_list, qos_yaml
from .storage import DEFAULT_PRESET, PRESETS

LIBRARY = "rig_bag (mcap python writer)"
METADATA_FILE = "metadata.yaml"
CHUNK_SIZE = 1024 * 1024
"""[bytes] A chunk is also closed by :meth:`BagWriter.flush`, which the recorder calls on a timer."""
COMPRESSION = dict(zip(PRESETS, (CompressionType.NONE, CompressionType.LZ4, CompressionType.ZSTD), strict=True))
"""Each storage preset's chunk compression (the mcap writer compresses zstd at zstandard's level 3)."""
SIZE_CHECK_EVERY = 256
"""Messages between two looks at the open file's size (the split by size)."""


class BagError(ValueError):
    """A bag that cannot be written (or read) as asked."""


@dataclass(frozen=True)
class TopicInfo:
    """A recorded topic: its resolved name, message type ("pkg/msg/Type"), the full ros2msg
    definition, the offered QoS profiles (rosbag2's version-9 YAML nodes) and the type hash."""

    name: str
    type_name: str
    definition: str
    qos_profiles: tuple
    type_hash: str

    @classmethod
    def of(cls, name: str, type_name: str, qos: QoSProfile) -> "TopicInfo":
        """A topic of an installed type, offered with ``qos``."""
        return cls(name, type_name, definitions.message_definition(type_name), tuple(qos_list([qos])),
                   definitions.type_hash(type_name))


@dataclass
class _Channel:
    info: TopicInfo
    channel_id: int
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None

    def add(self, log_time_ns: int) -> None:
        self.count += 1
        if self.first_ns is None:
            self.first_ns = log_time_ns
        self.last_ns = log_time_ns


@dataclass(frozen=True)
class FileStats:
    """One finished file of a bag: its name, first log time, span and message count."""

    path: str
    start_ns: int
    duration_ns: int
    message_count: int


def file_name(directory: Path, index: int) -> str:
    """rosbag2's name of a bag's ``index``-th file (rosbag2_cpp, format_storage_uri)."""
    return f"{Path(directory).name}_{index}.mcap"


def preset_compression(preset: str) -> CompressionType:
    try:
        return COMPRESSION[preset]
    except KeyError:
        raise BagError(f"storage preset {preset!r}: one of {', '.join(PRESETS)}") from None


@dataclass
class BagWriter:
    """Writes one bag directory. ``write`` takes the serialized message as it arrived; a message
    that finds the open file full (``max_bag_size`` bytes, 0: no limit) or spanning
    ``max_bag_duration_s`` (0: no limit) goes into a new file, which ``on_new_file`` is told of
    first, with that message's log time (the recorder writes the nodes' parameters there)."""

    directory: Path
    topics: list[TopicInfo]
    preset: str = DEFAULT_PRESET
    max_bag_size: int = 0
    max_bag_duration_s: float = 0
    on_new_file: Callable[[int], None] | None = None
    _channels: dict[str, _Channel] = field(default_factory=dict, init=False)

    def __post_init__(self) -> None:
        self.directory = Path(self.directory)
        self._compression = preset_compression(self.preset)
        if self.max_bag_size < 0 or self.max_bag_duration_s < 0:
            raise BagError("max_bag_size and max_bag_duration must be >= 0 (0: no split)")
        if self.directory.exists() and any(self.directory.iterdir()):
            raise BagError(f"{self.directory} exists and is not empty; choose a new bag directory")
        self.directory.mkdir(parents=True, exist_ok=True)
        self.files: list[FileStats] = []
        """The finished files."""
        self._duration_ns = int(self.max_bag_duration_s * 1e9)
        self._splits = bool(self._duration_ns or self.max_bag_size)
        self._closed = False
        self._open_file()

    def _open_file(self) -> None:
        self.file_name = file_name(self.directory, len(self.files))
        self._stream = open(self.directory / self.file_name, "wb")
        self._writer = Writer(self._stream, chunk_size=CHUNK_SIZE, compression=self._compression)
        self._writer.start(profile="ros2", library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._file_channels: dict[str, _Channel] = {}
        for info in self.topics:
            self._register(info)
        self._file_start: int | None = None
        self._unchecked = 0
        self._on_disk = self._open_chunk_bytes = 0
        """The file's size when last looked at, and the message bytes added since it last grew
        (what the open chunk holds, uncompressed): its size counts them before they reach the
        file, so that a split by size does not wait for the recorder's wall-clock flushes."""

    def _register(self, info: TopicInfo) -> None:
        """The topic's schema (once a type) and channel in the open file."""
        if info.type_name not in self._schemas:
            self._schemas[info.type_name] = self._writer.register_schema(
                name=info.type_name, encoding="ros2msg", data=info.definition.encode())
        channel_id = self._writer.register_channel(
            topic=info.name, message_encoding="cdr", schema_id=self._schemas[info.type_name],
            metadata={"offered_qos_profiles": qos_yaml(list(info.qos_profiles)), "topic_type_hash": info.type_hash})
        self._file_channels[info.name] = _Channel(info, channel_id)
        self._channels.setdefault(info.name, _Channel(info, channel_id))

    def add_topic(self, info: TopicInfo) -> None:
        """One more topic, from the open file on (`rig bag recover` meets them as it reads)."""
        self.topics.append(info)
        self._register(info)

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        if self._file_start is None:
            self._file_start = log_time_ns
        elif self._splits and self._split_due(log_time_ns):
            self.split()
            self._file_start = log_time_ns
            if self.on_new_file is not None:
                self.on_new_file(log_time_ns)
        channel, in_file = self._channels[topic], self._file_channels[topic]
        self._open_chunk_bytes += len(data)
        self._writer.add_message(channel_id=in_file.channel_id, log_time=log_time_ns, data=data,
                                 publish_time=publish_time_ns, sequence=channel.count)
        channel.add(log_time_ns)
        in_file.add(log_time_ns)

    def _split_due(self, log_time_ns: int) -> bool:
        if self._duration_ns and log_time_ns - self._file_start >= self._duration_ns:
            return True
        if self.max_bag_size:
            self._unchecked += 1
            if self._unchecked >= SIZE_CHECK_EVERY:
                self._unchecked = 0
                if self._stream.tell() != self._on_disk:  # a chunk reached the file
                    self._on_disk, self._open_chunk_bytes = self._stream.tell(), 0
                return self._on_disk + self._open_chunk_bytes >= self.max_bag_size
        return False

    def split(self) -> None:
        """Finish the open file and start the next one; metadata.yaml lists the finished files, so
        that a reader of a bag still being recorded reads those."""
        self._finish_file()
        write_metadata_file(self.directory, bag_metadata(self.files, list(self._channels.values())))
        self._open_file()

    def flush(self) -> None:
        """Close the open chunk and hand everything to the OS: a crash after this loses nothing
        written before it (`rig bag recover` rebuilds the index)."""
        self._writer.flush()

    def counts(self) -> dict[str, int]:
        return {name: c.count for name, c in self._channels.items()}

    @property
    def closed(self) -> bool:
        return self._closed

    def _finish_file(self) -> None:
        channels = list(self._file_channels.values())
        self.files.append(_file_stats(self.file_name, channels))
        # rosbag2_storage_mcap also embeds the metadata, as a Metadata record "rosbag2"
        info = bag_metadata(self.files, list(self._channels.values()))
        self._writer.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(info, sort_keys=False)})
        self._writer.finish()
        self._stream.close()

    def close(self) -> Path:
        """Finish the open MCAP file (summary, footer) and write metadata.yaml; returns the directory."""
        if not self._closed:
            self._closed = True
            self._finish_file()
            write_metadata_file(self.directory, bag_metadata(self.files, list(self._channels.values())))
        return self.directory


def _file_stats(name: str, channels: list[_Channel]) -> FileStats:
    firsts = [c.first_ns for c in channels if c.first_ns is not None]
    lasts = [c.last_ns for c in channels if c.last_ns is not None]
    start = min(firsts) if firsts else 0
    return FileStats(name, start, (max(lasts) - start) if lasts else 0, sum(c.count for c in channels))


def bag_metadata(files: list[FileStats], channels: list[_Channel]) -> dict:
    """rosbag2's BagMetadata (version 9) for these MCAP files, with these channels' totals."""
    whole = _file_stats("", channels)
    info = {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": whole.duration_ns},
        "starting_time": {"nanoseconds_since_epoch": whole.start_ns},
        "message_count": whole.message_count,
        "topics_with_message_count": [
            {"topic_metadata": {"name": c.info.name, "type": c.info.type_name, "serialization_format": "cdr",
                                "offered_qos_profiles": list(c.info.qos_profiles),
                                "type_description_hash": c.info.type_hash},
             "message_count": c.count} for c in channels],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [{"path": f.path, "starting_time": {"nanoseconds_since_epoch": f.start_ns},
                   "duration": {"nanoseconds": f.duration_ns}, "message_count": f.message_count} for f in files],
        "custom_data": None,
        "ros_distro": "jazzy",
    }
    return info


def write_metadata_file(directory: Path, info: dict) -> None:
    """metadata.yaml, replaced atomically."""
    tmp = directory / (METADATA_FILE + ".tmp")
    tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
    shutil.move(tmp, directory / METADATA_FILE)
