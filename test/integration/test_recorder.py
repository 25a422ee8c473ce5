"""formation-recorder over DDS: a separate process records what this process publishes, and
leaves a valid bag after SIGINT or SIGTERM. The bag is checked with rosbags (independent)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from builtin_interfaces.msg import Time
from common import init_test_context, ros_test_env, wait_for
from geometry_msgs.msg import Vector3
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock

from msgs_py.bag import bag_summary, read_raw_messages
from msgs_py.convert import state_from_odometry
from msgs_py.qos import rclpy_qos
from msgs_py.topics import CLOCK, state_topic, topic_table

pytestmark = pytest.mark.ros

N_STATES = 20
N_CLOCKS = 10
START_TIMEOUT_S = 20.0  # process start + discovery; usually ~2 s
EXIT_TIMEOUT_S = 10.0


@pytest.fixture
def ros_node() -> Iterator[Any]:
    import rclpy

    context = init_test_context()
    node = rclpy.create_node("recorder_test_publisher", context=context)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


class Recorder:
    """A formation-recorder child process with its log in a file (no pipe to fill up)."""

    def __init__(self, bag: Path, log: Path, *params: str) -> None:
        args = ["-p", f"bag:={bag}", "-p", "chief:=chief", "-p", "deputies:=['deputy1']"]
        for p in params:
            args += ["-p", p]
        self.log = log
        self._log_file = log.open("wb")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "msgs_py.recorder_node", "--ros-args", *args],
            env=ros_test_env(),
            stdout=self._log_file,
            stderr=subprocess.STDOUT,
            cwd=Path(__file__).resolve().parents[2],
        )

    def output(self) -> str:
        self._log_file.flush()
        return self.log.read_text(errors="replace")

    def alive(self) -> bool:
        if self.proc.poll() is not None:
            raise AssertionError(f"recorder exited early:\n{self.output()}")
        return True

    def stop(self, signum: int) -> int:
        self.proc.send_signal(signum)
        try:
            return self.proc.wait(timeout=EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f"recorder ignored signal {signum}:\n{self.output()}") from None

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self._log_file.close()


@pytest.fixture
def recorder_factory(tmp_path: Path) -> Iterator[Any]:
    started: list[Recorder] = []

    def start(bag: Path, *params: str) -> Recorder:
        rec = Recorder(bag, tmp_path / f"recorder{len(started)}.log", *params)
        started.append(rec)
        return rec

    yield start
    for rec in started:
        rec.close()


def _publish_and_stop(ros_node: Any, recorder: Recorder, signum: int) -> None:
    table = {spec.name: spec for spec in topic_table("chief", ["deputy1"])}
    state_pub = ros_node.create_publisher(
        Odometry, state_topic("chief"), rclpy_qos(table[state_topic("chief")].qos)
    )
    clock_pub = ros_node.create_publisher(Clock, CLOCK, rclpy_qos(table[CLOCK].qos))
    wait_for(
        lambda: (
            recorder.alive()
            and state_pub.get_subscription_count() >= 1
            and clock_pub.get_subscription_count() >= 1
        ),
        START_TIMEOUT_S,
        message=recorder.output,
    )
    for i in range(max(N_STATES, N_CLOCKS)):
        if i < N_STATES:
            msg = Odometry()
            msg.header.frame_id = "eci"
            msg.child_frame_id = "chief"
            msg.pose.pose.position.x = 7.0e6 + i
            msg.twist.twist.linear.y = 7.5e3
            state_pub.publish(msg)
        if i < N_CLOCKS:
            clock_pub.publish(Clock(clock=Time(sec=i, nanosec=1)))
    # Reliable QoS: once acknowledged, the samples are in the recorder's reader cache.
    for pub in (state_pub, clock_pub):
        assert pub.wait_for_all_acked(Duration(seconds=5.0)), recorder.output()
    assert recorder.stop(signum) == 0, recorder.output()


def _check_bag(bag: Path, expected_topics: set[str]) -> None:
    types = {spec.name: spec.type_name for spec in topic_table("chief", ["deputy1"])}
    states: list[float] = []
    clocks: list[int] = []
    log_times: list[int] = []
    with AnyReader([bag]) as reader:  # reads metadata.yaml and our schema text
        assert {c.topic for c in reader.connections} == expected_topics
        for c in reader.connections:
            assert c.msgtype == types[c.topic]
        for connection, timestamp, raw in reader.messages():
            log_times.append(timestamp)
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.topic == state_topic("chief"):
                state = state_from_odometry(msg)  # the decoder reads rosbags' objects too
                assert state.name == "chief"
                states.append(state.r_m[0])
            elif connection.topic == CLOCK:
                clocks.append(msg.clock.sec)
    assert states == [7.0e6 + i for i in range(N_STATES)]
    assert clocks == list(range(N_CLOCKS))
    assert log_times == sorted(log_times)  # file order is log-time order
    summary = bag_summary(bag)
    counts = {t: 0 for t in expected_topics} | {state_topic("chief"): N_STATES, CLOCK: N_CLOCKS}
    assert summary.counts == counts
    # publish time is the sender's stamp (MessageInfo), not a copy of the receive time, and
    # not after it (same host clock)
    raw = list(read_raw_messages(bag))
    assert all(0 < m.publish_time_ns <= m.log_time_ns for m in raw)
    assert any(m.publish_time_ns < m.log_time_ns for m in raw)


def test_recorder_sigint_whole_table(ros_node: Any, recorder_factory: Any, tmp_path: Path) -> None:
    bag = tmp_path / "flight_int"
    recorder = recorder_factory(bag)
    _publish_and_stop(ros_node, recorder, signal.SIGINT)
    _check_bag(bag, {spec.name for spec in topic_table("chief", ["deputy1"])})
    assert "closed" in recorder.output()  # the summary is logged on close


def test_recorder_sigterm_topic_subset(
    ros_node: Any, recorder_factory: Any, tmp_path: Path
) -> None:
    bag = tmp_path / "flight_term"
    recorder = recorder_factory(
        bag, f"topics:=['{state_topic('chief')}', '{CLOCK}']", "compression:=none"
    )
    _publish_and_stop(ros_node, recorder, signal.SIGTERM)
    _check_bag(bag, {state_topic("chief"), CLOCK})


def test_recorder_rejects_unknown_topic(recorder_factory: Any, tmp_path: Path) -> None:
    bag = tmp_path / "bad"
    recorder = recorder_factory(bag, "topics:=['/nope']")
    code = recorder.proc.wait(timeout=START_TIMEOUT_S)
    assert code != 0
    assert "/nope" in recorder.output()
    assert not bag.exists()


N_BURST = 10_000
BURST_RATE_HZ = 1000.0


@pytest.mark.slow
def test_recorder_no_loss_10000_messages_at_1khz(
    ros_node: Any, recorder_factory: Any, tmp_path: Path
) -> None:
    """10,000 reliable messages paced at 1 kHz: the bag holds every one, in order."""
    import time

    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    bag = tmp_path / "burst"
    recorder = recorder_factory(bag, f"topics:=['{CLOCK}']")
    # Reliable, keep_all on the publisher: nothing may be dropped on the sending side either.
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_ALL, depth=1, reliability=ReliabilityPolicy.RELIABLE
    )
    pub = ros_node.create_publisher(Clock, CLOCK, qos)
    wait_for(
        lambda: recorder.alive() and pub.get_subscription_count() >= 1,
        START_TIMEOUT_S,
        message=recorder.output,
    )
    start = time.perf_counter()
    for i in range(N_BURST):
        # Pace against the schedule, not per message, so a slow moment does not stretch it.
        while time.perf_counter() < start + i / BURST_RATE_HZ:
            pass
        pub.publish(Clock(clock=Time(sec=i // 1000, nanosec=(i % 1000) * 1_000_000)))
    assert pub.wait_for_all_acked(Duration(seconds=30.0)), recorder.output()
    assert recorder.stop(signal.SIGINT) == 0, recorder.output()
    assert bag_summary(bag).counts == {CLOCK: N_BURST}
    received = []
    with AnyReader([bag]) as reader:
        for connection, _t, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            received.append(msg.clock.sec * 1000 + msg.clock.nanosec // 1_000_000)
    assert received == list(range(N_BURST))


def test_recorder_discovers_topics_and_records_offered_qos(
    ros_node: Any, recorder_factory: Any, tmp_path: Path
) -> None:
    """all_topics: a topic outside the table is found on the graph and recorded with the QoS
    each of its publishers offers; scenario: chief and deputies come from the scenario."""
    import yaml
    from geometry_msgs.msg import Twist
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    extra = "/extra/twist"
    reliable = ros_node.create_publisher(Twist, extra, QoSProfile(depth=5))
    best_effort = ros_node.create_publisher(
        Twist, extra, QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    )
    bag = tmp_path / "all"
    recorder = recorder_factory(
        bag, "all_topics:=true", "discovery_period_s:=0.2", "scenario:=canx45_ato1000_ato500"
    )
    wait_for(
        lambda: (
            recorder.alive()
            and reliable.get_subscription_count() >= 1
            and best_effort.get_subscription_count() >= 1
        ),
        START_TIMEOUT_S,
        message=recorder.output,
    )
    for k in range(5):
        reliable.publish(Twist(linear=Vector3(x=float(k))))
    assert reliable.wait_for_all_acked(Duration(seconds=5.0))
    assert recorder.stop(signal.SIGINT) == 0, recorder.output()
    counts = bag_summary(bag).counts
    assert counts[extra] == 5
    table = {spec.name for spec in topic_table("chief", ["deputy1"])}
    assert table <= set(counts)  # the scenario's whole table, registered even without messages
    assert "/rosout" not in counts and "/parameter_events" not in counts
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    (topic,) = [
        t for t in meta["topics_with_message_count"] if t["topic_metadata"]["name"] == extra
    ]
    offered = topic["topic_metadata"]["offered_qos_profiles"]
    assert sorted(p["reliability"] for p in offered) == ["best_effort", "reliable"]
    # DDS discovery does not carry history/depth, and this topic is not in the table.
    assert all(p["history"] == "unknown" for p in offered)


def test_managed_recorder_records_only_while_active(ros_node, recorder_factory, tmp_path):
    """Lifecycle: nothing is recorded before activate (the bag opens at configure), a
    deactivate pauses, an activate resumes, shutdown (SIGINT) finishes the bag."""
    from rclpy.executors import SingleThreadedExecutor

    from msgs_py.lifecycle_client import LifecycleClient

    bag = tmp_path / "bag"
    rec = recorder_factory(bag, "managed:=true", "topics:=['/clock']")
    ex = SingleThreadedExecutor(context=ros_node.context)
    ex.add_node(ros_node)
    life = LifecycleClient(ros_node, ex, "formation_recorder", alive=rec.alive)
    spec = {s.name: s for s in topic_table("chief", ["deputy1"])}[CLOCK]
    pub = ros_node.create_publisher(Clock, CLOCK, rclpy_qos(spec.qos))
    stamp = iter(range(1, 1000))

    def publish(n: int) -> list[int]:
        sent = [next(stamp) for _ in range(n)]
        for sec in sent:
            pub.publish(Clock(clock=Time(sec=sec)))
        end = time.monotonic() + 0.5  # reliable, keep-all: taken by then
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        return sent

    assert life.get_state(START_TIMEOUT_S) == "unconfigured"
    life.change_state("configure")
    wait_for(lambda: pub.get_subscription_count() >= 1, START_TIMEOUT_S, message=rec.output)
    publish(3)  # inactive: not recorded
    life.change_state("activate")
    kept = publish(4)
    life.change_state("deactivate")
    publish(3)
    life.change_state("activate")
    kept += publish(4)
    assert rec.stop(signal.SIGINT) == 0, rec.output()
    ex.remove_node(ros_node)
    from msgs_py.bag import read_messages

    secs = [m.message.clock.sec for m in read_messages(bag, topics=[CLOCK])]
    assert secs == kept, rec.output()
