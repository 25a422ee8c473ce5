"""``formation-player``: publish a recorded bag back onto DDS (like ``ros2 bag play``).

Parameters (read once at start-up):
  ``bag`` (string, required): bag folder or .mcap file.
  ``rate`` (double, 1.0): playback speed; the recorded (log-time) spacing is divided by it.
    0 plays as fast as possible.
  ``topics`` (string array): play only these recorded topics; empty = all.
  ``remap`` (string array): ``"/from:=/to"`` pairs applied to the recorded names (ROS remap
    rules, ``--ros-args -r /from:=/to``, work as well).
  ``clock`` ("bag" | "log_time" | "none", "bag"): ``bag`` replays the recorded /clock (the
    sim clock) with everything else; ``log_time`` drops it and publishes /clock from each
    message's log time instead (``ros2 bag play --clock``); ``none`` drops it.
  ``wait_for_subscribers`` (int, 0): before playing, wait until every played topic has at
    least this many subscribers (at most ``wait_timeout_s``, default 30 s, then exit 3).
  ``start_delay_s`` (double, 0): wall seconds to wait after that (``ros2 bag play --delay``).
    A publisher sees a subscriber before that subscriber has matched the publisher; volatile
    messages sent in between are lost to it, so give a late-starting node a moment.
  ``exit_at_end`` (bool, true): exit after the last message once reliable subscribers have
    acknowledged it (at most ``ack_timeout_s``, default 5 s).

Each topic is published with the QoS its recorded ``offered_qos_profiles`` describe, adapted
as rosbag2's player does (``msgs_py.qos.adapted_qos``); messages are the recorded raw CDR
bytes, unchanged. A latched (transient-local) topic keeps its recorded depth for late
joiners, so each of its samples waits for the reliable readers' acknowledgement (at most
LATCHED_ACK_TIMEOUT_S) before the next is played: none is replaced unread. The core (which
messages, in which order, when) is :func:`playback_schedule`, which has no rclpy dependency.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import yaml
from mcap.reader import make_reader

from formation_guidance.errors import BagError
from msgs_py.bag import mcap_files
from msgs_py.topics import CLOCK

NODE_NAME = "formation_player"
CLOCK_MODES = ("bag", "log_time", "none")
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
LATCHED_ACK_TIMEOUT_S = 0.5  # wall s a latched sample waits for acks before the next


@dataclass(frozen=True)
class PlayerConfig:
    bag: str
    rate: float
    topics: tuple[str, ...]
    remap: dict[str, str]
    clock: str
    wait_for_subscribers: int
    wait_timeout_s: float
    start_delay_s: float
    exit_at_end: bool
    ack_timeout_s: float


@dataclass(frozen=True)
class RecordedTopic:
    """A recorded channel: name, type and the offered QoS profiles stored with it."""

    name: str
    type_name: str
    offered_qos: list[dict[str, Any]]


def parse_remap(pairs: list[str]) -> dict[str, str]:
    """``["/a:=/b"]`` -> ``{"/a": "/b"}``; BagError naming the bad entry."""
    out = {}
    for pair in pairs:
        src, sep, dst = pair.partition(":=")
        if not sep or not src or not dst:
            raise BagError(f"parameter 'remap': entry {pair!r} is not '/from:=/to'")
        out[src] = dst
    return out


def make_config(
    bag: str,
    rate: float,
    topics: list[str],
    remap: list[str],
    clock: str,
    wait_for_subscribers: int = 0,
    wait_timeout_s: float = 30.0,
    start_delay_s: float = 0.0,
    exit_at_end: bool = True,
    ack_timeout_s: float = 5.0,
) -> PlayerConfig:
    """Check parameter values; raise BagError naming the bad one."""
    if not bag:
        raise BagError("parameter 'bag' is required")
    mcap_files(bag)  # raises with the path when there is no bag
    if not rate >= 0:
        raise BagError(f"parameter 'rate' must be >= 0 (0 = as fast as possible), got {rate}")
    if clock not in CLOCK_MODES:
        raise BagError(f"parameter 'clock' must be one of {CLOCK_MODES}, got {clock!r}")
    if wait_for_subscribers < 0:
        raise BagError(f"parameter 'wait_for_subscribers' must be >= 0: {wait_for_subscribers}")
    if not start_delay_s >= 0:
        raise BagError(f"parameter 'start_delay_s' must be >= 0, got {start_delay_s}")
    return PlayerConfig(
        bag,
        float(rate),
        tuple(topics),
        parse_remap(remap),
        clock,
        int(wait_for_subscribers),
        float(wait_timeout_s),
        float(start_delay_s),
        bool(exit_at_end),
        float(ack_timeout_s),
    )


def recorded_topics(bag: str | os.PathLike[str]) -> dict[str, RecordedTopic]:
    """Every channel of a bag with its type and recorded offered QoS (from the MCAP summary)."""
    out: dict[str, RecordedTopic] = {}
    for file in mcap_files(bag):
        with file.open("rb") as f:
            summary = make_reader(f).get_summary()
        if summary is None:
            raise BagError(f"{file} has no summary section (run 'formation bag check')")
        for ch in summary.channels.values():
            schema = summary.schemas.get(ch.schema_id)
            try:
                qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "")) or []
            except yaml.YAMLError as exc:
                raise BagError(f"{file}: {ch.topic}: bad offered_qos_profiles: {exc}") from exc
            out.setdefault(ch.topic, RecordedTopic(ch.topic, schema.name if schema else "", qos))
    return out


def selected_topics(config: PlayerConfig, recorded: dict[str, RecordedTopic]) -> list[str]:
    """Recorded topics to play, after the topic filter and the clock mode."""
    if unknown := [t for t in config.topics if t not in recorded]:
        raise BagError(f"parameter 'topics': {unknown} not in the bag {sorted(recorded)}")
    names = list(config.topics) if config.topics else sorted(recorded)
    if config.clock != "bag":
        names = [n for n in names if n != CLOCK]
    return names


def playback_schedule(
    bag: str | os.PathLike[str], topics: list[str], rate: float
) -> Iterator[tuple[float, str, bytes, int]]:
    """(wall offset s from the start, topic, raw CDR, log time ns) in log-time order.

    The offset is (log_time - first log_time) / rate; 0 for every message when rate is 0.
    """
    first: int | None = None
    for file in mcap_files(bag):
        with file.open("rb") as f:
            reader = make_reader(f)
            for _schema, channel, message in reader.iter_messages(
                topics=topics, log_time_order=True
            ):
                if first is None:
                    first = message.log_time
                offset = (message.log_time - first) * 1e-9 / rate if rate > 0 else 0.0
                yield offset, channel.topic, message.data, message.log_time


def _make_node() -> Any:
    import rclpy
    from rclpy.duration import Duration
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy
    from rosgraph_msgs.msg import Clock

    from msgs_py.node_common import declare
    from msgs_py.qos import adapted_qos, rclpy_qos
    from msgs_py.topics import STREAM_QOS, message_class

    class PlayerNode(Node):
        def __init__(self) -> None:
            super().__init__(NODE_NAME)
            self.config = make_config(
                bag=declare(self, "bag", "", "bag folder or .mcap file"),
                rate=float(declare(self, "rate", 1.0, "speed factor; 0 = as fast as possible")),
                # A [""] default types the parameter as a string array; "" entries are ignored.
                topics=[t for t in declare(self, "topics", [""], "topics to play") if t],
                remap=[r for r in declare(self, "remap", [""], "'/from:=/to' pairs") if r],
                clock=declare(self, "clock", "bag", "bag | log_time | none"),
                wait_for_subscribers=int(
                    declare(self, "wait_for_subscribers", 0, "subscribers each topic needs first")
                ),
                wait_timeout_s=float(
                    declare(self, "wait_timeout_s", 30.0, "wall s to wait for subscribers")
                ),
                start_delay_s=float(
                    declare(self, "start_delay_s", 0.0, "wall s to wait before playing")
                ),
                exit_at_end=bool(
                    declare(self, "exit_at_end", True, "exit after the last message")
                ),
                ack_timeout_s=float(
                    declare(self, "ack_timeout_s", 5.0, "wall s to wait for acks at the end")
                ),
            )
            self.recorded = recorded_topics(self.config.bag)
            self.topics = selected_topics(self.config, self.recorded)
            self.exit_code = 0
            self._pubs: dict[str, Any] = {}
            self._latched: set[str] = set()
            for name in self.topics:
                rec = self.recorded[name]
                qos = adapted_qos(rec.offered_qos)
                if qos.durability == DurabilityPolicy.VOLATILE:
                    # Recorded reliability, durability and depth, but KEEP_ALL history: fast
                    # playback must not overwrite samples a reliable reader has not yet
                    # acknowledged (history is not part of QoS matching). Latched topics keep
                    # their depth so late joiners get only the last samples, as recorded.
                    qos.history = HistoryPolicy.KEEP_ALL
                else:
                    self._latched.add(name)
                self._pubs[name] = self.create_publisher(
                    message_class(rec.type_name), self.config.remap.get(name, name), qos
                )
            self._clock_pub = None
            if self.config.clock == "log_time":
                self._clock_pub = self.create_publisher(Clock, CLOCK, rclpy_qos(STREAM_QOS))
            self.played = 0

        def _wait_for_subscribers(self) -> bool:
            need = self.config.wait_for_subscribers
            if need <= 0:
                return True
            deadline = time.monotonic() + self.config.wait_timeout_s
            while rclpy.ok():
                missing = [n for n, p in self._pubs.items() if p.get_subscription_count() < need]
                if not missing:
                    return True
                if time.monotonic() > deadline:
                    self.get_logger().error(
                        f"no {need} subscriber(s) on {missing} after {self.config.wait_timeout_s}s"
                    )
                    return False
                rclpy.spin_once(self, timeout_sec=0.05)
            return False

        def spin(self) -> None:
            if not self._wait_for_subscribers():
                self.exit_code = 3
                return
            delay_end = time.monotonic() + self.config.start_delay_s
            while rclpy.ok() and time.monotonic() < delay_end:
                rclpy.spin_once(self, timeout_sec=max(0.0, delay_end - time.monotonic()))
            rate = "as fast as possible" if self.config.rate == 0 else f"at {self.config.rate}x"
            self.get_logger().info(
                f"playing {len(self.topics)} topics of {self.config.bag} {rate}"
            )
            ack_timeout = Duration(seconds=self.config.ack_timeout_s)
            latched_ack = Duration(seconds=min(LATCHED_ACK_TIMEOUT_S, self.config.ack_timeout_s))
            start = time.monotonic()
            for offset, topic, data, log_ns in playback_schedule(
                self.config.bag, self.topics, self.config.rate
            ):
                while rclpy.ok() and (wait := start + offset - time.monotonic()) > 0:
                    time.sleep(min(wait, 0.05))
                if not rclpy.ok():
                    return
                if self._clock_pub is not None:
                    clock = Clock()
                    clock.clock.sec, clock.clock.nanosec = divmod(log_ns, 1_000_000_000)
                    self._clock_pub.publish(clock)
                self._pubs[topic].publish(data)  # bytes: rclpy publishes them as serialized
                if topic in self._latched:
                    # A latched topic keeps its recorded depth (often 1) for late joiners, so
                    # its next sample would replace this one in the writer's history before a
                    # reliable reader acknowledged it (a recorder lost one of 30 at rate 0).
                    # Latched topics are sparse: one acknowledgement wait per sample.
                    self._pubs[topic].wait_for_all_acked(latched_ack)
                self.played += 1
            self.get_logger().info(f"played {self.played} messages")
            for name, pub in self._pubs.items():
                if not pub.wait_for_all_acked(ack_timeout):
                    self.get_logger().warn(f"{name}: not every subscriber acknowledged in time")
            if not self.config.exit_at_end:
                rclpy.spin(self)

    return PlayerNode()


def main(args: list[str] | None = None) -> None:
    """Entry point of ``formation-player``."""
    from msgs_py.node_common import run_node

    try:
        code = run_node(_make_node, args)
    except BagError as exc:  # run_node reports FormationError and ValueError itself
        print(f"formation-player: {exc}", file=sys.stderr)
        code = 2
    raise SystemExit(code)


if __name__ == "__main__":
    main()
