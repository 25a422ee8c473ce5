"""``formation bag info|check|plot|export|diff``: on bags written here, and on damaged copies."""

from __future__ import annotations

import csv
import itertools
import shutil
from pathlib import Path

import pytest
from mcap.writer import Writer
from rclpy.serialization import serialize_message
from sample_messages import BUILDERS, DEPUTIES, _write_table_bag

from formation_guidance.cli import main as formation_main
from msgs_py.bag import BagWriter
from msgs_py.bag_check import check_bag
from msgs_py.bag_tools import bag_info, diff_bags, export_csv, format_info
from msgs_py.topics import CLOCK, TopicSpec, state_topic, topic_table

PER_TOPIC = 4


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    path = tmp_path / "flight"
    _write_table_bag(path, "zstd", per_topic=PER_TOPIC)
    return path


def _mcap(bag: Path) -> Path:
    return next(bag.glob("*.mcap"))


def test_info_lists_topics_counts_and_rates(bag: Path) -> None:
    info = bag_info(bag)
    table = topic_table("chief", DEPUTIES)
    assert {t.name: t.type_name for t in info.topics} == {s.name: s.type_name for s in table}
    assert all(t.message_count == PER_TOPIC for t in info.topics)
    assert info.message_count == PER_TOPIC * len(table)
    # _write_table_bag spaces messages 1 ms apart, len(table) messages per round
    assert info.duration_s == pytest.approx((PER_TOPIC * len(table) - 1) * 1e-3)
    clock = next(t for t in info.topics if t.name == CLOCK)
    assert clock.rate_hz == pytest.approx(1.0 / (len(table) * 1e-3))
    assert info.ros_distro == "jazzy" and info.compression == "zstd"
    text = format_info(info)
    assert "Duration:" in text and f"Messages:          {info.message_count}" in text
    assert f"Topic: {CLOCK}" in text


def test_check_accepts_a_good_bag(bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    report = check_bag(bag)
    assert report.ok, report.problems
    assert report.messages == PER_TOPIC * len(topic_table("chief", DEPUTIES))
    assert report.schemas == len({s.type_name for s in topic_table("chief", DEPUTIES)})
    assert formation_main(["bag", "check", str(bag)]) == 0
    assert "OK" in capsys.readouterr().out


def test_check_fails_on_truncated_bag(bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = _mcap(bag)
    data = file.read_bytes()
    file.write_bytes(data[: len(data) * 2 // 3])
    report = check_bag(bag)
    assert not report.ok
    assert any("truncated" in p for p in report.problems), report.problems
    assert formation_main(["bag", "check", str(bag)]) == 1
    err = capsys.readouterr().err
    assert "FAILED" in err and "truncated" in err


@pytest.mark.parametrize("where", [0.2, 0.5, 0.9])  # chunks, chunks, summary section
def test_check_fails_on_flipped_byte(
    bag: Path, capsys: pytest.CaptureFixture[str], where: float
) -> None:
    file = _mcap(bag)
    data = bytearray(file.read_bytes())
    data[int(len(data) * where)] ^= 0x5A
    file.write_bytes(bytes(data))
    assert not check_bag(bag).ok
    assert formation_main(["bag", "check", str(bag)]) == 1
    assert "corrupted" in capsys.readouterr().err


def test_check_fails_when_cut_at_a_record_boundary(tmp_path: Path) -> None:
    """No exception while reading, but no footer: a recording killed before close."""
    import io

    from mcap.stream_reader import StreamReader

    src = tmp_path / "good"
    _write_table_bag(src, "none", per_topic=2)
    data = _mcap(src).read_bytes()
    # Find where the data section ends (DataEnd) and cut right before it.
    stream = io.BytesIO(data)
    ends = [(type(record).__name__, stream.tell()) for record in StreamReader(stream).records]
    cut = next(pos for (_, pos), (nxt, _) in itertools.pairwise(ends) if nxt == "DataEnd")
    _mcap(src).write_bytes(data[:cut])
    report = check_bag(src)
    assert any("truncated" in p and "footer" in p for p in report.problems), report.problems


def test_check_reports_incomplete_schema(tmp_path: Path) -> None:
    """A schema text missing its nested definitions (what breaks Foxglove) is reported."""
    file = tmp_path / "bad.mcap"
    msg = BUILDERS["nav_msgs/msg/Odometry"](1)
    with file.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        text = "std_msgs/Header header\nstring child_frame_id\n"
        sid = w.register_schema("nav_msgs/msg/Odometry", "ros2msg", text.encode())
        cid = w.register_channel("/s", "cdr", sid, {"offered_qos_profiles": "[]"})
        w.add_message(cid, 1, serialize_message(msg), 1)
        w.finish()
    problems = " ".join(check_bag(file).problems)
    assert "differs from rosbag2" in problems
    assert "rosbag2' metadata record" in problems


def test_export_writes_one_csv_per_topic(bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "csv"
    files = export_csv(bag, out)
    assert len(files) == len(topic_table("chief", DEPUTIES))
    with (out / "chief__state.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == PER_TOPIC
    # values from test_bag._odometry(i)
    assert [float(r["pose.pose.position.x"]) for r in rows] == [6.9e6 + i for i in range(4)]
    assert rows[2]["child_frame_id"] == "sc2"
    assert float(rows[1]["pose.covariance[35]"]) == -2.0


def test_diff_equal_and_first_divergence(bag: Path, tmp_path: Path) -> None:
    same = tmp_path / "copy"
    shutil.copytree(bag, same)
    diff = diff_bags(bag, same)
    assert diff.equal and diff.compared == PER_TOPIC * len(topic_table("chief", DEPUTIES))

    # Same messages except chief state #2, shifted by 1 mm.
    other = tmp_path / "other"
    table = topic_table("chief", DEPUTIES)
    with BagWriter(other) as writer:
        for spec in table:
            writer.add_topic(spec)
        t_ns = 1
        for i in range(PER_TOPIC):
            for spec in table:
                msg = BUILDERS[spec.type_name](i)
                if spec.name == state_topic("chief") and i == 2:
                    msg.pose.pose.position.y += 1e-3
                t_ns += 7
                writer.write(spec.name, serialize_message(msg), t_ns)
    diff = diff_bags(bag, other)
    assert diff.first is not None
    assert (diff.first.topic, diff.first.index) == (state_topic("chief"), 2)
    assert diff.first.field == "pose.pose.position.y"
    assert diff_bags(bag, other, atol=2e-3).equal
    assert formation_main(["bag", "diff", str(bag), str(other)]) == 1
    assert formation_main(["bag", "diff", str(bag), str(other), "--atol", "0.002"]) == 0


def test_diff_reports_missing_messages(bag: Path, tmp_path: Path) -> None:
    short = tmp_path / "short"
    with BagWriter(short) as writer:
        writer.add_topic(TopicSpec(CLOCK, "rosgraph_msgs/msg/Clock", topic_table("c", [])[0].qos))
        writer.write(CLOCK, serialize_message(BUILDERS["rosgraph_msgs/msg/Clock"](0)), 5)
    diff = diff_bags(bag, short, topics=[CLOCK])
    assert diff.first is not None and diff.first.index == 1
    assert diff.first.value_b == "missing"


def test_plot_writes_pngs(tmp_path: Path) -> None:
    """A bag with a relative trajectory and a schedule gives four non-empty PNGs."""
    from formation_guidance.propagator import Burn
    from msgs_py.bag_plot import plot_flight, read_flight
    from msgs_py.convert import odometry_from_state, schedule_from_burns

    path = tmp_path / "rel"
    table = {s.name: s for s in topic_table("chief", ["deputy1"])}
    with BagWriter(path) as writer:
        for name in ("/deputy1/relative_state", "/deputy1/burn_schedule"):
            writer.add_topic(table[name])
        import numpy as np

        burns = [Burn(1, 10.0, 5.0, (1e-3, 0.0, 0.0))]
        writer.write(
            "/deputy1/burn_schedule",
            serialize_message(schedule_from_burns("deputy1", 0.0, burns)),
            1,
        )
        for k in range(20):
            r = np.array([10.0 * np.sin(0.3 * k), 1000.0 - 20 * k, 2.0 * np.cos(0.3 * k)])
            msg = odometry_from_state(10.0 * k, "deputy1", r, np.zeros(3), "chief_lvlh")
            writer.write("/deputy1/relative_state", serialize_message(msg), 2 + k)
    rec = read_flight(path)
    assert len(rec.relative["deputy1"]) == 20
    assert rec.schedule["deputy1"] == burns
    files = plot_flight(path, tmp_path / "plots")
    assert [f.name for f in files] == [
        "trajectory_xy.png",
        "trajectory_yz.png",
        "control.png",
        "delta_v.png",
    ]
    for f in files:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 5000


def test_cli_reports_missing_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert formation_main(["bag", "info", str(tmp_path / "nope")]) == 2
    assert "no bag" in capsys.readouterr().err
