"""The one QoS module: topic-table QoS (``topics.QosSpec``), rosbag2's ``offered_qos_profiles``
dicts and rclpy ``QoSProfile`` objects, in every direction the package needs.

- ``rclpy_qos``: QosSpec -> QoSProfile as the topic's publishers offer it (deadline and
  liveliness lease included);
- ``requested_qos``: QosSpec -> QoSProfile for a subscription: infinite deadline and lease
  (compatible with every publisher) unless a deadline or lease is asked for (fault
  detection by DDS events);
- ``qos_profile_dict``: QosSpec -> one rosbag2 v9 profile dict (what the bag writer records);
- ``profile_dict_from_rclpy`` / ``offered_qos_from_graph``: what publishers actually offer,
  read from the graph (``get_publishers_info_by_topic``), as profile dicts. DDS discovery
  does not carry history and depth (the graph reports ``unknown``/0); for those two the topic
  table's values are written when the topic is in the table;
- ``adapted_qos``: recorded profile dicts -> one QoSProfile compatible with all of them, the
  way rosbag2's player adapts it (reliable only if every recorded publisher was,
  transient_local only if every one was).

rclpy is imported inside the functions that build or read rclpy objects, so the bag writer
and the offline bag tools use this module without ROS.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile

    from msgs_py.topics import QosSpec

# rmw's RMW_DURATION_INFINITE as rosbag2 prints it for "unset" deadline/lifespan/lease.
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}
_INFINITE_NS = INFINITE_DURATION["sec"] * 1_000_000_000 + INFINITE_DURATION["nsec"]
DEFAULT_PLAYER_DEPTH = 100  # when a recording says depth 0 / history unknown


def _seconds_dict(s: float) -> dict[str, int]:
    """{sec, nsec} of a duration in s; 0 (or less) is infinite."""
    if not s > 0:
        return dict(INFINITE_DURATION)
    ns = round(s * 1e9)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_profile_dict(qos: QosSpec) -> dict[str, Any]:
    """One offered QoS profile in rosbag2 v9 form (policy names, {sec, nsec} durations)."""
    return {
        "history": qos.history,
        "depth": qos.depth,
        "reliability": qos.reliability,
        "durability": qos.durability,
        "deadline": _seconds_dict(qos.deadline_s),
        "lifespan": dict(INFINITE_DURATION),
        "liveliness": "automatic",
        "liveliness_lease_duration": _seconds_dict(qos.liveliness_lease_s),
        "avoid_ros_namespace_conventions": False,
    }


def rclpy_qos(spec: QosSpec) -> QoSProfile:
    """The rclpy QoSProfile of a QosSpec, as its publishers offer it."""
    return requested_qos(spec, spec.deadline_s, spec.liveliness_lease_s)


def requested_qos(spec: QosSpec, deadline_s: float = 0.0, lease_s: float = 0.0) -> QoSProfile:
    """A subscription's QoSProfile: the spec's history, reliability and durability, and the
    deadline and AUTOMATIC liveliness lease asked for (wall s; 0: infinite, which matches
    every publisher). A finite request must be >= what the publishers offer."""
    from rclpy.duration import Duration
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    extra: dict[str, Any] = {}
    if deadline_s > 0:
        extra["deadline"] = Duration(nanoseconds=round(deadline_s * 1e9))
    if lease_s > 0:
        extra["liveliness"] = LivelinessPolicy.AUTOMATIC
        extra["liveliness_lease_duration"] = Duration(nanoseconds=round(lease_s * 1e9))
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST if spec.history == "keep_last" else HistoryPolicy.KEEP_ALL,
        depth=spec.depth,
        reliability=ReliabilityPolicy.RELIABLE
        if spec.reliability == "reliable"
        else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL
        if spec.durability == "transient_local"
        else DurabilityPolicy.VOLATILE,
        **extra,
    )


@functools.cache
def _policy_names() -> dict[str, dict[Any, str]]:
    """rclpy policy enum -> rosbag2 policy name, per policy (built on first use)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, ReliabilityPolicy

    return {
        "history": {
            HistoryPolicy.KEEP_LAST: "keep_last",
            HistoryPolicy.KEEP_ALL: "keep_all",
            HistoryPolicy.SYSTEM_DEFAULT: "system_default",
            HistoryPolicy.UNKNOWN: "unknown",
        },
        "reliability": {
            ReliabilityPolicy.RELIABLE: "reliable",
            ReliabilityPolicy.BEST_EFFORT: "best_effort",
            ReliabilityPolicy.SYSTEM_DEFAULT: "system_default",
            ReliabilityPolicy.UNKNOWN: "unknown",
        },
        "durability": {
            DurabilityPolicy.VOLATILE: "volatile",
            DurabilityPolicy.TRANSIENT_LOCAL: "transient_local",
            DurabilityPolicy.SYSTEM_DEFAULT: "system_default",
            DurabilityPolicy.UNKNOWN: "unknown",
        },
        "liveliness": {
            LivelinessPolicy.AUTOMATIC: "automatic",
            LivelinessPolicy.MANUAL_BY_TOPIC: "manual_by_topic",
            LivelinessPolicy.SYSTEM_DEFAULT: "system_default",
            LivelinessPolicy.UNKNOWN: "unknown",
        },
    }


def _duration_dict(d: Duration) -> dict[str, int]:
    ns = d.nanoseconds
    if ns <= 0 or ns >= _INFINITE_NS:
        return dict(INFINITE_DURATION)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def profile_dict_from_rclpy(qos: QoSProfile, table: QosSpec | None = None) -> dict[str, Any]:
    """One rosbag2 profile dict of a discovered publisher's QoS; history and depth from the
    table row when discovery reports them unknown."""
    names = _policy_names()
    history = names["history"].get(qos.history, "unknown")
    depth = int(qos.depth)
    if history == "unknown" and table is not None:
        history, depth = table.history, table.depth
    return {
        "history": history,
        "depth": depth,
        "reliability": names["reliability"].get(qos.reliability, "unknown"),
        "durability": names["durability"].get(qos.durability, "unknown"),
        "deadline": _duration_dict(qos.deadline),
        "lifespan": _duration_dict(qos.lifespan),
        "liveliness": names["liveliness"].get(qos.liveliness, "unknown"),
        "liveliness_lease_duration": _duration_dict(qos.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
    }


def offered_qos_from_graph(node: Any, topic: str, table: QosSpec | None) -> list[dict[str, Any]]:
    """Profiles of every publisher on ``topic`` now; the table's QoS if none is visible."""
    profiles = [
        profile_dict_from_rclpy(info.qos_profile, table)
        for info in node.get_publishers_info_by_topic(topic)
    ]
    if not profiles and table is not None:
        profiles = [qos_profile_dict(table)]
    return profiles


def adapted_qos(profiles: list[dict[str, Any]], keep_all: bool = False) -> QoSProfile:
    """One rclpy profile compatible with every recorded/offered profile (rosbag2's rule)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = bool(profiles) and all(p.get("reliability") == "reliable" for p in profiles)
    latched = bool(profiles) and all(p.get("durability") == "transient_local" for p in profiles)
    depth = max((int(p.get("depth") or 0) for p in profiles), default=0) or DEFAULT_PLAYER_DEPTH
    all_history = any(p.get("history") == "keep_all" for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if keep_all or all_history else HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )
