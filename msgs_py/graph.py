"""What else is on this ROS domain: a sim already publishing /clock means a second flight
would share its clock and topics (issue 16: two demos on one ROS_DOMAIN_ID both fail)."""

from __future__ import annotations

import time

from msgs_py.ros_env import ensure_localhost_discovery
from msgs_py.topics import CLOCK

DISCOVERY_WAIT_S = 3.0  # wall s for discovery to find publishers on the domain (seen: 0.3-3 s)


def clock_publishers(wait_s: float = DISCOVERY_WAIT_S, node=None, enough=None) -> int:
    """Publishers of /clock on this process's ROS domain, looked for during ``wait_s`` wall s
    (stops at the first one found, or once ``enough()`` says the look was long enough), by
    ``node`` when given (its discovery may have run for a while already: the caller shortens
    ``wait_s`` by that), else by a node of its own."""
    if node is not None:
        return _count_clock_publishers(node, wait_s, enough)
    ensure_localhost_discovery()
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("formation_domain_probe", context=context, enable_rosout=False)
    try:
        return _count_clock_publishers(node, wait_s)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _count_clock_publishers(node, wait_s: float, enough=None) -> int:
    deadline = time.monotonic() + wait_s
    while True:
        n = node.count_publishers(CLOCK)
        if n or time.monotonic() >= deadline or (enough is not None and enough()):
            return n
        time.sleep(0.05)
