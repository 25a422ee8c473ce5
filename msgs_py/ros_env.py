"""Process environment for ROS 2: DDS discovery stays on the loopback interface."""

import os

DISCOVERY_RANGE_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"


def ensure_localhost_discovery(env: dict[str, str] | None = None) -> dict[str, str]:
    """Default ``ROS_AUTOMATIC_DISCOVERY_RANGE`` to LOCALHOST in ``env`` (``os.environ``).

    Must run before ``rclpy.init``. Returns the mapping it changed.
    """
    target = os.environ if env is None else env
    target.setdefault(DISCOVERY_RANGE_VAR, "LOCALHOST")
    return target  # type: ignore[return-value]
