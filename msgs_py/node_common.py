"""Shared pieces of the node shells: the Jazzy main() pattern for managed (lifecycle) nodes,
the executor choice, parameter helpers and publishers/subscriptions made from a topic-table
row.

Managed nodes (formation-sim, formation-guidance, formation-recorder) are
``rclpy.lifecycle.LifecycleNode``s: ``configure`` reads and validates the parameters and
builds the core and the topics, ``activate``/``deactivate`` start and stop the work,
``cleanup``/``shutdown`` release everything. Unless their ``managed`` parameter is true they
configure and activate themselves at start-up (``bring_up``), as plain nodes did; with
``managed`` true they wait unconfigured for a supervisor's ``change_state`` calls (the
standard ``/<node>/change_state`` and ``/<node>/get_state`` services).
"""

from __future__ import annotations

import contextlib
import gc
import inspect
import itertools
import math
import re
import signal
import sys
from collections.abc import Callable, Collection
from typing import Any

from msgs_py import qos, topics
from msgs_py.ros_env import ensure_localhost_discovery

EXECUTORS = ("single", "multi", "events")  # values of the nodes' ``executor`` parameter


class ReleasesStateMachine:
    """Mixin for a LifecycleNode: ``destroy_node`` also destroys its state machine.

    rclpy's LifecycleNode leaves it, and it holds the node's handle, so the DDS participant
    outlived the node (until the process exited) with the lifecycle services still in the
    graph, unanswered: in-process tests left a ghost ``formation_guidance`` that a later
    client's requests went to.
    """

    def destroy_node(self) -> None:
        super().destroy_node()  # type: ignore[misc]
        self._state_machine.destroy_when_not_in_use()  # type: ignore[attr-defined]


def make_executor(kind: str, context: Any = None) -> Any:
    """The rclpy executor named by an ``executor`` parameter (single-threaded, multi-threaded,
    or the experimental events executor of the Jazzy wheels); ParameterError otherwise."""
    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor

    from formation_guidance.errors import ParameterError

    if kind == "single":
        return SingleThreadedExecutor(context=context)
    if kind == "multi":
        return MultiThreadedExecutor(num_threads=2, context=context)
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    raise ParameterError(
        f"parameter executor: must be one of {', '.join(EXECUTORS)}, got {kind!r}"
    )


def transition(node: Any, what: str, work: Callable[[], None]) -> Any:
    """Run one lifecycle transition's work: SUCCESS, or FAILURE on bad input (the exception is
    kept in ``node.transition_error`` for ``bring_up`` and logged when the node is managed).
    rclpy itself would turn any exception into a silent ERROR transition."""
    from rclpy.lifecycle import TransitionCallbackReturn

    from formation_guidance.errors import FormationError

    node.transition_error = None
    try:
        work()
    except (FormationError, ValueError) as exc:
        node.transition_error = exc
        if getattr(node, "managed", False):
            node.get_logger().error(f"{what} failed: {exc}")
        return TransitionCallbackReturn.FAILURE
    if what == "configure":
        settle_heap()
    return TransitionCallbackReturn.SUCCESS


def settle_heap() -> None:
    """Collect once, then move every object alive now (modules, the node, the scenario) out
    of the garbage collector's reach (``gc.freeze``): a full collection in a node's loop then
    scans only what the loop allocated, not the ~60,000 objects of rclpy, numpy and scipy
    (measured: ~20 ms, one lockstep step now and then, the p99 of bench_latency.py). The
    price: cyclic garbage among objects frozen here (a configuration replaced after a
    cleanup) is not freed, a bounded leak per reconfiguration."""
    gc.collect()
    gc.freeze()


def bring_up(node: Any) -> None:
    """configure + activate by the node itself (``managed`` false), the steps not yet done;
    re-raises the error that failed a transition, so a bad parameter ends the process as
    before (exit 2); a parameter given but not declared by configure is refused before the
    node activates."""
    from rclpy.lifecycle import TransitionCallbackReturn

    from formation_guidance.errors import FormationError

    steps = {"unconfigured": (node.trigger_configure, node.trigger_activate)}
    steps["inactive"] = steps["unconfigured"][1:]
    for step in steps.get(node._state_machine.current_state[1], ()):
        if step() != TransitionCallbackReturn.SUCCESS:
            err = getattr(node, "transition_error", None)
            raise err if err is not None else FormationError(f"{step.__name__} failed")
        if step == node.trigger_configure:
            refuse_unknown_parameters(node)  # configured: every parameter is declared


def shut_down(node: Any) -> None:
    """The lifecycle shutdown transition (releases everything) unless already finalized."""
    try:
        if node._state_machine.current_state[1] != "finalized":
            node.trigger_shutdown()
    except Exception as exc:  # the context may already be gone (SIGINT): log, still exit
        node.get_logger().debug(f"shutdown transition: {exc}")


def release(node: Any, entities: list[Any]) -> None:
    """Destroy the publishers, subscriptions, services and timers a configure made."""
    from rclpy.client import Client
    from rclpy.publisher import Publisher
    from rclpy.service import Service
    from rclpy.subscription import Subscription
    from rclpy.timer import Timer

    destroy = (
        (Publisher, node.destroy_publisher),
        (Subscription, node.destroy_subscription),
        (Service, node.destroy_service),
        (Timer, node.destroy_timer),
        (Client, node.destroy_client),
    )
    while entities:
        e = entities.pop()
        next(f for cls, f in destroy if isinstance(e, cls))(e)


def run_node(make_node: Callable[[], Any], args: list[str] | None = None) -> int:
    """rclpy.init, build the node, spin until shutdown, clean up (ros2/demos Jazzy pattern).

    A lifecycle node is brought up by itself unless its ``managed`` parameter is true, spun
    by the executor its ``executor`` parameter names, and shut down (its shutdown
    transition) at the end. SIGTERM is turned into the same clean shutdown as SIGINT. A node
    raises SystemExit(code) or sets ``node.exit_code`` to end with a status; bad parameters
    exit 2 with one line: a type error, an unreadable params file, an unknown parameter
    (checked once the node is configured). While spinning, a bad message never ends it.
    """
    ensure_localhost_discovery()
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from formation_guidance.errors import FormationError

    why = init_rclpy(args)
    if why:
        print(f"error: {why}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    node = None
    code = 0
    try:
        try:
            node = make_node()
            lifecycle = hasattr(node, "trigger_configure")
            if not lifecycle:
                refuse_unknown_parameters(node)
            elif not getattr(node, "managed", False):
                bring_up(node)  # refuses unknown parameters between configure and activate
            executor = make_executor(getattr(node, "executor_kind", "single"))
        except (FormationError, ValueError) as exc:
            # Only while configuring is a ValueError a bad parameter (exit 2).
            print(f"error: {one_line(exc)}", file=sys.stderr)
            return 2
        settle_heap()  # imports and a configured node: frozen before the loop
        spin = getattr(node, "spin", None)
        if spin is not None:
            # Own spin loops (sim, player) use this executor when they take one.
            spin(executor) if inspect.signature(spin).parameters else spin()
        else:
            executor.add_node(node)
            spin_surviving_bad_messages(node, executor)
        code = getattr(node, "exit_code", 0)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = getattr(node, "exit_code", 0) if node is not None else 0
    except FormationError as exc:  # raised on purpose by a node's own spin loop
        print(f"error: {one_line(exc)}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            if hasattr(node, "trigger_shutdown"):
                shut_down(node)
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def one_line(exc: BaseException) -> str:
    """An error's text on one line, without rcl's source locations (``, at file.c:123``)."""
    text = re.sub(r",? at [^,]*\.c:\d+", "", str(exc))
    return " ".join(text.split())


def init_rclpy(args: list[str] | None, **kwargs: Any) -> str:
    """``rclpy.init``; "" when it worked, else why in one line (a ``--params-file`` rcl cannot
    read or parse, a malformed ``--ros-args``)."""
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError

    why = _params_file_problem(sys.argv if args is None else args)
    if why:
        return why  # said before rcl, which would log its own extra line first
    try:
        rclpy.init(args=args, **kwargs)
    except RCLError as exc:
        return one_line(exc)
    return ""


def _params_file_problem(argv: list[str]) -> str:
    """Why a ``--params-file`` among the ROS arguments cannot be read as YAML, or ""."""
    import yaml

    for flag, path in itertools.pairwise(argv):
        if flag != "--params-file":
            continue
        try:
            with open(path, encoding="utf-8") as f:
                data = yaml.safe_load(f)
        except OSError as exc:
            return f"--params-file {path}: {exc.strerror}"
        except yaml.YAMLError as exc:
            return f"--params-file {path}: not YAML ({one_line(exc)})"
        if not isinstance(data, dict):
            return f"--params-file {path}: not a mapping of node names to ros__parameters"
    return ""


def refuse_unknown_parameters(node: Any) -> None:
    """ParameterError naming the given parameters (``-p``, ``--params-file``) the node did not
    declare: a typo or a parameter of another mode is refused, not silently ignored."""
    from formation_guidance.errors import ParameterError

    declared = set(node.list_parameters([], 0).names)
    unknown = sorted(set(getattr(node, "_parameter_overrides", {})) - declared)
    if unknown:
        raise ParameterError(
            f"unknown parameter{'s' if len(unknown) > 1 else ''} {', '.join(unknown)} "
            f"(this node has: {', '.join(sorted(declared))})"
        )


def spin_once(node: Any, executor: Any, timeout_sec: float) -> None:
    """``executor.spin_once``; a callback's MessageError or ValueError (see
    ``spin_surviving_bad_messages``) is logged, not raised: for a node's own spin loop."""
    from formation_guidance.errors import MessageError

    try:
        spin_once_unless_stopped(node, executor, timeout_sec)
    except (MessageError, ValueError) as exc:
        node.get_logger().warn(f"message refused: {one_line(exc)}", throttle_duration_sec=1.0)


def spin_once_unless_stopped(node: Any, executor: Any, timeout_sec: float) -> None:
    """``executor.spin_once``, ending quietly when a signal shut the context down between
    the caller's ``context.ok()`` and this spin ("failed to initialize wait set: the given
    context is not valid"): a stop, as in wait_subscriptions; the caller's loop ends next."""
    try:
        executor.spin_once(timeout_sec=timeout_sec)
    except Exception:
        if node.context.ok():
            raise


def spin_surviving_bad_messages(node: Any, executor: Any) -> None:
    """``executor.spin()``; a callback's MessageError or ValueError (rclpy's own conversions,
    e.g. a /clock at a negative time in the time source) is logged and spinning goes on: one
    bad message never ends a node."""
    from formation_guidance.errors import MessageError

    while node.context.ok():
        try:
            executor.spin()
            return
        except (MessageError, ValueError) as exc:
            node.get_logger().warn(f"message refused: {one_line(exc)}", throttle_duration_sec=1.0)
        except Exception:
            if node.context.ok():  # else a signal's shutdown raced the spin: a stop
                raise
            return


def declare(node: Any, name: str, default: Any, description: str = "") -> Any:
    """Declare a parameter with a default and return its value; a value of another type
    than the default's (e.g. a string for a number) is a ParameterError naming it."""
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    from formation_guidance.errors import ParameterError

    if node.has_parameter(name):  # a configure after a cleanup reads it again
        return node.get_parameter(name).value
    try:
        node.declare_parameter(name, default, ParameterDescriptor(description=description))
    except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
        raise ParameterError(f"parameter {name}: {exc}") from None
    return node.get_parameter(name).value


def refuse_read_only(params: list, read_only: Collection[str]) -> Any | None:
    """A refusing SetParametersResult when ``params`` sets a start-up-only parameter, else
    None (for ``add_on_set_parameters_callback``: a later set is refused, not ignored)."""
    from rcl_interfaces.msg import SetParametersResult

    for p in params:
        if p.name in read_only:
            return SetParametersResult(
                successful=False, reason=f"{p.name} is read at start-up only"
            )
    return None


def wait_subscriptions(context: Any, subs: list[Any], timeout_s: float) -> None:
    """Block until one of ``subs`` has a message (or ``timeout_s``) on a wait set of those
    subscriptions alone. An executor's wait is rebuilt, in Python, over every entity of its
    nodes (parameter and lifecycle services, QoS events, timers): for a loop that only waits
    for a few topics (lockstep acks, a recorder) this is the cheaper wait."""
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    try:
        with contextlib.ExitStack() as stack:
            for sub in subs:
                stack.enter_context(sub.handle)
            stack.enter_context(context.handle)
            ws = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, context.handle)
            ws.clear_entities()
            for sub in subs:
                ws.add_subscription(sub.handle)
            ws.wait(int(timeout_s * 1e9))
    except Exception:
        # A SIGINT/SIGTERM shuts the context down from rclpy's signal handler, possibly
        # between the caller's context.ok() and this wait ("failed to initialize wait set:
        # the given context is not valid"): that is a stop, not a failure; the caller's
        # loop sees context.ok() False next.
        if context.ok():
            raise


def take_pending(subs: list[Any]) -> int:
    """Run the callback of every message already received on ``subs``, taking from each
    until it is empty (exact: a take yields nothing only when nothing is left); returns how
    many were taken. Callbacks get (msg) or (msg, info) as rclpy's executor would call them."""
    from rclpy.subscription import Subscription

    taken = 0
    for sub in subs:
        while True:
            with sub.handle:
                got = sub.handle.take_message(sub.msg_type, sub.raw)
            if got is None:
                break
            if sub._callback_type is Subscription.CallbackType.MessageOnly:
                sub.callback(got[0])
            else:
                sub.callback(*got)
            taken += 1
    return taken


def publisher(node: Any, spec: topics.TopicSpec, owned: list | None = None) -> Any:
    """A publisher for one topic-table row (its type and QoS); appended to ``owned``."""
    pub = node.create_publisher(spec.msg_class, spec.name, qos.rclpy_qos(spec.qos))
    if owned is not None:
        owned.append(pub)
    return pub


def check_fault_qos(cfg: Any, deadline_key: str, lease_key: str, peer: str) -> None:
    """The requested deadline and liveliness lease parameters of ``cfg`` (wall s): 0 (off)
    or at least what the publishing ``peer`` offers (topics.OFFERED_*; a shorter request is
    an incompatible QoS and would never match); ParameterError naming the key otherwise."""
    from formation_guidance.errors import ParameterError

    for key, offered in (
        (deadline_key, topics.OFFERED_DEADLINE_S),
        (lease_key, topics.OFFERED_LEASE_S),
    ):
        v = getattr(cfg, key)
        if v != 0 and not (math.isfinite(v) and v >= offered):
            raise ParameterError(
                f"parameter {key}: 0 (off) or >= {offered} (what {peer} offers), got {v}"
            )


def subscription(
    node: Any,
    spec: topics.TopicSpec,
    callback: Callable[[Any], None],
    owned: list | None = None,
    *,
    deadline_s: float = 0.0,
    lease_s: float = 0.0,
    on_fault: Callable[[str], None] | None = None,
) -> Any:
    """A subscription to one topic-table row (its type, reliability, durability, history);
    appended to ``owned``. With ``deadline_s``/``lease_s`` (wall s, 0: off) it requests that
    deadline and liveliness lease (msgs_py.qos.requested_qos) and calls ``on_fault(why)``
    when DDS reports a missed deadline or a publisher whose liveliness was lost."""
    kwargs: dict[str, Any] = {}
    if on_fault is not None and (deadline_s > 0 or lease_s > 0):
        from rclpy.event_handler import SubscriptionEventCallbacks

        def deadline(_status: Any) -> None:
            on_fault(f"no message on {spec.name} within its deadline of {deadline_s} s")

        def liveliness(status: Any) -> None:
            if status.not_alive_count_change > 0 and status.alive_count == 0:
                on_fault(f"the publisher of {spec.name} lost its liveliness (lease {lease_s} s)")

        kwargs["event_callbacks"] = SubscriptionEventCallbacks(
            deadline=deadline if deadline_s > 0 else None,
            liveliness=liveliness if lease_s > 0 else None,
        )
    sub = node.create_subscription(
        spec.msg_class,
        spec.name,
        callback,
        qos.requested_qos(spec.qos, deadline_s, lease_s),
        **kwargs,
    )
    if owned is not None:
        owned.append(sub)
    return sub
