"""Offline bag tools behind ``formation bag info|check|export|diff`` (plots: ``bag_plot``).

No rclpy: bags are read with ``mcap`` (structure, CRCs), decoded with ``mcap_ros2`` from the
schema text stored in the bag, and checked a second time with ``rosbags`` (an independent
ROS 2 message implementation) built from that same schema text.
"""

from __future__ import annotations

import csv
import math
import os
import struct
import zlib
from collections import Counter, defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import EndOfFile
from mcap.records import Channel, DataEnd, Footer, Header, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from msgs_py.bag import (
    MESSAGE_ENCODING,
    METADATA_FILE,
    METADATA_KEY,
    METADATA_RECORD,
    PROFILE,
    SCHEMA_ENCODING,
    BagError,
    mcap_files,
    message_definition_text,
    read_messages,
)

_DELIMITER_LINE = "=" * 80
MCAP_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_TAIL = 8 + 8 + 4 + 8  # summary_offset_start, summary_crc field end, magic


# ---------------------------------------------------------------------------------------------
# info


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag as ``ros2 bag info`` lists it, plus its mean rate."""

    name: str
    type_name: str
    message_count: int
    rate_hz: float
    serialization_format: str
    offered_qos_profiles: str


@dataclass(frozen=True)
class BagInfo:
    """What ``formation bag info`` prints. Times are log (receive) times, ns since the epoch."""

    path: Path
    files: tuple[tuple[Path, int], ...]  # (file, size in bytes)
    ros_distro: str
    compression: str
    start_ns: int
    end_ns: int
    message_count: int
    topics: tuple[TopicInfo, ...]

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) * 1e-9

    @property
    def size_bytes(self) -> int:
        return sum(size for _, size in self.files)


def bag_info(path: str | os.PathLike[str]) -> BagInfo:
    """Duration, topics, types, counts and rates of a bag (scans every record once)."""
    files = mcap_files(path)
    schemas: dict[int, str] = {}
    channels: dict[tuple[Path, int], Channel] = {}
    counts: Counter[str] = Counter()
    types: dict[str, str] = {}
    qos: dict[str, str] = {}
    formats: dict[str, str] = {}
    first: dict[str, int] = {}
    last: dict[str, int] = {}
    distro = ""
    compressions: set[str] = set()
    for file in files:
        with file.open("rb") as f:
            reader = StreamReader(f, emit_chunks=True)
            for record in reader.records:
                if type(record).__name__ == "Chunk":
                    compressions.add(record.compression or "none")
                    from mcap.stream_reader import breakup_chunk

                    inner = breakup_chunk(record)
                else:
                    inner = [record]
                for r in inner:
                    if isinstance(r, Schema):
                        schemas[r.id] = r.name
                    elif isinstance(r, Channel):
                        channels[(file, r.id)] = r
                        types.setdefault(r.topic, schemas.get(r.schema_id, ""))
                        qos.setdefault(r.topic, r.metadata.get("offered_qos_profiles", ""))
                        formats.setdefault(r.topic, r.message_encoding)
                    elif isinstance(r, Message):
                        topic = channels[(file, r.channel_id)].topic
                        counts[topic] += 1
                        first[topic] = min(first.get(topic, r.log_time), r.log_time)
                        last[topic] = max(last.get(topic, r.log_time), r.log_time)
                    elif isinstance(r, Metadata) and r.name == METADATA_RECORD:
                        meta = yaml.safe_load(r.metadata.get(METADATA_KEY, "")) or {}
                        distro = str(meta.get("ros_distro", distro))
    start = min(first.values(), default=0)
    end = max(last.values(), default=0)
    topics = []
    for name in sorted(types):
        n = counts[name]
        span = (last.get(name, 0) - first.get(name, 0)) * 1e-9
        rate = (n - 1) / span if n > 1 and span > 0 else 0.0
        topics.append(TopicInfo(name, types[name], n, rate, formats[name], qos[name]))
    return BagInfo(
        path=Path(path),
        files=tuple((f, f.stat().st_size) for f in files),
        ros_distro=distro,
        compression=",".join(sorted(compressions)) or "none",
        start_ns=start,
        end_ns=end,
        message_count=sum(counts.values()),
        topics=tuple(topics),
    )


def _fmt_size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{n} B"
        n /= 1024  # type: ignore[assignment]
    return str(n)


def _fmt_time(ns: int) -> str:
    import time

    secs = ns // 1_000_000_000
    stamp = time.strftime("%b %e %Y %H:%M:%S", time.localtime(secs))
    frac = f"{ns % 1_000_000_000:09d}"
    return f"{stamp}.{frac} ({secs}.{frac})"


def format_info(info: BagInfo) -> str:
    """The text of ``formation bag info`` (the layout of ``ros2 bag info``, plus rates)."""
    width = max((len(t.name) for t in info.topics), default=0)
    tw = max((len(t.type_name) for t in info.topics), default=0)
    lines = [
        f"Files:             {', '.join(f.name for f, _ in info.files)}",
        f"Bag size:          {_fmt_size(info.size_bytes)}",
        "Storage id:        mcap",
        f"ROS Distro:        {info.ros_distro or 'unknown'}",
        f"Chunk compression: {info.compression}",
        f"Duration:          {info.duration_s:.9f}s",
        f"Start:             {_fmt_time(info.start_ns)}",
        f"End:               {_fmt_time(info.end_ns)}",
        f"Messages:          {info.message_count}",
        f"Topic information: {len(info.topics)} topics",
    ]
    for t in info.topics:
        lines.append(
            f"  Topic: {t.name:<{width}} | Type: {t.type_name:<{tw}} | Count: {t.message_count:>6}"
            f" | Rate: {t.rate_hz:8.2f} Hz | Serialization Format: {t.serialization_format}"
        )
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# check


class BagCheckError(BagError):
    """A bag failed ``check_bag``; the message lists every problem found."""


@dataclass
class CheckReport:
    """What ``check_bag`` verified and what it found wrong."""

    path: Path
    files: int = 0
    messages: int = 0
    schemas: int = 0
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def schema_sections(type_name: str, text: str) -> dict[str, str]:
    """Split a ros2msg definition text into {``pkg/msg/Type``: its own .msg text}."""
    sections = {type_name: ""}
    current = type_name
    lines = text.split("\n")
    body: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if line == _DELIMITER_LINE and i + 1 < len(lines) and lines[i + 1].startswith("MSG: "):
            sections[current] = "\n".join(body)
            name = lines[i + 1][len("MSG: ") :].strip()
            pkg, _, cls = name.partition("/")
            current = f"{pkg}/msg/{cls.split('/')[-1]}"
            body = []
            i += 2
            continue
        body.append(line)
        i += 1
    sections[current] = "\n".join(body)
    return sections


class _RosbagsDecoder:
    """rosbags typestore built from the bag's own schema text, one per schema."""

    def __init__(self) -> None:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        self._get_types = get_types_from_msg
        self.store = get_typestore(Stores.EMPTY)

    def register(self, type_name: str, text: str) -> None:
        types: dict[str, Any] = {}
        for name, body in schema_sections(type_name, text).items():
            types.update(self._get_types(body, name))
        self.store.register(types)

    def decode(self, data: bytes, type_name: str) -> Any:
        return self.store.deserialize_cdr(data, type_name)


_MESSAGE_OPCODE = 0x05
_RECORD_PREFIX = struct.Struct("<BQ")  # opcode, content length
_MESSAGE_PREFIX = struct.Struct("<HIQ")  # channel id, sequence, log time


def _chunk_message_index(data: bytes) -> dict[int, set[tuple[int, int]]]:
    """{channel: {(log_time, offset)}} of the messages in uncompressed chunk records."""
    index: dict[int, set[tuple[int, int]]] = defaultdict(set)
    offset = 0
    while offset + _RECORD_PREFIX.size <= len(data):
        opcode, length = _RECORD_PREFIX.unpack_from(data, offset)
        if opcode == _MESSAGE_OPCODE:
            channel, _seq, log_time = _MESSAGE_PREFIX.unpack_from(data, offset + 9)
            index[channel].add((log_time, offset))
        offset += _RECORD_PREFIX.size + length
    return index


def _checked_records(file: Path, index_problems: list[str]) -> Iterator[Any]:
    """Records of a file with chunks opened (CRCs validated) and each chunk's MessageIndex
    records compared with the messages the chunk really holds: mcap-python writes no data
    section CRC, so the index records are otherwise unprotected."""
    from mcap.records import Chunk, MessageIndex
    from mcap.stream_reader import breakup_chunk, get_chunk_data_stream

    expected: dict[int, set[tuple[int, int]]] = {}
    with file.open("rb") as f:
        for record in StreamReader(f, emit_chunks=True, validate_crcs=True).records:
            if isinstance(record, Chunk):
                stream, length = get_chunk_data_stream(record, validate_crc=True)
                if length != record.uncompressed_size:
                    index_problems.append(
                        f"chunk uncompressed_size {record.uncompressed_size} but it holds "
                        f"{length} bytes"
                    )
                expected = _chunk_message_index(stream.read(length))
                # The chunk's time range is outside its CRC; readers seek by it.
                times = [t for entries in expected.values() for t, _ in entries]
                if times and (record.message_start_time, record.message_end_time) != (
                    min(times),
                    max(times),
                ):
                    index_problems.append(
                        f"chunk time range [{record.message_start_time}, "
                        f"{record.message_end_time}] does not match its messages "
                        f"[{min(times)}, {max(times)}]"
                    )
                yield from breakup_chunk(record, validate_crc=False)  # CRC checked just above
            elif isinstance(record, MessageIndex):
                listed = set(record.records)
                if listed != expected.get(record.channel_id, set()):
                    index_problems.append(
                        f"message index of channel {record.channel_id} does not match its chunk"
                    )
            else:
                yield record


# Opcodes of the MCAP spec (header 0x01 ... data end 0x0F). Readers skip others, so a flipped
# opcode silently drops a record; nothing that writes rosbag2 bags writes any other.
_KNOWN_OPCODES = frozenset(range(0x01, 0x10))


def _check_opcodes(file: Path, problems: list[str]) -> None:
    """Every top-level record has a known opcode (a damaged one would be skipped)."""
    data = file.read_bytes()
    offset, end = len(MCAP_MAGIC), len(data) - len(MCAP_MAGIC)
    while offset + _RECORD_PREFIX.size <= end:
        opcode, length = _RECORD_PREFIX.unpack_from(data, offset)
        if opcode not in _KNOWN_OPCODES:
            problems.append(
                f"{file.name}: corrupted: unknown record opcode {opcode:#04x} at {offset}"
            )
            return
        offset += _RECORD_PREFIX.size + length


def _ends_with_magic(file: Path) -> bool:
    with file.open("rb") as f:
        f.seek(0, os.SEEK_END)
        if f.tell() < len(MCAP_MAGIC):
            return False
        f.seek(-len(MCAP_MAGIC), os.SEEK_END)
        return f.read() == MCAP_MAGIC


def _check_summary_crc(file: Path, problems: list[str]) -> None:
    """Footer summary CRC (mcap's StreamReader validates chunks and DataEnd only)."""
    data = file.read_bytes()
    if len(data) < 8 + 9 + 20 + 8:
        return
    summary_start, _offsets, crc = struct.unpack("<QQI", data[-8 - 20 : -8])
    if summary_start == 0 or crc == 0:
        return
    if summary_start >= len(data) - 8 - 20:
        problems.append(f"{file.name}: footer summary_start {summary_start} is out of range")
        return
    actual = zlib.crc32(data[summary_start : len(data) - 8 - 4])
    if actual != crc:
        problems.append(
            f"{file.name}: corrupted: summary CRC mismatch "
            f"(footer {crc:#010x}, computed {actual:#010x})"
        )


def check_bag(path: str | os.PathLike[str], max_problems: int = 20) -> CheckReport:
    """Validate a bag: CRCs, structure, schemas, QoS metadata, and decode every message twice.

    Checks: MCAP magic, record framing and chunk/data/summary CRCs; header profile ``ros2``;
    each schema ``ros2msg`` with text equal to rosbag2's ``message_definition_text`` (when
    this machine has the type's .msg files) and complete (every nested type defined, so
    rosbags can build the type from the text alone); each channel ``cdr`` with an
    ``offered_qos_profiles`` YAML list; a ``rosbag2`` metadata record; every message decoded
    by ``mcap_ros2`` and by ``rosbags``; counts equal to the summary statistics and to
    metadata.yaml. Never raises for a bad bag: the report lists the problems.
    """
    report = CheckReport(Path(path))
    problems = report.problems
    try:
        files = mcap_files(path)
    except BagError as exc:
        problems.append(str(exc))
        return report
    counts: Counter[str] = Counter()
    recorded_meta: list[str] = []  # the rosbag2 metadata records' YAML, outside any CRC
    factory = DecoderFactory()
    any_aborted = False
    for file in files:
        report.files += 1
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        decoders: dict[int, Any] = {}
        rosbags_types: dict[int, str] = {}
        rosbags = _RosbagsDecoder()
        stats: Statistics | None = None
        saw = {"header": False, "footer": False, "data_end": False, "rosbag2": False}
        file_counts: Counter[int] = Counter()
        index_problems: list[str] = []
        aborted = False
        try:
            for record in _checked_records(file, index_problems):
                if isinstance(record, Header):
                    saw["header"] = True
                    if record.profile != PROFILE:
                        problems.append(f"{file.name}: profile {record.profile!r}, not 'ros2'")
                elif isinstance(record, Schema):
                    if record.id in schemas:
                        continue
                    schemas[record.id] = record
                    report.schemas += 1
                    _check_schema(file, record, rosbags, rosbags_types, problems)
                elif isinstance(record, Channel):
                    if record.id in channels:
                        continue
                    channels[record.id] = record
                    _check_channel(file, record, schemas, problems)
                    schema = schemas.get(record.schema_id)
                    if schema is not None:
                        decoders[record.id] = factory.decoder_for(record.message_encoding, schema)
                elif isinstance(record, Message):
                    file_counts[record.channel_id] += 1
                    _check_message(
                        file, record, channels, schemas, decoders, rosbags, rosbags_types, problems
                    )
                    report.messages += 1
                elif isinstance(record, Metadata) and record.name == METADATA_RECORD:
                    saw["rosbag2"] = METADATA_KEY in record.metadata
                    recorded_meta.append(record.metadata.get(METADATA_KEY, ""))
                elif isinstance(record, Statistics):
                    stats = record
                elif isinstance(record, DataEnd):
                    saw["data_end"] = True
                elif isinstance(record, Footer):
                    saw["footer"] = True
                if len(problems) > max_problems:
                    break
        except (EndOfFile, struct.error) as exc:
            # The stream ran out before the footer. If the file still ends in the MCAP magic,
            # its tail is intact and a damaged record length made the reader overrun: that is
            # corruption. Otherwise the file was cut (recorder killed hard, copy interrupted).
            n = sum(file_counts.values())
            if _ends_with_magic(file):
                problems.append(
                    f"{file.name}: corrupted: record framing is damaged after {n} readable "
                    f"messages ({type(exc).__name__}: {exc})"
                )
            else:
                problems.append(
                    f"{file.name}: truncated: the file ends after {n} readable messages "
                    f"without a footer ({type(exc).__name__}); the recording was not closed "
                    "cleanly or the copy is incomplete"
                )
            aborted = True
        except Exception as exc:
            # Damaged bytes raise whatever layer fails: CRCValidationError, ZstdError or LZ4
            # errors (chunks), InvalidMagic, record parsing errors.
            problems.append(
                f"{file.name}: corrupted after {sum(file_counts.values())} "
                f"readable messages: {type(exc).__name__}: {exc}"
            )
            aborted = True
        problems.extend(f"{file.name}: corrupted: {p}" for p in index_problems[:max_problems])
        if aborted:
            pass  # the footer and counts were not reached; no point listing the consequences
        elif not saw["footer"]:
            problems.append(
                f"{file.name}: truncated: no footer (the recording was not closed cleanly)"
            )
        else:
            _check_summary_crc(file, problems)
            _check_opcodes(file, problems)
        if not saw["rosbag2"]:
            problems.append(f"{file.name}: no 'rosbag2' metadata record")
        if stats is not None and saw["footer"]:
            for cid, n in file_counts.items():
                if stats.channel_message_counts.get(cid, 0) != n:
                    problems.append(
                        f"{file.name}: {channels[cid].topic}: {n} messages but summary says "
                        f"{stats.channel_message_counts.get(cid, 0)}"
                    )
        any_aborted = any_aborted or aborted
        for cid, n in file_counts.items():
            if cid in channels:
                counts[channels[cid].topic] += n
    if not any_aborted:
        _check_metadata_yaml(Path(path), counts, problems)
        if len(files) == 1 and recorded_meta:
            # rosbag2 writes one at open and the final one at close: the last one counts.
            _check_metadata_record(Path(path), files[0], recorded_meta[-1], problems)
    return report


def _check_metadata_record(path: Path, file: Path, text: str, problems: list[str]) -> None:
    """The MCAP's rosbag2 metadata record (not covered by any CRC) says what metadata.yaml
    says: rosbag2 writes both from one BagMetadata at close (single-file bags: the files of
    a split bag each describe themselves)."""
    meta = path / METADATA_FILE
    if not (path.is_dir() and meta.is_file()):
        return
    try:
        record = yaml.safe_load(text)
        record = record.get("rosbag2_bagfile_information", record)
        listed = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
    except (yaml.YAMLError, KeyError, TypeError, AttributeError) as exc:
        problems.append(f"{file.name}: corrupted: rosbag2 metadata record unreadable: {exc}")
        return
    for key in sorted(set(record) | set(listed)):
        if record.get(key) != listed.get(key):
            problems.append(
                f"{file.name}: corrupted: rosbag2 metadata record differs from "
                f"{METADATA_FILE} in {key!r}"
            )


def _check_schema(
    file: Path,
    schema: Schema,
    rosbags: _RosbagsDecoder,
    rosbags_types: dict[int, str],
    problems: list[str],
) -> None:
    where = f"{file.name}: schema {schema.name!r}"
    if schema.encoding != SCHEMA_ENCODING:
        problems.append(f"{where}: encoding {schema.encoding!r}, not 'ros2msg'")
        return
    text = schema.data.decode("utf-8", errors="replace")
    try:
        expected = message_definition_text(schema.name)
    except BagError:
        expected = None  # type not installed here: completeness is still checked below
    if expected is not None and text != expected:
        problems.append(f"{where}: definition text differs from rosbag2's for this type")
    try:
        rosbags.register(schema.name, text)
        rosbags_types[schema.id] = schema.name
    except Exception as exc:  # rosbags raises several types for bad or incomplete text
        problems.append(f"{where}: incomplete or unparsable definition: {exc}")


def _check_channel(
    file: Path, channel: Channel, schemas: dict[int, Schema], problems: list[str]
) -> None:
    where = f"{file.name}: topic {channel.topic!r}"
    if channel.schema_id not in schemas:
        problems.append(f"{where}: refers to missing schema {channel.schema_id}")
    if channel.message_encoding != MESSAGE_ENCODING:
        problems.append(f"{where}: message encoding {channel.message_encoding!r}, not 'cdr'")
    qos = channel.metadata.get("offered_qos_profiles")
    try:
        if qos is None or not isinstance(yaml.safe_load(qos), list):
            problems.append(f"{where}: no offered_qos_profiles list in channel metadata")
    except yaml.YAMLError as exc:
        problems.append(f"{where}: offered_qos_profiles is not YAML: {exc}")


def _check_message(
    file: Path,
    message: Message,
    channels: dict[int, Channel],
    schemas: dict[int, Schema],
    decoders: dict[int, Any],
    rosbags: _RosbagsDecoder,
    rosbags_types: dict[int, str],
    problems: list[str],
) -> None:
    channel = channels.get(message.channel_id)
    if channel is None:
        problems.append(f"{file.name}: message on unknown channel {message.channel_id}")
        return
    where = f"{file.name}: {channel.topic} message {message.sequence} (log {message.log_time})"
    decoder = decoders.get(message.channel_id)
    if decoder is None:
        problems.append(f"{where}: no decoder (missing schema)")
        return
    try:
        decoder(message.data)
    except Exception as exc:  # the decoder raises whatever the bytes provoke
        problems.append(f"{where}: mcap_ros2 cannot decode: {type(exc).__name__}: {exc}")
        return
    type_name = rosbags_types.get(channel.schema_id)
    if type_name is not None:
        try:
            rosbags.decode(message.data, type_name)
        except Exception as exc:
            problems.append(f"{where}: rosbags cannot decode: {type(exc).__name__}: {exc}")


def _check_metadata_yaml(path: Path, counts: Counter[str], problems: list[str]) -> None:
    meta = path / METADATA_FILE
    if not path.is_dir():
        return
    if not meta.is_file():
        problems.append(f"{path}: no {METADATA_FILE}")
        return
    try:
        info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
        listed = {
            t["topic_metadata"]["name"]: int(t["message_count"])
            for t in info["topics_with_message_count"]
        }
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        problems.append(f"{meta}: unreadable: {exc}")
        return
    for topic in sorted(set(listed) | set(counts)):
        if listed.get(topic, 0) != counts.get(topic, 0):
            problems.append(
                f"{METADATA_FILE}: {topic}: {listed.get(topic, 0)} messages listed, "
                f"{counts.get(topic, 0)} in the bag"
            )


# ---------------------------------------------------------------------------------------------
# flattening decoded messages (export and diff)


def flatten(message: Any, prefix: str = "") -> dict[str, Any]:
    """Leaf fields of a decoded message as {``a.b[2].c``: value}, in definition order."""
    out: dict[str, Any] = {}
    _flatten_into(message, prefix, out)
    return out


def _flatten_into(value: Any, key: str, out: dict[str, Any]) -> None:
    slots = getattr(value, "__slots__", None)
    if slots:
        for name in slots:
            _flatten_into(getattr(value, name), f"{key}.{name}" if key else name, out)
    elif isinstance(value, list | tuple):
        for i, item in enumerate(value):
            _flatten_into(item, f"{key}[{i}]", out)
    elif isinstance(value, bytes | bytearray):
        if len(value) == 1:
            out[key] = value[0]
        else:
            for i, b in enumerate(value):
                out[f"{key}[{i}]"] = b
    else:
        out[key] = value


def topic_file_name(topic: str) -> str:
    """``/deputy1/state`` -> ``deputy1__state``."""
    return topic.strip("/").replace("/", "__") or "root"


def export_csv(
    path: str | os.PathLike[str], out_dir: str | os.PathLike[str], topics: Iterable[str] = ()
) -> list[Path]:
    """One CSV per topic (columns log_time_ns, publish_time_ns, then the flattened fields).

    Messages with variable-length arrays get the union of columns; missing cells are empty.
    """
    wanted = list(topics) or None
    rows: dict[str, list[dict[str, Any]]] = defaultdict(list)
    columns: dict[str, dict[str, None]] = defaultdict(dict)
    for msg in read_messages(path, topics=wanted):
        row = {"log_time_ns": msg.log_time_ns, "publish_time_ns": msg.publish_time_ns}
        row.update(flatten(msg.message))
        rows[msg.topic].append(row)
        columns[msg.topic].update(dict.fromkeys(row))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for topic, topic_rows in rows.items():
        file = out / f"{topic_file_name(topic)}.csv"
        with file.open("w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, fieldnames=list(columns[topic]))
            writer.writeheader()
            writer.writerows(topic_rows)
        written.append(file)
    return written


# ---------------------------------------------------------------------------------------------
# diff


@dataclass(frozen=True)
class Divergence:
    """Where two bags first differ: topic, message index on it, field and both values."""

    topic: str
    index: int
    field: str
    value_a: Any
    value_b: Any
    stamp_s: float | None = None

    def describe(self) -> str:
        at = f" (header stamp {self.stamp_s:.3f} s)" if self.stamp_s is not None else ""
        return (
            f"{self.topic} message #{self.index}{at}: {self.field}: "
            f"{self.value_a!r} != {self.value_b!r}"
        )


@dataclass(frozen=True)
class BagDiff:
    """Result of ``diff_bags``: the first divergence (None if equal) and compared counts."""

    first: Divergence | None
    compared: int
    counts_a: dict[str, int]
    counts_b: dict[str, int]

    @property
    def equal(self) -> bool:
        return self.first is None


def _stamp(fields: dict[str, Any]) -> float | None:
    sec = fields.get("header.stamp.sec", fields.get("clock.sec"))
    nsec = fields.get("header.stamp.nanosec", fields.get("clock.nanosec"))
    return None if sec is None or nsec is None else sec + nsec * 1e-9


def _same(a: Any, b: Any, atol: float, rtol: float) -> bool:
    if isinstance(a, float | int) and isinstance(b, float | int) and not isinstance(a, bool):
        if math.isnan(a) and math.isnan(b):
            return True
        return abs(a - b) <= atol + rtol * abs(b)
    return a == b


def _compare(
    topic: str, index: int, fa: dict[str, Any], fb: dict[str, Any], atol: float, rtol: float
) -> Divergence | None:
    for key in dict.fromkeys([*fa, *fb]):
        missing = "<missing>"
        va, vb = fa.get(key, missing), fb.get(key, missing)
        if not _same(va, vb, atol, rtol):
            return Divergence(topic, index, key, va, vb, _stamp(fa))
    return None


def diff_bags(
    a: str | os.PathLike[str],
    b: str | os.PathLike[str],
    topics: Iterable[str] = (),
    atol: float = 0.0,
    rtol: float = 0.0,
) -> BagDiff:
    """Compare two bags message by message, per topic, in bag A's order; report the first
    field that differs beyond ``atol + rtol * |b|``. Receive and publish times are ignored
    (they are wall-clock times of the recording); header stamps are compared like any field.
    A topic missing from one bag, or a shorter sequence, is a divergence at the first
    unmatched message."""
    wanted = list(topics) or None
    seq_b: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for msg in read_messages(b, topics=wanted):
        seq_b[msg.topic].append(flatten(msg.message))
    index: Counter[str] = Counter()
    first: Divergence | None = None
    compared = 0
    for msg in read_messages(a, topics=wanted):
        i = index[msg.topic]
        index[msg.topic] += 1
        if first is not None:
            continue
        fa = flatten(msg.message)
        others = seq_b.get(msg.topic, [])
        if i >= len(others):
            first = Divergence(msg.topic, i, "<message>", "present", "missing", _stamp(fa))
            continue
        compared += 1
        first = _compare(msg.topic, i, fa, others[i], atol, rtol)
    counts_b = {t: len(v) for t, v in seq_b.items()}
    if first is None:
        for topic, n in sorted(counts_b.items()):
            if n > index.get(topic, 0):
                k = index.get(topic, 0)
                first = Divergence(
                    topic, k, "<message>", "missing", "present", _stamp(seq_b[topic][k])
                )
                break
    return BagDiff(first, compared, dict(index), counts_b)


# ---------------------------------------------------------------------------------------------
# filter (copy a subset of topics)


def filter_bag(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    topics: Iterable[str],
    compression: str = "zstd",
    max_per_topic: int | None = None,
) -> dict[str, int]:
    """Copy the raw messages of ``topics`` (log and publish times, recorded QoS kept) into a
    new bag folder, like ``ros2 bag convert`` with a topic filter; with ``max_per_topic``
    only the first that many of each. Returns counts per topic."""
    from mcap.reader import make_reader

    from msgs_py.bag import BagWriter
    from msgs_py.topics import QosSpec, TopicSpec

    wanted = list(topics)
    with BagWriter(dst, compression=compression) as writer:  # type: ignore[arg-type]
        for file in mcap_files(src):
            with file.open("rb") as f:
                reader = make_reader(f)
                for schema, channel, message in reader.iter_messages(
                    topics=wanted, log_time_order=True
                ):
                    if (
                        max_per_topic is not None
                        and writer.counts().get(channel.topic, 0) >= max_per_topic
                    ):
                        continue
                    if not writer.has_topic(channel.topic):
                        qos = yaml.safe_load(channel.metadata.get("offered_qos_profiles", ""))
                        spec = TopicSpec(channel.topic, schema.name if schema else "", QosSpec())
                        writer.add_topic(spec, offered_qos=qos or None)
                    writer.write(
                        channel.topic, message.data, message.log_time, message.publish_time
                    )
        return writer.counts()
