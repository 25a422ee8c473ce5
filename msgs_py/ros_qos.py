"""QoS between the ROS graph, rosbag2's ``offered_qos_profiles`` dicts and rclpy (imports rclpy).

The recorder writes what each publisher actually offers, read from the graph
(``get_publishers_info_by_topic``). DDS discovery does not carry history and depth (the graph
reports ``unknown``/0); for those two the topic table's values are written when the topic
is in the table. The player turns the recorded list back into one publisher profile the way
rosbag2's player adapts it (reliable only if every recorded publisher was, transient_local
only if every one was).
"""

from __future__ import annotations

from typing import Any

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from msgs_py.bag import INFINITE_DURATION, qos_profile_dict
from msgs_py.topics import QosSpec

_INFINITE_NS = INFINITE_DURATION["sec"] * 1_000_000_000 + INFINITE_DURATION["nsec"]
_HISTORY = {
    HistoryPolicy.KEEP_LAST: "keep_last",
    HistoryPolicy.KEEP_ALL: "keep_all",
    HistoryPolicy.SYSTEM_DEFAULT: "system_default",
    HistoryPolicy.UNKNOWN: "unknown",
}
_RELIABILITY = {
    ReliabilityPolicy.RELIABLE: "reliable",
    ReliabilityPolicy.BEST_EFFORT: "best_effort",
    ReliabilityPolicy.SYSTEM_DEFAULT: "system_default",
    ReliabilityPolicy.UNKNOWN: "unknown",
}
_DURABILITY = {
    DurabilityPolicy.VOLATILE: "volatile",
    DurabilityPolicy.TRANSIENT_LOCAL: "transient_local",
    DurabilityPolicy.SYSTEM_DEFAULT: "system_default",
    DurabilityPolicy.UNKNOWN: "unknown",
}
_LIVELINESS = {
    LivelinessPolicy.AUTOMATIC: "automatic",
    LivelinessPolicy.MANUAL_BY_TOPIC: "manual_by_topic",
    LivelinessPolicy.SYSTEM_DEFAULT: "system_default",
    LivelinessPolicy.UNKNOWN: "unknown",
}
DEFAULT_PLAYER_DEPTH = 100  # when a recording says depth 0 / history unknown


def _duration_dict(d: Duration) -> dict[str, int]:
    ns = d.nanoseconds
    if ns <= 0 or ns >= _INFINITE_NS:
        return dict(INFINITE_DURATION)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def profile_dict_from_rclpy(qos: QoSProfile, table: QosSpec | None = None) -> dict[str, Any]:
    """One rosbag2 profile dict of a discovered publisher's QoS; history and depth from the
    table row when discovery reports them unknown."""
    history = _HISTORY.get(qos.history, "unknown")
    depth = int(qos.depth)
    if history == "unknown" and table is not None:
        history, depth = table.history, table.depth
    return {
        "history": history,
        "depth": depth,
        "reliability": _RELIABILITY.get(qos.reliability, "unknown"),
        "durability": _DURABILITY.get(qos.durability, "unknown"),
        "deadline": _duration_dict(qos.deadline),
        "lifespan": _duration_dict(qos.lifespan),
        "liveliness": _LIVELINESS.get(qos.liveliness, "unknown"),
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
