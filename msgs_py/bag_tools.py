"""Offline bag tools behind ``formation bag info|export|diff`` and bag filtering (``check``:
``msgs_py.bag_check``; plots: ``msgs_py.bag_plot``).

No rclpy: bags are read with ``mcap`` and decoded with ``mcap_ros2`` from the schema text
stored in the bag.
"""

from __future__ import annotations

import csv
import math
import os
from collections import Counter, defaultdict
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from msgs_py.bag import (
    METADATA_KEY,
    METADATA_RECORD,
    mcap_files,
    read_messages,
)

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


# ---------------------------------------------------------------------------------------------
# recover


@dataclass(frozen=True)
class Recovery:
    """What ``recover_bag`` read from a damaged bag (a recorder killed mid-chunk, a cut file)
    and wrote into a new one."""

    source: Path
    output: Path
    counts: dict[str, int]
    readable_bytes: int  # of the source files, up to the end of the last readable record
    total_bytes: int
    stopped: str  # why reading stopped before the end ("" when the file was whole)

    @property
    def messages(self) -> int:
        return sum(self.counts.values())

    def describe(self) -> str:
        lost = self.total_bytes - self.readable_bytes
        return (
            f"recovered {self.messages} messages on {len(self.counts)} topics from "
            f"{self.source} into {self.output}; {self.readable_bytes} of {self.total_bytes} "
            f"bytes readable, {lost} bytes lost"
            + (f" (stopped at: {self.stopped})" if self.stopped else "")
        )


RECOVERY_KEYS = ("recovered_from", "recovered_messages", "recovered_lost_bytes", "recovered_stop")


def _readable_records(file: Path) -> Iterable[tuple[Any, int, str]]:
    """(record, bytes read so far, "") for each record a stream reader gets from ``file``,
    chunks opened and CRCs checked; last (None, bytes readable, why it stopped early or "")."""
    with file.open("rb") as f:
        reader = StreamReader(f, validate_crcs=True, record_size_limit=file.stat().st_size)
        pos = f.tell()
        try:
            for record in reader.records:
                yield record, f.tell(), ""
                pos = f.tell()
        except Exception as exc:  # a cut or damaged file fails in whichever layer reads it
            yield None, pos, f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        else:
            yield None, f.tell(), ""  # whole, to the closing magic


def recover_bag(
    src: str | os.PathLike[str], dst: str | os.PathLike[str], compression: str = "zstd"
) -> Recovery:
    """A valid bag at ``dst`` (summary, footer, metadata.yaml) of every message readable from
    the bag ``src`` (log and publish times and recorded QoS kept); reading stops at the first
    unreadable record (the chunk a killed recorder was filling). ``dst`` records what was
    recovered in metadata.yaml ``custom_data`` (RECOVERY_KEYS), which ``bag check`` reports."""
    from mcap.records import Chunk

    from msgs_py.bag import BagWriter
    from msgs_py.topics import QosSpec, TopicSpec

    files = mcap_files(src)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[tuple[str, str, dict | None, Message]] = []
    readable = total = 0
    stopped = ""
    for file in files:
        total += file.stat().st_size
        done = 0
        for record, done, why in _readable_records(file):
            if record is None:
                if why:
                    stopped = stopped or f"{file.name} at byte {done}: {why}"
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message) and record.channel_id in channels:
                ch = channels[record.channel_id]
                schema = schemas.get(ch.schema_id)
                qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "") or "null")
                messages.append((ch.topic, schema.name if schema else "", qos, record))
            elif isinstance(record, Chunk):
                pass  # opened by the reader: its records came before it
        readable += done
    lost = total - readable
    custom = {
        "recovered_from": str(Path(src)),
        "recovered_messages": str(len(messages)),
        "recovered_lost_bytes": str(lost),
        "recovered_stop": stopped or "none: the source was whole",
    }
    with BagWriter(dst, compression=compression, custom_data=custom) as writer:  # type: ignore[arg-type]
        for topic, type_name, qos, m in sorted(messages, key=lambda x: x[3].log_time):
            if not writer.has_topic(topic):
                writer.add_topic(TopicSpec(topic, type_name, QosSpec()), offered_qos=qos or None)
            writer.write(topic, m.data, m.log_time, m.publish_time)
        counts = writer.counts()
    return Recovery(Path(src), Path(dst), counts, readable, total, stopped)


def recovery_note(path: str | os.PathLike[str]) -> str:
    """ "recovered from ...: N messages, L bytes lost (...)" when ``path`` is a bag written by
    ``recover_bag`` (its metadata.yaml custom_data), else ""."""
    meta = Path(path) / "metadata.yaml"
    if not meta.is_file():
        return ""
    try:
        info = yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
        custom = info.get("custom_data") or {}
    except (yaml.YAMLError, KeyError, TypeError, AttributeError):
        return ""
    if "recovered_from" not in custom:
        return ""
    return (
        f"recovered from {custom['recovered_from']}: {custom['recovered_messages']} messages, "
        f"{custom['recovered_lost_bytes']} bytes lost ({custom['recovered_stop']})"
    )


# ---------------------------------------------------------------------------------------------
# record states (offline flights into a bag the tools and the player read)


class StateRecorder:
    """Writes /clock and each spacecraft's /<name>/state (ECI) per call into a BagWriter,
    serialized as the sim node publishes them; ``counts`` says what went in."""

    def __init__(self, writer: Any, names: Iterable[str]) -> None:
        from msgs_py.topics import CLOCK, topic_table

        self.names = list(names)
        self.writer = writer
        table = {s.name: s for s in topic_table(self.names[0], self.names[1:])}
        self.topics = [CLOCK] + [f"/{n}/state" for n in self.names]
        for t in self.topics:
            writer.add_topic(table[t])

    def __call__(self, t_s: float, states: Any, _what: str = "") -> None:
        from rclpy.serialization import serialize_message

        from msgs_py import convert

        w, ns = self.writer, round(t_s * 1e9)  # log time: the sim time of an offline flight
        w.write(self.topics[0], serialize_message(convert.clock_from_seconds(t_s)), ns)
        for topic, name, x in zip(self.topics[1:], self.names, states, strict=True):
            w.write(
                topic, serialize_message(convert.odometry_from_state(t_s, name, x[:3], x[3:])), ns
            )
