"""rosbag2 (Jazzy) compatible MCAP bags: write raw CDR messages, read them back decoded.

A bag is a folder ``<bag>/`` holding ``<bag>_0.mcap`` and ``metadata.yaml``, laid out as
rosbag2's ``rosbag2_storage_mcap`` plugin writes it (see /work/shared/MCAP.md), so that
``ros2 bag info/play``, Foxglove, mcap-ros2-support and rosbags all accept it.

No rclpy import: the writer takes serialized CDR bytes, the reader decodes with
``mcap_ros2`` from the schema text stored in the bag.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any, Literal, NamedTuple

import yaml
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory

from formation_guidance.errors import BagError
from msgs_py.msg_definitions import (
    message_definition_text,
    split_type_name,
    type_description_hash,
)
from msgs_py.qos import qos_profile_dict
from msgs_py.topics import QosSpec, TopicSpec

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9  # rosbag2 BagMetadata version written by Jazzy
ROS_DISTRO = "jazzy"
PROFILE = "ros2"
STORAGE_IDENTIFIER = "mcap"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
METADATA_RECORD = "rosbag2"
METADATA_KEY = "serialized_metadata"


# ---------------------------------------------------------------------------------------------
# Metadata YAML in rosbag2's key format


def _dump_yaml(data: Any) -> str:
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False)


def offered_qos_profiles_yaml(qos: QosSpec | list[dict[str, Any]]) -> str:
    """The channel metadata value ``offered_qos_profiles``: a YAML list of profiles (one per
    publisher; a QosSpec gives a one-element list)."""
    profiles = [qos_profile_dict(qos)] if isinstance(qos, QosSpec) else qos
    # rosbag2 stores YAML::Dump output, which has no trailing newline.
    return _dump_yaml(profiles).rstrip("\n")


# ---------------------------------------------------------------------------------------------
# Writer


@dataclass(frozen=True)
class TopicSummary:
    """One recorded topic: name, type and how many messages it holds."""

    name: str
    type_name: str
    message_count: int


@dataclass(frozen=True)
class BagSummary:
    """What a bag holds. Times are log (receive) times in ns since the Unix epoch."""

    path: Path
    topics: tuple[TopicSummary, ...]
    message_count: int
    start_ns: int | None
    end_ns: int | None

    @property
    def counts(self) -> dict[str, int]:
        """Message count per topic name."""
        return {t.name: t.message_count for t in self.topics}

    @property
    def types(self) -> dict[str, str]:
        """Message type per topic name."""
        return {t.name: t.type_name for t in self.topics}

    @property
    def duration_ns(self) -> int:
        if self.start_ns is None or self.end_ns is None:
            return 0
        return self.end_ns - self.start_ns


@dataclass
class _Channel:
    spec: TopicSpec
    channel_id: int
    type_hash: str
    offered_qos: list[dict[str, Any]]
    count: int = 0


@dataclass
class _Stats:
    count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    channels: dict[str, _Channel] = field(default_factory=dict)


def _widen(lo: int | None, hi: int | None, t: int) -> tuple[int, int]:
    """Time range [lo, hi] extended to include t."""
    return (t if lo is None else min(lo, t)), (t if hi is None else max(hi, t))


def _library_string() -> str:
    try:
        mcap_version = version("mcap")
    except PackageNotFoundError:  # pragma: no cover - mcap is a hard dependency
        mcap_version = "unknown"
    return f"formation-guidance msgs_py.bag; mcap-python {mcap_version}"


class _FlushedFile:
    """A binary file whose every write reaches the OS at once. The MCAP writer keeps records
    in its chunk and writes each finished chunk (with its indexes) in one call, so a killed
    process loses at most the chunk it was filling (``formation bag recover`` reads the rest)
    and the cost is one system call per chunk."""

    def __init__(self, f: Any) -> None:
        self._f = f

    def write(self, data: bytes) -> int:
        n = self._f.write(data)
        self._f.flush()
        return n

    def tell(self) -> int:
        return self._f.tell()

    def flush(self) -> None:
        self._f.flush()

    def fileno(self) -> int:
        return self._f.fileno()

    def close(self) -> None:
        self._f.close()


class BagWriter:
    """Write a rosbag2 (Jazzy) MCAP bag folder. A context manager; ``close()`` is idempotent.

    ``path`` is the bag folder (created; must not exist or be empty). Messages are raw CDR
    buffers including the 4-byte encapsulation header, as a raw subscription delivers them.
    Safe to use from several threads. From a signal handler, request a stop and close from
    the main flow instead (the recorder node does): closing mid-``write`` is not re-entrant.
    Each finished chunk is flushed to the OS at once, and with ``chunk_period_s`` a chunk is
    finished at least that often (wall s): a SIGKILLed writer loses at most the chunk it was
    filling, and ``bag_tools.recover_bag`` makes a valid bag of the rest.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        compression: Literal["none", "zstd"] = "zstd",
        chunk_size: int = 1024 * 1024,
        custom_data: dict[str, str] | None = None,
        chunk_period_s: float | None = None,
    ) -> None:
        if compression not in ("none", "zstd"):
            raise BagError(f"compression must be 'none' or 'zstd', got {compression!r}")
        if chunk_size <= 0:
            raise BagError(f"chunk_size must be positive, got {chunk_size}")
        self.path = Path(path)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise BagError(f"bag path {str(self.path)!r} already exists and is not empty")
        name = self.path.resolve().name
        if not name:
            raise BagError(f"bag path {str(self.path)!r} has no folder name")
        self.file_name = f"{name}_0.mcap"
        self.mcap_path = self.path / self.file_name
        self._lock = threading.Lock()
        self._stats = _Stats()
        self._schemas: dict[str, int] = {}
        self.custom_data = dict(custom_data) if custom_data else None  # metadata.yaml's
        # Wall s after which a chunk is finished even if not full (None: only when full).
        self.chunk_period_s = chunk_period_s
        self._chunk_wall_s = time.monotonic()
        self._closed = True  # until the file is open: __del__ has nothing to finish
        self._summary: BagSummary | None = None
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            self._stream = _FlushedFile(self.mcap_path.open("wb"))
        except OSError as exc:
            raise BagError(
                f"bag path {str(self.path)!r} cannot be written: {exc.strerror}"
            ) from None
        self._closed = False
        self._writer = Writer(
            self._stream,
            chunk_size=chunk_size,
            compression=CompressionType.ZSTD if compression == "zstd" else CompressionType.NONE,
        )
        self._writer.start(profile=PROFILE, library=_library_string())
        # rosbag2 writes the bag metadata once at open and again at close; readers take the last.
        self._write_metadata_record()

    # -- context manager ----------------------------------------------------------------------

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    # -- topics and messages ------------------------------------------------------------------

    def add_topic(
        self,
        spec: TopicSpec | str,
        type_name: str | None = None,
        qos: QosSpec | None = None,
        offered_qos: list[dict[str, Any]] | None = None,
    ) -> None:
        """Register a topic (a TopicSpec, or name, type_name and optional qos).

        ``offered_qos`` (rosbag2 profile dicts, one per publisher, as ``qos_profile_dict``
        returns) is what gets recorded; by default the spec's QoS. Adding the same topic with
        the same type again is a no-op; a different type is an error.
        """
        if not isinstance(spec, TopicSpec):
            if type_name is None:
                raise BagError(f"add_topic({spec!r}): type_name is required with a topic name")
            spec = TopicSpec(spec, type_name, qos or QosSpec())
        split_type_name(spec.type_name)  # a bad type name fails here, before any write
        with self._lock:
            self._check_open()
            existing = self._stats.channels.get(spec.name)
            if existing is not None:
                if existing.spec.type_name != spec.type_name:
                    raise BagError(
                        f"topic {spec.name!r} already added with type {existing.spec.type_name!r},"
                        f" not {spec.type_name!r}"
                    )
                return
            schema_id = self._schemas.get(spec.type_name)
            if schema_id is None:
                schema_id = self._writer.register_schema(
                    name=spec.type_name,
                    encoding=SCHEMA_ENCODING,
                    data=message_definition_text(spec.type_name).encode("utf-8"),
                )
                self._schemas[spec.type_name] = schema_id
            type_hash = type_description_hash(spec.type_name)
            offered = offered_qos or [qos_profile_dict(spec.qos)]
            channel_id = self._writer.register_channel(
                topic=spec.name,
                message_encoding=MESSAGE_ENCODING,
                schema_id=schema_id,
                metadata={
                    "offered_qos_profiles": offered_qos_profiles_yaml(offered),
                    "topic_type_hash": type_hash,
                },
            )
            self._stats.channels[spec.name] = _Channel(spec, channel_id, type_hash, offered)

    def write(
        self,
        topic: str,
        data: bytes | bytearray | memoryview,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Append one serialized message; ``publish_time_ns`` defaults to ``log_time_ns``."""
        if log_time_ns < 0:
            raise BagError(f"log_time_ns must be >= 0, got {log_time_ns} on {topic!r}")
        publish = log_time_ns if publish_time_ns is None else publish_time_ns
        with self._lock:
            self._check_open()
            channel = self._stats.channels.get(topic)
            if channel is None:
                raise BagError(f"topic {topic!r} was not added to bag {str(self.path)!r}")
            self._writer.add_message(
                channel_id=channel.channel_id,
                log_time=log_time_ns,
                data=bytes(data),
                publish_time=publish,
                sequence=channel.count,
            )
            if self.chunk_period_s is not None:
                now = time.monotonic()
                if now - self._chunk_wall_s >= self.chunk_period_s:
                    self._writer.flush()  # finishes the chunk in progress
                    self._chunk_wall_s = now
            channel.count += 1
            stats = self._stats
            stats.count += 1
            stats.start_ns, stats.end_ns = _widen(stats.start_ns, stats.end_ns, log_time_ns)

    def has_topic(self, topic: str) -> bool:
        with self._lock:
            return topic in self._stats.channels

    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        with self._lock:
            return {name: ch.count for name, ch in self._stats.channels.items()}

    # -- close --------------------------------------------------------------------------------

    def close(self) -> BagSummary:
        """Finish the MCAP file, write metadata.yaml and return what was recorded. Idempotent."""
        with self._lock:
            if self._summary is not None:
                return self._summary
            self._closed = True
            try:
                self._write_metadata_record()
                self._writer.finish()
                self._stream.flush()
                # The recorder closes on SIGINT/SIGTERM; make the bag durable before exiting.
                os.fsync(self._stream.fileno())
            finally:
                self._stream.close()
            text = _dump_yaml({"rosbag2_bagfile_information": self._metadata()})
            tmp = self.path / (METADATA_FILE + ".tmp")
            tmp.write_text(text, encoding="utf-8")
            tmp.replace(self.path / METADATA_FILE)
            self._summary = self._make_summary()
            return self._summary

    def __del__(self) -> None:
        # Best effort for writers never closed explicitly; never raise from a finaliser.
        try:
            if not self._closed:
                self.close()
        except Exception:
            pass

    # -- internals ----------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag {str(self.path)!r} is closed")

    def _write_metadata_record(self) -> None:
        self._writer.add_metadata(
            METADATA_RECORD, {METADATA_KEY: _dump_yaml(self._metadata()).rstrip("\n")}
        )

    def _metadata(self) -> dict[str, Any]:
        """rosbag2 BagMetadata v9 as rosbag2_storage/yaml.hpp encodes it."""
        stats = self._stats
        start = stats.start_ns or 0
        duration = 0 if stats.end_ns is None else stats.end_ns - start
        return {
            "version": METADATA_VERSION,
            "storage_identifier": STORAGE_IDENTIFIER,
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": stats.count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": ch.spec.name,
                        "type": ch.spec.type_name,
                        "serialization_format": MESSAGE_ENCODING,
                        # v9 (Jazzy) metadata.yaml holds the list itself; only the MCAP
                        # channel metadata holds it as a YAML string.
                        "offered_qos_profiles": ch.offered_qos,
                        "type_description_hash": ch.type_hash,
                    },
                    "message_count": ch.count,
                }
                for ch in stats.channels.values()
            ],
            # rosbag2's own (file/message) compression; MCAP chunk compression is a storage
            # detail and rosbag2 leaves these empty for it, as must we or players would try to
            # decompress the .mcap file itself.
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.file_name],
            "files": [
                {
                    "path": self.file_name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": stats.count,
                }
            ],
            "custom_data": self.custom_data,
            "ros_distro": ROS_DISTRO,
        }

    def _make_summary(self) -> BagSummary:
        stats = self._stats
        return BagSummary(
            path=self.path,
            topics=tuple(
                TopicSummary(ch.spec.name, ch.spec.type_name, ch.count)
                for ch in stats.channels.values()
            ),
            message_count=stats.count,
            start_ns=stats.start_ns,
            end_ns=stats.end_ns,
        )


# ---------------------------------------------------------------------------------------------
# Reading


class BagMessage(NamedTuple):
    """One message read back. A tuple so ``for topic, type_name, t, tp, msg in ...`` works."""

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    message: Any


def mcap_files(path: str | os.PathLike[str]) -> list[Path]:
    """The .mcap files of a bag folder (from metadata.yaml if present) or the file itself."""
    p = Path(path)
    if p.is_file():
        return [p]
    if not p.is_dir():
        raise BagError(f"no bag at {str(p)!r}")
    meta = p / METADATA_FILE
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
            files = [p / Path(rel).name for rel in info["relative_file_paths"]]
        except (yaml.YAMLError, KeyError, TypeError) as exc:
            raise BagError(f"unreadable {meta}: {exc}") from exc
        if missing := [str(f) for f in files if not f.is_file()]:
            raise BagError(f"bag {str(p)!r} lists missing files {missing}")
        return files
    files = sorted(p.glob("*.mcap"))
    if not files:
        raise BagError(f"no .mcap file in {str(p)!r}")
    return files


def _iter(
    path: str | os.PathLike[str], topics: Iterable[str] | None, decode: bool, reverse: bool = False
) -> Iterator[BagMessage]:
    wanted = None if topics is None else list(topics)
    files = mcap_files(path)
    for file in reversed(files) if reverse else files:
        with file.open("rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()] if decode else [])
            if decode:
                summary = reader.get_summary() if reverse else None
                if not reverse:
                    stream = reader.iter_decoded_messages(topics=wanted, log_time_order=False)
                elif summary is None or not summary.chunk_indexes:  # unindexed: read it all
                    every = reader.iter_decoded_messages(topics=wanted, log_time_order=False)
                    stream = reversed(list(every))
                else:  # chunk by chunk from the end, each decoded as the caller gets to it
                    stream = reader.iter_decoded_messages(topics=wanted, reverse=True)
                for schema, channel, message, decoded in stream:
                    yield BagMessage(
                        channel.topic,
                        schema.name if schema else "",
                        message.log_time,
                        message.publish_time,
                        decoded,
                    )
            else:
                for schema, channel, message in reader.iter_messages(
                    topics=wanted, log_time_order=False
                ):
                    yield BagMessage(
                        channel.topic,
                        schema.name if schema else "",
                        message.log_time,
                        message.publish_time,
                        message.data,
                    )


def read_messages(
    path: str | os.PathLike[str], topics: Iterable[str] | None = None, reverse: bool = False
) -> Iterator[BagMessage]:
    """Messages of a bag (folder or .mcap) in file order, decoded from the bag's own schemas.

    Decoding uses ``mcap_ros2.decoder.DecoderFactory``, independent of rclpy; the decoded
    objects have the message's field names as attributes. ``reverse``: the last message
    first (log-time order backwards, which the recorder's file order is), read and decoded
    only as far back as the caller iterates: a flight's last states without its thousands.
    """
    return _iter(path, topics, decode=True, reverse=reverse)


def read_raw_messages(
    path: str | os.PathLike[str], topics: Iterable[str] | None = None
) -> Iterator[BagMessage]:
    """Like :func:`read_messages` but ``message`` is the raw CDR bytes (for replay)."""
    return _iter(path, topics, decode=False)


def bag_summary(path: str | os.PathLike[str]) -> BagSummary:
    """Topics, types, counts and log-time range of a bag, from the MCAP summary sections."""
    files = mcap_files(path)
    counts: dict[str, int] = {}
    types: dict[str, str] = {}
    start: int | None = None
    end: int | None = None
    for file in files:
        with file.open("rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is not None and summary.statistics is not None:
                stats = summary.statistics
                for channel in summary.channels.values():
                    schema = summary.schemas.get(channel.schema_id)
                    types.setdefault(channel.topic, schema.name if schema else "")
                    counts[channel.topic] = counts.get(channel.topic, 0) + (
                        stats.channel_message_counts.get(channel.id, 0)
                    )
                if stats.message_count:
                    start = (
                        stats.message_start_time
                        if start is None
                        else min(start, stats.message_start_time)
                    )
                    end = (
                        stats.message_end_time if end is None else max(end, stats.message_end_time)
                    )
                continue
        # No summary (a file that was never finished): scan the messages instead.
        for msg in _iter(file, None, decode=False):
            types.setdefault(msg.topic, msg.type_name)
            counts[msg.topic] = counts.get(msg.topic, 0) + 1
            start, end = _widen(start, end, msg.log_time_ns)
    topics = tuple(TopicSummary(name, types[name], counts.get(name, 0)) for name in types)
    return BagSummary(
        path=Path(path),
        topics=topics,
        message_count=sum(counts.values()),
        start_ns=start,
        end_ns=end,
    )
