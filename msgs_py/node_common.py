"""Shared pieces of the node shells: the Jazzy main() pattern, parameter helpers and
publishers/subscriptions made from a topic-table row."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable, Collection
from typing import Any

from msgs_py import qos, topics
from msgs_py.ros_env import ensure_localhost_discovery


def run_node(make_node: Callable[[], Any], args: list[str] | None = None) -> int:
    """rclpy.init, build the node, spin until shutdown, clean up (ros2/demos Jazzy pattern).

    SIGTERM is turned into the same clean shutdown as SIGINT. A node raises SystemExit(code)
    or sets ``node.exit_code`` to end with a status; bad parameters exit 2.
    """
    ensure_localhost_discovery()
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from formation_guidance.errors import FormationError

    rclpy.init(args=args)
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    node = None
    code = 0
    try:
        node = make_node()
        spin = getattr(node, "spin", None)
        if spin is not None:
            spin()
        else:
            rclpy.spin(node)
        code = getattr(node, "exit_code", 0)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = getattr(node, "exit_code", 0) if node is not None else 0
    except (FormationError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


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
