"""formation-player over DDS: player -> recorder reproduces a bag; topic selection, remapping,
rate and /clock from log times."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml
from common import init_test_context, ros_test_env, wait_for
from rclpy.serialization import serialize_message
from sample_messages import BUILDERS, DEPUTIES, _write_table_bag
from test_recorder import START_TIMEOUT_S, Recorder

from msgs_py.bag import BagWriter
from msgs_py.bag_tools import diff_bags
from msgs_py.convert import state_from_odometry
from msgs_py.topics import CLOCK, LATCHED_QOS, burn_schedule_topic, state_topic, topic_table

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
PLAY_TIMEOUT_S = 60.0
# A publisher counts a subscriber before that subscriber has matched it back; volatile
# messages sent in between are lost. A margin for loaded machines (see formation-player).
MATCH_DELAY_S = 1.0


def _player(tmp_path: Path, name: str, *params: str) -> tuple[subprocess.Popen, Path]:
    args: list[str] = []
    for p in params:
        args += ["-p", p]
    log = tmp_path / f"{name}.log"
    proc = subprocess.Popen(
        [sys.executable, "-m", "msgs_py.player_node", "--ros-args", *args],
        env=ros_test_env(),
        stdout=log.open("wb"),
        stderr=subprocess.STDOUT,
        cwd=REPO,
    )
    return proc, log


def _wait_exit(proc: subprocess.Popen, log: Path) -> int:
    try:
        return proc.wait(timeout=PLAY_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise AssertionError(f"player did not finish:\n{log.read_text()}") from None


def test_player_to_recorder_reproduces_bag(tmp_path: Path) -> None:
    source = tmp_path / "source"
    _write_table_bag(source, "zstd", per_topic=30)
    copy = tmp_path / "copy"
    recorder = Recorder(
        copy, tmp_path / "recorder.log", f"deputies:={list(DEPUTIES)}".replace(" ", "")
    )
    try:
        wait_for(recorder.alive, 2.0)
        player, log = _player(
            tmp_path,
            "player",
            f"bag:={source}",
            "rate:=0.0",
            "wait_for_subscribers:=1",
            f"start_delay_s:={MATCH_DELAY_S}",
        )
        assert _wait_exit(player, log) == 0, log.read_text()
        assert "played" in log.read_text()
        assert recorder.stop(signal.SIGINT) == 0, recorder.output()
    finally:
        recorder.close()
    diff = diff_bags(source, copy)
    assert diff.equal, diff.first and diff.first.describe()
    assert diff.compared == 30 * len(topic_table("chief", DEPUTIES))
    # The recorded QoS of the latched topic survives the round trip.
    meta = yaml.safe_load((copy / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    qos = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
        for t in meta["topics_with_message_count"]
    }
    (latched,) = qos[burn_schedule_topic("deputy1")]
    assert latched["durability"] == "transient_local" and latched["depth"] == LATCHED_QOS.depth


def _spaced_bag(path: Path, n: int, spacing_ns: int) -> None:
    table = {s.name: s for s in topic_table("chief", ["deputy1"])}
    with BagWriter(path) as writer:
        for name in (CLOCK, state_topic("chief"), state_topic("deputy1")):
            writer.add_topic(table[name])
        t0 = 1_700_000_000_000_000_000
        for i in range(n):
            for name, builder in (
                (CLOCK, BUILDERS["rosgraph_msgs/msg/Clock"]),
                (state_topic("chief"), BUILDERS["nav_msgs/msg/Odometry"]),
                (state_topic("deputy1"), BUILDERS["nav_msgs/msg/Odometry"]),
            ):
                writer.write(name, serialize_message(builder(i)), t0 + i * spacing_ns)


def test_player_selection_remap_rate_and_log_time_clock(tmp_path: Path) -> None:
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from msgs_py.qos import rclpy_qos
    from msgs_py.topics import STREAM_QOS

    n, spacing_ns, rate = 6, 200_000_000, 2.0
    bag = tmp_path / "spaced"
    _spaced_bag(bag, n, spacing_ns)
    context = init_test_context()
    node = rclpy.create_node("player_test_listener", context=context)
    got: dict[str, list[tuple[float, Any]]] = {"state": [], "clock": [], "deputy": []}

    def keep(key: str) -> Any:
        return lambda msg: got[key].append((time.monotonic(), msg))

    qos = rclpy_qos(STREAM_QOS)
    node.create_subscription(Odometry, "/replayed/state", keep("state"), qos)
    node.create_subscription(Odometry, state_topic("deputy1"), keep("deputy"), qos)
    node.create_subscription(Clock, CLOCK, keep("clock"), qos)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        player, log = _player(
            tmp_path,
            "player",
            f"bag:={bag}",
            f"rate:={rate}",
            f"topics:=['{state_topic('chief')}']",
            f"remap:=['{state_topic('chief')}:=/replayed/state']",
            "clock:=log_time",
            "wait_for_subscribers:=1",
            f"start_delay_s:={MATCH_DELAY_S}",
        )
        wait_for(
            lambda: executor.spin_once(timeout_sec=0.05) or len(got["state"]) >= n,
            START_TIMEOUT_S,
            message=lambda: log.read_text(),
        )
        assert _wait_exit(player, log) == 0, log.read_text()
        executor.spin_once(timeout_sec=0.2)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    xs = [state_from_odometry(m).r_m[0] for _, m in got["state"]]
    assert xs == [6.9e6 + i for i in range(n)]
    assert got["deputy"] == []  # not selected
    # /clock comes from the log times (the recorded /clock topic was not selected)
    clocks = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for _, m in got["clock"]]
    assert clocks == [1_700_000_000_000_000_000 + i * spacing_ns for i in range(n)]
    # Timing: recorded spacing / rate is a lower bound on the replay's spread (no upper bound:
    # the machine may be slow).
    spread = got["state"][-1][0] - got["state"][0][0]
    assert spread >= 0.9 * (n - 1) * spacing_ns * 1e-9 / rate


def test_player_rejects_bad_parameters(tmp_path: Path) -> None:
    bag = tmp_path / "b"
    _spaced_bag(bag, 2, 1000)
    for params in (
        ("bag:=/nonexistent/bag",),
        (f"bag:={bag}", "rate:=-1.0"),
        (f"bag:={bag}", "topics:=['/nope']"),
        (f"bag:={bag}", "clock:=wall"),
    ):
        proc, log = _player(tmp_path, "bad", *params)
        assert _wait_exit(proc, log) == 2, (params, log.read_text())
        text = log.read_text()
        assert any(key in text for key in ("bag", "rate", "topics", "clock")), text
