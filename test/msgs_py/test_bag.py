"""msgs_py.bag: rosbag2 (Jazzy) MCAP write -> reopen -> read round trips, schema text, metadata.

Truth comes from outside msgs_py.bag: rclpy's serializer, the mcap_ros2 decoder, the rosbags
reader (which also parses metadata.yaml and checks type hashes against the schema text) and
rosidl_adapter's .msg parser.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3, Vector3Stamped
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosidl_adapter.parser import parse_message_string
from sample_messages import BUILDERS, DEPUTIES, _clock, _write_table_bag, assert_same
from std_msgs.msg import Header

from formation_guidance.errors import BagError
from msgs_py.bag import BagWriter, bag_summary, read_messages, read_raw_messages
from msgs_py.msg_definitions import message_definition_text
from msgs_py.topics import COMMAND_QOS, LATCHED_QOS, QosSpec, TopicSpec, topic_table

SHARE = Path(sys.prefix) / "share"


# --- round trips -----------------------------------------------------------------------------


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_round_trip_mcap_ros2_decoder(tmp_path: Path, compression: str) -> None:
    bag = tmp_path / "flight"
    written = _write_table_bag(bag, compression)
    types = {spec.name: spec.type_name for spec in topic_table("chief", DEPUTIES)}
    seen: dict[str, list[Any]] = {name: [] for name in written}
    last_log = -1
    for topic, type_name, log_ns, pub_ns, decoded in read_messages(bag):
        assert type_name == types[topic]
        assert pub_ns == log_ns - 1000
        assert log_ns > last_log
        last_log = log_ns
        seen[topic].append(decoded)
    for topic, msgs in written.items():
        assert len(seen[topic]) == len(msgs), topic
        for k, (exp, act) in enumerate(zip(msgs, seen[topic], strict=True)):
            assert_same(exp, act, f"{topic}[{k}]")


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_round_trip_rosbags_reader(tmp_path: Path, compression: str) -> None:
    bag = tmp_path / "flight"
    written = _write_table_bag(bag, compression)
    types = {spec.name: spec.type_name for spec in topic_table("chief", DEPUTIES)}
    seen: dict[str, list[Any]] = {name: [] for name in written}
    # No default typestore: rosbags must take the types from our schema text, and it checks
    # them against the RIHS01 hashes we stored.
    with AnyReader([bag]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == types
        assert {c.topic: c.msgcount for c in reader.connections} == {
            t: len(m) for t, m in written.items()
        }
        assert all(c.digest.startswith("RIHS01_") for c in reader.connections)
        for connection, timestamp, raw in reader.messages():
            assert timestamp > 0
            seen[connection.topic].append(reader.deserialize(raw, connection.msgtype))
    for topic, msgs in written.items():
        assert len(seen[topic]) == len(msgs), topic
        for k, (exp, act) in enumerate(zip(msgs, seen[topic], strict=True)):
            assert_same(exp, act, f"{topic}[{k}]")


def test_read_single_mcap_file_and_topic_filter(tmp_path: Path) -> None:
    bag = tmp_path / "b"
    written = _write_table_bag(bag, "zstd", per_topic=2)
    mcap_file = bag / "b_0.mcap"
    got = list(read_messages(mcap_file, topics=["/clock"]))
    assert [m.topic for m in got] == ["/clock", "/clock"]
    assert [m.message.clock.sec for m in got] == [m.clock.sec for m in written["/clock"]]
    raw = list(read_raw_messages(bag, topics=["/chief/state"]))
    assert [r.message for r in raw] == [serialize_message(m) for m in written["/chief/state"]]


def test_reverse_reads_the_last_messages_first_chunk_by_chunk(tmp_path: Path) -> None:
    """``reverse=True`` (the demo's summary: the last states of a long flight) yields the
    forward order backwards, over several chunks (4 kB each here) and a topic filter."""
    bag = tmp_path / "b"
    _write_table_bag(bag, "zstd", per_topic=12)
    wanted = ["/clock", "/deputy1/state", "/diagnostics"]
    forward = [(m.topic, m.log_time_ns) for m in read_messages(bag, topics=wanted)]
    backward = [(m.topic, m.log_time_ns) for m in read_messages(bag, topics=wanted, reverse=True)]
    assert len(forward) == 36 and backward == forward[::-1]
    with (bag / "b_0.mcap").open("rb") as f:
        assert len(make_reader(f).get_summary().chunk_indexes) > 1


@settings(max_examples=25, deadline=None)
@given(
    x=st.floats(allow_nan=False, width=64),
    y=st.floats(allow_nan=False, width=64),
    sec=st.integers(-(2**31), 2**31 - 1),
    frame=st.text(st.characters(codec="utf-8", exclude_characters="\x00"), max_size=20),
)
def test_vector3stamped_property_round_trip(
    tmp_path_factory: pytest.TempPathFactory, x: float, y: float, sec: int, frame: str
) -> None:
    bag = tmp_path_factory.mktemp("prop") / "p"
    msg = Vector3Stamped(
        header=Header(stamp=Time(sec=sec, nanosec=7), frame_id=frame),
        vector=Vector3(x=x, y=y, z=-x),
    )
    with BagWriter(bag) as writer:
        writer.add_topic("/deputy1/accel_cmd", "geometry_msgs/msg/Vector3Stamped", COMMAND_QOS)
        writer.write("/deputy1/accel_cmd", serialize_message(msg), 42)
    (decoded,) = [m.message for m in read_messages(bag)]
    assert_same(msg, decoded)
    assert math.copysign(1.0, decoded.vector.z) == math.copysign(1.0, -x)


# --- schema text -----------------------------------------------------------------------------


def _expected_definition(type_name: str) -> str:
    """Independent build of rosbag2's full text, with rosidl_adapter finding the field types."""
    seen: set[str] = set()

    def text_of(pkg: str, name: str) -> str:
        return (SHARE / pkg / "msg" / f"{name}.msg").read_bytes().decode("utf-8")

    def expand(pkg: str, name: str) -> str:
        text = text_of(pkg, name)
        spec = parse_message_string(pkg, name, text)
        nested = [f.type for f in spec.fields if not f.type.is_primitive_type()]
        deps = sorted({f"{t.pkg_name}/{t.type}" for t in nested})
        out = text
        for dep in deps:
            if dep in seen:
                continue
            seen.add(dep)
            out += "\n" + "=" * 80 + "\n" + f"MSG: {dep}\n" + expand(*dep.split("/"))
        return out

    pkg, _, name = type_name.split("/")
    return expand(pkg, name)


SCHEMA_TYPES = [
    "nav_msgs/msg/Path",
    "visualization_msgs/msg/MarkerArray",
    "nav_msgs/msg/Odometry",
    "diagnostic_msgs/msg/DiagnosticArray",
    "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "rosgraph_msgs/msg/Clock",
    "geometry_msgs/msg/Vector3Stamped",
]


@pytest.mark.parametrize("type_name", SCHEMA_TYPES)
def test_definition_text_matches_independent_build(type_name: str) -> None:
    assert message_definition_text(type_name) == _expected_definition(type_name)


# Written out by hand from the .msg files: depth first, sorted per level, each type once.
EXPECTED_MSG_LINES = {
    "nav_msgs/msg/Path": [
        "geometry_msgs/PoseStamped",
        "geometry_msgs/Pose",
        "geometry_msgs/Point",
        "geometry_msgs/Quaternion",
        "std_msgs/Header",
        "builtin_interfaces/Time",
    ],
    "visualization_msgs/msg/MarkerArray": [
        "visualization_msgs/Marker",
        "builtin_interfaces/Duration",
        "geometry_msgs/Point",
        "geometry_msgs/Pose",
        "geometry_msgs/Quaternion",
        "geometry_msgs/Vector3",
        "sensor_msgs/CompressedImage",
        "std_msgs/Header",
        "builtin_interfaces/Time",
        "std_msgs/ColorRGBA",
        "visualization_msgs/MeshFile",
        "visualization_msgs/UVCoordinate",
    ],
    "nav_msgs/msg/Odometry": [
        "geometry_msgs/PoseWithCovariance",
        "geometry_msgs/Pose",
        "geometry_msgs/Point",
        "geometry_msgs/Quaternion",
        "geometry_msgs/TwistWithCovariance",
        "geometry_msgs/Twist",
        "geometry_msgs/Vector3",
        "std_msgs/Header",
        "builtin_interfaces/Time",
    ],
    "diagnostic_msgs/msg/DiagnosticArray": [
        "diagnostic_msgs/DiagnosticStatus",
        "diagnostic_msgs/KeyValue",
        "std_msgs/Header",
        "builtin_interfaces/Time",
    ],
    "trajectory_msgs/msg/MultiDOFJointTrajectory": [
        "std_msgs/Header",
        "builtin_interfaces/Time",
        "trajectory_msgs/MultiDOFJointTrajectoryPoint",
        "builtin_interfaces/Duration",
        "geometry_msgs/Transform",
        "geometry_msgs/Quaternion",
        "geometry_msgs/Vector3",
        "geometry_msgs/Twist",
    ],
    "rosgraph_msgs/msg/Clock": ["builtin_interfaces/Time"],
    "geometry_msgs/msg/Vector3Stamped": [
        "geometry_msgs/Vector3",
        "std_msgs/Header",
        "builtin_interfaces/Time",
    ],
}


@pytest.mark.parametrize("type_name", SCHEMA_TYPES)
def test_definition_text_structure(type_name: str) -> None:
    text = message_definition_text(type_name)
    pkg, _, name = type_name.split("/")
    root = (SHARE / pkg / "msg" / f"{name}.msg").read_text(encoding="utf-8")
    sep = "\n" + "=" * 80 + "\n"
    parts = text.split(sep)
    assert parts[0] == root  # the root text unchanged, not stripped
    names = [p.split("\n", 1)[0] for p in parts[1:]]
    assert names == [f"MSG: {n}" for n in EXPECTED_MSG_LINES[type_name]]
    for part in parts[1:]:
        header, body = part.split("\n", 1)
        dep_pkg, dep_name = header.removeprefix("MSG: ").split("/")
        assert body == (SHARE / dep_pkg / "msg" / f"{dep_name}.msg").read_text(encoding="utf-8")
    assert "/msg/" not in "".join(names)


def test_definition_text_rejects_unknown_type() -> None:
    with pytest.raises(BagError, match="no_such_msgs"):
        message_definition_text("no_such_msgs/msg/Nothing")
    with pytest.raises(BagError, match="invalid message type"):
        message_definition_text("not a type")


# --- MCAP structure and metadata -------------------------------------------------------------


def test_mcap_structure(tmp_path: Path) -> None:
    bag = tmp_path / "s"
    _write_table_bag(bag, "zstd", per_topic=2)
    with (bag / "s_0.mcap").open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        assert header.profile == "ros2"
        assert header.library
        summary = reader.get_summary()
        assert summary is not None
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == set(BUILDERS)  # one schema per type, not per topic
        for name, schema in schemas.items():
            assert schema.encoding == "ros2msg"
            assert schema.data.decode() == message_definition_text(name)
        by_topic = {c.topic: c for c in summary.channels.values()}
        table = {spec.name: spec for spec in topic_table("chief", DEPUTIES)}
        assert set(by_topic) == set(table)
        for topic, channel in by_topic.items():
            assert channel.message_encoding == "cdr"
            assert set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
            (qos,) = yaml.safe_load(channel.metadata["offered_qos_profiles"])
            spec = table[topic].qos
            assert qos["history"] == spec.history
            assert qos["depth"] == spec.depth
            assert qos["reliability"] == spec.reliability
            assert qos["durability"] == spec.durability
            for key in ("deadline", "lifespan", "liveliness_lease_duration"):
                assert set(qos[key]) == {"sec", "nsec"}
            assert qos["liveliness"] == "automatic"
            assert qos["avoid_ros_namespace_conventions"] is False
        records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert len(records) == 2  # at open and at close
        first, last = (yaml.safe_load(r.metadata["serialized_metadata"]) for r in records)
        assert first["message_count"] == 0
        assert last["message_count"] == 2 * len(table)
        assert last["version"] == 9 and last["ros_distro"] == "jazzy"
        assert summary.statistics.message_count == 2 * len(table)
        # Every message can be read with CRC checks on.
        assert sum(1 for _ in reader.iter_messages()) == 2 * len(table)


def test_latched_qos_recorded(tmp_path: Path) -> None:
    bag = tmp_path / "q"
    with BagWriter(bag) as writer:
        schedule = "trajectory_msgs/msg/MultiDOFJointTrajectory"
        writer.add_topic(TopicSpec("/d/burn_schedule", schedule, LATCHED_QOS))
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    (topic,) = meta["topics_with_message_count"]
    (qos,) = topic["topic_metadata"]["offered_qos_profiles"]
    assert qos["durability"] == "transient_local" and qos["depth"] == 10


def test_metadata_yaml(tmp_path: Path) -> None:
    bag = tmp_path / "m"
    written = _write_table_bag(bag, "zstd", per_topic=3)
    assert sorted(p.name for p in bag.iterdir()) == ["m_0.mcap", "metadata.yaml"]
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    assert meta["ros_distro"] == "jazzy"
    assert meta["relative_file_paths"] == ["m_0.mcap"]
    assert meta["compression_format"] == "" and meta["compression_mode"] == ""
    total = sum(len(v) for v in written.values())
    assert meta["message_count"] == total
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]
    }
    assert counts == {t: len(m) for t, m in written.items()}
    for t in meta["topics_with_message_count"]:
        md = t["topic_metadata"]
        assert md["serialization_format"] == "cdr"
        assert isinstance(md["offered_qos_profiles"], list)
        assert md["type_description_hash"].startswith("RIHS01_")
    start = meta["starting_time"]["nanoseconds_since_epoch"]
    duration = meta["duration"]["nanoseconds"]
    (file_info,) = meta["files"]
    assert file_info["path"] == "m_0.mcap" and file_info["message_count"] == total
    summary = bag_summary(bag)
    assert summary.start_ns == start and summary.end_ns == start + duration
    assert summary.counts == counts
    assert summary.message_count == total


def test_close_returns_summary_and_is_idempotent(tmp_path: Path) -> None:
    writer = BagWriter(tmp_path / "c", compression="none")
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    writer.write("/clock", serialize_message(_clock(1)), 10, 5)
    writer.write("/clock", serialize_message(_clock(2)), 20)
    first = writer.close()
    assert writer.close() is first
    assert first.counts == {"/clock": 2}
    assert first.types == {"/clock": "rosgraph_msgs/msg/Clock"}
    assert (first.start_ns, first.end_ns, first.duration_ns) == (10, 20, 10)
    assert [m.publish_time_ns for m in read_messages(tmp_path / "c")] == [5, 20]
    with pytest.raises(BagError, match="closed"):
        writer.write("/clock", b"", 30)


def test_writer_rejects_bad_use(tmp_path: Path) -> None:
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(BagError, match="not empty"):
        BagWriter(tmp_path / "full")
    with pytest.raises(BagError, match="compression"):
        BagWriter(tmp_path / "z", compression="lz4")  # type: ignore[arg-type]
    with BagWriter(tmp_path / "w") as writer:
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock", QosSpec())
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")  # same again: fine
        with pytest.raises(BagError, match="already added"):
            writer.add_topic("/clock", "nav_msgs/msg/Odometry")
        with pytest.raises(BagError, match="was not added"):
            writer.write("/nope", b"\x00\x01\x00\x00", 1)
        with pytest.raises(BagError, match="log_time_ns"):
            writer.write("/clock", b"\x00\x01\x00\x00", -1)
    with pytest.raises(BagError, match="no bag"):
        bag_summary(tmp_path / "missing")


def test_msgs_py_has_one_exception_root() -> None:
    """Every exception class msgs_py defines derives from FormationError (BagError et al.)."""
    import importlib
    import inspect
    import pkgutil

    import msgs_py
    from formation_guidance.errors import FormationError

    found = []
    for info in pkgutil.iter_modules(msgs_py.__path__, "msgs_py."):
        module = importlib.import_module(info.name)
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ == info.name and issubclass(cls, BaseException):
                found.append(cls)
                assert issubclass(cls, FormationError), f"{cls} is not a FormationError"
    assert found  # bag_check.BagCheckError at least
