"""Shared pieces of the node shells: the Jazzy main() pattern, parameter helpers and
publishers/subscriptions made from a topic-table row."""

from __future__ import annotations

import itertools
import re
import signal
import sys
from collections.abc import Callable, Collection
from typing import Any

from msgs_py import qos, topics
from msgs_py.ros_env import ensure_localhost_discovery


def run_node(make_node: Callable[[], Any], args: list[str] | None = None) -> int:
    """rclpy.init, build the node, spin until shutdown, clean up (ros2/demos Jazzy pattern).

    SIGTERM is turned into the same clean shutdown as SIGINT. A node raises SystemExit(code)
    or sets ``node.exit_code`` to end with a status; bad parameters (a type error, an
    unreadable params file, an unknown parameter) exit 2 with one line.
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
            refuse_unknown_parameters(node)
        except (FormationError, ValueError) as exc:
            # Only while configuring is a ValueError a bad parameter (exit 2).
            print(f"error: {one_line(exc)}", file=sys.stderr)
            return 2
        spin = getattr(node, "spin", None)
        if spin is not None:
            spin()
        else:
            _spin_surviving_bad_messages(node)
        code = getattr(node, "exit_code", 0)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = getattr(node, "exit_code", 0) if node is not None else 0
    finally:
        if node is not None:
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


def _spin_surviving_bad_messages(node: Any) -> None:
    """rclpy.spin; a callback's MessageError or ValueError (rclpy's own conversions, e.g. a
    /clock at a negative time in the time source) is logged and spinning goes on: one bad
    message never ends a node."""
    import rclpy

    from formation_guidance.errors import MessageError

    while node.context.ok():
        try:
            rclpy.spin(node)
            return
        except (MessageError, ValueError) as exc:
            node.get_logger().warn(f"message refused: {one_line(exc)}", throttle_duration_sec=1.0)


def declare(node: Any, name: str, default: Any, description: str = "") -> Any:
    """Declare a parameter with a default and return its value; a value of another type
    than the default's (e.g. a string for a number) is a ParameterError naming it."""
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    from formation_guidance.errors import ParameterError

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


def publisher(node: Any, spec: topics.TopicSpec) -> Any:
    """A publisher for one topic-table row (its type and QoS)."""
    return node.create_publisher(spec.msg_class, spec.name, qos.rclpy_qos(spec.qos))


def subscription(node: Any, spec: topics.TopicSpec, callback: Callable[[Any], None]) -> Any:
    """A subscription to one topic-table row (its type and QoS)."""
    return node.create_subscription(spec.msg_class, spec.name, callback, qos.rclpy_qos(spec.qos))
