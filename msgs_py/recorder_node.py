"""``formation-recorder``: record the topic table to a rosbag2 (Jazzy) MCAP bag.

A managed (lifecycle) node: configure opens the bag, activate records, deactivate pauses,
cleanup/shutdown finish the bag; unless ``managed`` is true it configures and activates
itself at start-up (msgs_py/node_common.py).

Parameters (read at configure):
  ``bag`` (string): output bag folder; default ``bags/flight_<YYYYmmdd_HHMMSS>``.
  ``scenario`` (string, ""): built-in name or path; when set, chief and deputies come from it.
  ``chief`` (string, "chief") and ``deputies`` (string array, ["deputy1"]): build the table.
  ``topics`` (string array): subset of the table to record; empty = the whole table.
  ``all_topics`` (bool, false): also record every topic discovered on the graph (checked
  every ``discovery_period_s``, default 1.0 s) whose type has a .msg definition here, except
  ``exclude`` (default ["/rosout", "/parameter_events"]).
  ``compression`` ("zstd" | "none"): MCAP chunk compression.

QoS: table topics are subscribed with the table's reliability and durability and KEEP_ALL
history, so a reliable publisher is flow-controlled rather than overwritten (no loss);
discovered topics adapt to their publishers as rosbag2 does. A topic's channel is registered
at its first message with the QoS each publisher actually offers (from the graph; history
and depth, which DDS discovery does not carry, from the table); topics that never got a
message are registered at close with the table's QoS.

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

# rcl reads the discovery range at init, not at import: main() defaults it to LOCALHOST
# right before rclpy.init.
import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterUninitializedException,
)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription

from formation_guidance.errors import BagError, FormationError
from msgs_py.bag import BagSummary, BagWriter
from msgs_py.msg_definitions import message_definition_text
from msgs_py.node_common import (
    ReleasesStateMachine,
    bring_up,
    init_rclpy,
    refuse_unknown_parameters,
    release,
    shut_down,
    spin_once_unless_stopped,
    take_pending,
    transition,
    wait_subscriptions,
)
from msgs_py.qos import adapted_qos, offered_qos_from_graph, qos_profile_dict
from msgs_py.ros_env import ensure_localhost_discovery
from msgs_py.topics import QosSpec, TopicSpec, topic_table

NODE_NAME = "formation_recorder"
COMPRESSIONS = ("zstd", "none")
SERVICE_PERIOD_S = 0.05  # wall s between executor spins (services, timers) and flag checks
CHUNK_PERIOD_S = 1.0  # wall s: the most a SIGKILL can lose (formation bag recover)
BATCH_PERIOD_S = 0.02  # wall s between takes while messages flow
DRAIN_TIMEOUT_S = 1.0  # upper bound on taking already-received messages after a stop
DEFAULT_EXCLUDE = ("/rosout", "/parameter_events")  # every node's own chatter


@dataclass(frozen=True)
class RecorderConfig:
    """Validated recorder parameters."""

    bag: str
    chief: str
    deputies: tuple[str, ...]
    topics: tuple[str, ...]
    compression: str
    all_topics: bool = False
    discovery_period_s: float = 1.0
    exclude: tuple[str, ...] = DEFAULT_EXCLUDE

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


def scenario_spacecraft(scenario: str) -> tuple[str, list[str]]:
    """(chief, deputies) of a built-in scenario name or path; BagError naming the parameter."""
    from formation_guidance.errors import FormationError
    from formation_guidance.scenario import load_scenario

    try:
        sc = load_scenario(scenario)
    except (FormationError, OSError) as exc:
        raise BagError(f"parameter 'scenario': {exc}") from exc
    return sc.chief_name, [d.name for d in sc.deputies]


def default_bag_path() -> str:
    """``bags/flight_<local time>``: a fresh folder per run, like rosbag2's default name."""
    return time.strftime("bags/flight_%Y%m%d_%H%M%S")


def make_config(
    bag: str,
    chief: str,
    deputies: list[str],
    topics: list[str],
    compression: str,
    all_topics: bool = False,
    discovery_period_s: float = 1.0,
    exclude: tuple[str, ...] = DEFAULT_EXCLUDE,
) -> RecorderConfig:
    """Check parameter values; raise BagError naming the bad one."""
    if not discovery_period_s > 0:
        raise BagError(f"parameter 'discovery_period_s' must be > 0, got {discovery_period_s}")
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
        all_topics=all_topics,
        discovery_period_s=discovery_period_s,
        exclude=tuple(exclude),
    )
    config.selected_topics()  # rejects unknown topic names now, not at the first message
    return config


class RecorderNode(ReleasesStateMachine, LifecycleNode):
    """Raw subscriptions to the selected topics, each message appended to one BagWriter.

    Managed: configure checks the parameters, opens the bag and subscribes; activate
    records; deactivate pauses (messages received meanwhile are not written); cleanup and
    shutdown finish the bag (a new bag path may be set while unconfigured)."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)

        def param(name: str, default: Any, description: str) -> None:
            try:
                self.declare_parameter(name, default, ParameterDescriptor(description=description))
            except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
                raise BagError(f"parameter {name!r}: {exc}") from None

        param("bag", "", "output bag folder; empty: bags/flight_<YYYYmmdd_HHMMSS>")
        param("scenario", "", "built-in name or path; sets chief and deputies")
        param("chief", "chief", "chief name (topic table), unless scenario is set")
        param("deputies", ["deputy1"], "deputy names (topic table), unless scenario is set")
        # An empty list literal would be typed as a byte array; declare the type instead.
        param("topics", Parameter.Type.STRING_ARRAY, "subset of the table; empty: all of it")
        param("compression", "zstd", "MCAP chunk compression: zstd | none")
        param("all_topics", False, "also record every topic discovered on the graph")
        param("discovery_period_s", 1.0, "wall s between graph discoveries (all_topics)")
        param("exclude", list(DEFAULT_EXCLUDE), "topics never recorded by discovery")
        param("managed", False, "wait unconfigured for lifecycle transitions")
        self.managed = bool(self._param("managed"))
        self.add_on_set_parameters_callback(self._reject_changes)
        self.transition_error: Exception | None = None
        self._writer: BagWriter | None = None
        self._owned: list = []
        self._active = False
        self.received = 0
        self.paused_drops = 0  # messages received while inactive, not written

    # -- lifecycle ----------------------------------------------------------------------------

    def on_configure(self, state) -> TransitionCallbackReturn:
        return transition(self, "configure", self._configure)

    def on_activate(self, state) -> TransitionCallbackReturn:
        self._active = True
        self.get_logger().info(f"recording to {self.config.bag}")
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self._active = False
        self.get_logger().info("paused")
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self.close()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self.close()
        return TransitionCallbackReturn.SUCCESS

    def _configure(self) -> None:
        chief, deputies = self._param("chief"), list(self._param("deputies") or [])
        if self._param("scenario"):
            chief, deputies = scenario_spacecraft(self._param("scenario"))
        self.config = make_config(
            bag=self._param("bag") or "",
            chief=chief,
            deputies=deputies,
            topics=list(self._param("topics") or []),
            compression=self._param("compression"),
            all_topics=bool(self._param("all_topics")),
            discovery_period_s=float(self._param("discovery_period_s")),
            exclude=tuple(self._param("exclude") or ()),
        )
        refuse_unknown_parameters(self)  # before the bag exists: nothing is left behind
        # A chunk at least every CHUNK_PERIOD_S: a killed recorder loses at most that much.
        self._writer = BagWriter(
            self.config.bag, compression=self.config.compression, chunk_period_s=CHUNK_PERIOD_S
        )
        self._last_log_ns = 0
        self._table: dict[str, TopicSpec] = {}
        self._subscribed: set[str] = set()
        for spec in self.config.selected_topics():
            self._subscribe(spec, adapted_qos([qos_profile_dict(spec.qos)], keep_all=True))
            self._table[spec.name] = spec
        if self.config.all_topics:
            self._discover()
            self._owned.append(self.create_timer(self.config.discovery_period_s, self._discover))
        self.get_logger().info(
            f"bag {self.config.bag}: {len(self._subscribed)} topics"
            + (" (and every topic discovered)" if self.config.all_topics else "")
        )

    def recording_subscriptions(self) -> list:
        """The subscriptions whose messages go to the bag (none before configure)."""
        return [e for e in self._owned if isinstance(e, Subscription)]

    def _subscribe(self, spec: TopicSpec, qos: Any) -> None:
        sub = self.create_subscription(
            spec.msg_class,
            spec.name,
            # partial leaves a two-argument callable, so rclpy passes MessageInfo too.
            functools.partial(self._on_message, spec),
            qos,
            raw=True,
        )
        self._owned.append(sub)
        self._subscribed.add(spec.name)

    def _discover(self) -> None:
        """Subscribe to newly seen topics whose type this machine can describe."""
        for name, types in self.get_topic_names_and_types():
            if name in self._subscribed or name in self.config.exclude or len(types) != 1:
                continue
            try:
                message_definition_text(types[0])
                spec = TopicSpec(name, types[0], QosSpec())
                spec.msg_class  # noqa: B018 - the import is the check
            except (BagError, ImportError, AttributeError, ValueError) as exc:
                self.get_logger().warn(f"not recording {name} ({types[0]}): {exc}", once=True)
                self._subscribed.add(name)  # do not retry every period
                continue
            offered = offered_qos_from_graph(self, name, None)
            if not offered:
                continue  # a subscriber-only topic: wait for a publisher
            self._subscribe(spec, adapted_qos(offered, keep_all=True))
            self.get_logger().info(f"discovered {name} ({types[0]}), recording it")

    def _param(self, name: str) -> Any:
        try:
            return self.get_parameter(name).value
        except ParameterUninitializedException:
            return None  # declared by type only and not given: the caller's default applies

    def _reject_changes(self, params: list[Parameter]) -> SetParametersResult:
        # The bag and its topics are fixed once configured (and the first declarations
        # pass through here too: only refuse once a bag is open).
        if self._writer is None:
            return SetParametersResult(successful=True)
        names = ", ".join(p.name for p in params)
        return SetParametersResult(
            successful=False, reason=f"read at configure only (cleanup first): {names}"
        )

    def _on_message(self, spec: TopicSpec, data: bytes, info: dict[str, Any]) -> None:
        # No default on ``info``: rclpy passes MessageInfo only if a one-argument call fails.
        if not self._active or self._writer is None:
            self.paused_drops += 1
            return
        received = info.get("received_timestamp") or time.time_ns()
        # Keep log times non-decreasing even if the wall clock steps back, so file order
        # equals log-time order for readers that assume it.
        log_ns = max(int(received), self._last_log_ns)
        self._last_log_ns = log_ns
        publish_ns = info.get("source_timestamp") or log_ns
        if not self._writer.has_topic(spec.name):
            table = self._table.get(spec.name)
            offered = offered_qos_from_graph(self, spec.name, table.qos if table else None)
            self._writer.add_topic(spec, offered_qos=offered or None)
        self._writer.write(spec.name, data, log_ns, int(publish_ns))
        self.received += 1

    def close(self) -> BagSummary | None:
        """Finish the bag and log what it holds, one line per topic, and drop the
        subscriptions. Idempotent; None when no bag is open."""
        self._active = False
        release(self, self._owned)
        writer, self._writer = self._writer, None
        if writer is None:
            return None
        if not writer.closed:
            for spec in self._table.values():
                writer.add_topic(spec)  # no-op for topics that got messages
        summary = writer.close()
        width = max((len(t.name) for t in summary.topics), default=0)
        lines = [
            f"  {t.name:<{width}}  {t.message_count:>8}  {t.type_name}" for t in summary.topics
        ]
        self.get_logger().info(
            f"bag {summary.path} closed, {summary.message_count} messages:\n" + "\n".join(lines)
        )
        return summary


def _spin_until_stopped(node: RecorderNode, stop: threading.Event) -> None:
    """Record until the stop flag: wait on the recorded subscriptions alone and take every
    message in (node_common.take_pending); the executor (lifecycle and parameter services,
    the discovery timer) gets a spin every SERVICE_PERIOD_S. The recorder hears every
    message of a flight, so the executor's per-wait cost (a wait set of all entities rebuilt
    in Python) would be paid ~10 times per sim step."""
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    next_serve = 0.0
    while rclpy.ok() and not stop.is_set():
        subs = node.recording_subscriptions()
        if subs:
            wait_subscriptions(node.context, subs, SERVICE_PERIOD_S)
            if take_pending(subs):
                # Let the next messages gather (KEEP_ALL queues: none is lost): one wake-up
                # per batch, not per message, leaves the CPUs to a lockstep flight.
                stop.wait(BATCH_PERIOD_S)
        now = time.monotonic()
        if now >= next_serve or not subs:
            spin_once_unless_stopped(node, executor, 0.0 if subs else SERVICE_PERIOD_S)
            next_serve = now + SERVICE_PERIOD_S
    # Take what the middleware already received before the signal, then stop.
    deadline = time.monotonic() + DRAIN_TIMEOUT_S
    subs = node.recording_subscriptions()
    while subs and rclpy.ok() and time.monotonic() < deadline:
        wait_subscriptions(node.context, subs, 0.02)
        if not take_pending(subs):
            break
    executor.remove_node(node)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``formation-recorder``; returns the process exit code."""
    ensure_localhost_discovery()
    # rclpy's own handlers would raise KeyboardInterrupt or shut the context down from inside a
    # callback, possibly mid-write; ours only set a flag that the spin loop checks.
    why = init_rclpy(args, signal_handler_options=SignalHandlerOptions.NO)
    if why:
        print(f"formation-recorder: {why}", file=sys.stderr)
        return 2
    stop = threading.Event()
    previous = {
        s: signal.signal(s, lambda _signum, _frame: stop.set())
        for s in (signal.SIGINT, signal.SIGTERM)
    }
    node: RecorderNode | None = None
    code = 0
    try:
        node = RecorderNode()
        if not node.managed:
            bring_up(node)
        _spin_until_stopped(node, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except FormationError as exc:  # BagError, ParameterError: a bad parameter
        print(f"formation-recorder: {exc}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            try:
                shut_down(node)  # finishes the bag
                node.close()
            finally:
                node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return code


if __name__ == "__main__":
    sys.exit(main())
