"""``formation bag check``: validate a bag's structure and CRCs, and decode it twice.

No rclpy: the files are read record by record with ``mcap`` (framing, chunk, data and summary
CRCs, message indexes), decoded with ``mcap_ros2`` from the schema text stored in the bag, and
decoded a second time with ``rosbags`` (an independent ROS 2 message implementation) built
from that same schema text.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections import Counter, defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import EndOfFile
from mcap.records import Channel, DataEnd, Footer, Header, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from formation_guidance.errors import BagError
from msgs_py.bag import (
    MESSAGE_ENCODING,
    METADATA_FILE,
    METADATA_KEY,
    METADATA_RECORD,
    PROFILE,
    SCHEMA_ENCODING,
    mcap_files,
)
from msgs_py.msg_definitions import message_definition_text

_DELIMITER_LINE = "=" * 80
MCAP_MAGIC = b"\x89MCAP0\r\n"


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
