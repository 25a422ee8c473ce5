"""``formation-recorder``: record the topic table to a rosbag2 (Jazzy) MCAP bag.

Parameters (read once at start-up):
  ``bag`` (string): output bag folder; default ``bags/flight_<YYYYmmdd_HHMMSS>``.
  ``chief`` (string, "chief") and ``deputies`` (string array, ["deputy1"]): build the table.
  ``topics`` (string array): subset of the table to record; empty = the whole table.
  ``compression`` ("zstd" | "none"): MCAP chunk compression.

Timestamps: ``log_time`` is the rmw receive time (system clock, ns since the Unix epoch, as
rosbag2 records it; never the sim clock); ``publish_time`` is the publisher's source
timestamp. Both come from the subscription's MessageInfo; receive time falls back to
``time.time_ns()``.

SIGINT and SIGTERM both stop recording cleanly: already received messages are drained, the
bag is finished and its summary logged, so the bag is valid after either signal.
"""

from __future__ import annotations

import functools
import signal
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any

# Importing msgs_py (this module's package) has already defaulted the discovery range to
# LOCALHOST; main() makes sure again right before rclpy.init.
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from msgs_py.bag import BagError, BagSummary, BagWriter
from msgs_py.ros_env import ensure_localhost_discovery
from msgs_py.topics import TopicSpec, rclpy_qos, topic_table

NODE_NAME = "formation_recorder"
COMPRESSIONS = ("zstd", "none")
SPIN_PERIOD_S = 0.1  # how often the spin loop looks at the stop flag
DRAIN_TIMEOUT_S = 1.0  # upper bound on taking already-received messages after a stop


@dataclass(frozen=True)
class RecorderConfig:
    """Validated recorder parameters."""

    bag: str
    chief: str
    deputies: tuple[str, ...]
    topics: tuple[str, ...]
    compression: str

    def selected_topics(self) -> list[TopicSpec]:
        """The rows of the topic table to record, in table order."""
        table = topic_table(self.chief, self.deputies)
        if not self.topics:
            return table
        names = {spec.name for spec in table}
        unknown = [t for t in self.topics if t not in names]
        if unknown:
            raise BagError(f"parameter 'topics': {unknown} not in the topic table {sorted(names)}")
        return [spec for spec in table if spec.name in self.topics]


def default_bag_path() -> str:
    """``bags/flight_<local time>``: a fresh folder per run, like rosbag2's default name."""
    return time.strftime("bags/flight_%Y%m%d_%H%M%S")


def make_config(
    bag: str, chief: str, deputies: list[str], topics: list[str], compression: str
) -> RecorderConfig:
    """Check parameter values; raise BagError naming the bad one."""
    if compression not in COMPRESSIONS:
        raise BagError(
            f"parameter 'compression' must be one of {COMPRESSIONS}, got {compression!r}"
        )
    if not chief:
        raise BagError("parameter 'chief' must not be empty")
    if any(not d for d in deputies):
        raise BagError(f"parameter 'deputies' has an empty name: {deputies!r}")
    config = RecorderConfig(
        bag=bag or default_bag_path(),
        chief=chief,
        deputies=tuple(deputies),
        topics=tuple(topics),
        compression=compression,
    )
    config.selected_topics()  # rejects unknown topic names now, not at the first message
    return config


class RecorderNode(Node):
    """Raw subscriptions to the selected topics, each message appended to one BagWriter."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.declare_parameter("bag", "")
        self.declare_parameter("chief", "chief")
        self.declare_parameter("deputies", ["deputy1"])
        # An empty list literal would be typed as a byte array; declare the type instead.
        self.declare_parameter("topics", Parameter.Type.STRING_ARRAY)
        self.declare_parameter("compression", "zstd")
        self.config = make_config(
            bag=self._param("bag") or "",
            chief=self._param("chief"),
            deputies=list(self._param("deputies") or []),
            topics=list(self._param("topics") or []),
            compression=self._param("compression"),
        )
        self.add_on_set_parameters_callback(self._reject_changes)

        self._writer = BagWriter(self.config.bag, compression=self.config.compression)
        self._last_log_ns = 0
        self.received = 0
        for spec in self.config.selected_topics():
            self._writer.add_topic(spec)
            self.create_subscription(
                spec.msg_class,
                spec.name,
                # partial leaves a two-argument callable, so rclpy passes MessageInfo too.
                functools.partial(self._on_message, spec.name),
                rclpy_qos(spec.qos),
                raw=True,
            )
        self.get_logger().info(
            f"recording {len(self.config.selected_topics())} topics to {self.config.bag}"
        )

    def _param(self, name: str) -> Any:
        try:
            return self.get_parameter(name).value
        except ParameterUninitializedException:
            return None  # declared by type only and not given: the caller's default applies

    def _reject_changes(self, params: list[Parameter]) -> SetParametersResult:
        # The bag and its topics are fixed when the node starts.
        names = ", ".join(p.name for p in params)
        return SetParametersResult(successful=False, reason=f"read at start-up only: {names}")

    def _on_message(self, topic: str, data: bytes, info: dict[str, Any]) -> None:
        # No default on ``info``: rclpy passes MessageInfo only if a one-argument call fails.
        received = info.get("received_timestamp") or time.time_ns()
        # Keep log times non-decreasing even if the wall clock steps back, so file order
        # equals log-time order for readers that assume it.
        log_ns = max(int(received), self._last_log_ns)
        self._last_log_ns = log_ns
        publish_ns = info.get("source_timestamp") or log_ns
        self._writer.write(topic, data, log_ns, int(publish_ns))
        self.received += 1

    def close(self) -> BagSummary:
        """Finish the bag and log what it holds. Idempotent."""
        summary = self._writer.close()
        counts = ", ".join(f"{name}: {n}" for name, n in summary.counts.items())
        self.get_logger().info(
            f"bag {summary.path} closed, {summary.message_count} messages ({counts})"
        )
        return summary


def _spin_until_stopped(node: RecorderNode, stop: threading.Event) -> None:
    while rclpy.ok() and not stop.is_set():
        rclpy.spin_once(node, timeout_sec=SPIN_PERIOD_S)
    # Take what the middleware already received before the signal, then stop.
    deadline = time.monotonic() + DRAIN_TIMEOUT_S
    while rclpy.ok() and time.monotonic() < deadline:
        before = node.received
        rclpy.spin_once(node, timeout_sec=0.02)
        if node.received == before:
            break


def main(args: list[str] | None = None) -> int:
    """Entry point of ``formation-recorder``; returns the process exit code."""
    ensure_localhost_discovery()
    # rclpy's own handlers would raise KeyboardInterrupt or shut the context down from inside a
    # callback, possibly mid-write; ours only set a flag that the spin loop checks.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    previous = {
        s: signal.signal(s, lambda _signum, _frame: stop.set())
        for s in (signal.SIGINT, signal.SIGTERM)
    }
    node: RecorderNode | None = None
    code = 0
    try:
        node = RecorderNode()
        _spin_until_stopped(node, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except BagError as exc:
        print(f"formation-recorder: {exc}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            try:
                node.close()
            finally:
                node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return code


if __name__ == "__main__":
    sys.exit(main())
