"""msgs_py.node_common's direct waits: a signal's context shutdown is a stop, not a crash."""

from __future__ import annotations

import pytest
from common import init_test_context

from msgs_py.node_common import spin_once, wait_subscriptions

pytestmark = pytest.mark.ros


def test_wait_after_the_context_was_shut_down_returns_instead_of_raising() -> None:
    import rclpy
    from std_msgs.msg import Header

    context = init_test_context()
    node = rclpy.create_node("fg_wait_test", context=context)
    sub = node.create_subscription(Header, "/fg_wait_test", lambda _m: None, 1)
    wait_subscriptions(context, [sub], 0.01)  # a live context: waits and returns
    # rclpy's SIGINT handler shuts the context down while the node's loop may be about to
    # wait: the wait set can no longer be made, and the wait must end quietly.
    rclpy.shutdown(context=context)
    wait_subscriptions(context, [sub], 0.01)
    assert not context.ok()
    node.destroy_node()


def test_spin_once_after_the_context_was_shut_down_returns_instead_of_raising() -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    context = init_test_context()
    node = rclpy.create_node("fg_spin_test", context=context)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    spin_once(node, ex, 0.01)  # a live context: spins and returns
    rclpy.shutdown(context=context)  # the signal handler, between the loop's ok() and a spin
    with pytest.raises(Exception, match="context is not valid"):
        ex.spin_once(timeout_sec=0.01)  # what the nodes' loops met (guidance and viz exit 1)
    spin_once(node, ex, 0.01)
    assert not context.ok()
    node.destroy_node()
