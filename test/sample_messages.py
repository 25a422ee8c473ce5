"""Sample messages, one builder per type in the topic table, and a bag of them all (shared
by the bag, bag-tool and player tests)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped, Transform, Twist, Vector3, Vector3Stamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as Path_
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import ColorRGBA, Header
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from msgs_py.bag import BagWriter
from msgs_py.topics import topic_table

SHARE = Path(sys.prefix) / "share"
DEPUTIES = ("deputy1", "deputy2")


# --- sample messages, one builder per type in the topic table --------------------------------


def _header(i: int, frame: str) -> Header:
    return Header(stamp=Time(sec=1000 + i, nanosec=500 * i), frame_id=frame)


def _odometry(i: int) -> Odometry:
    m = Odometry(header=_header(i, "eci"), child_frame_id=f"sc{i}")
    m.pose.pose.position.x = 6.9e6 + i
    m.pose.pose.position.y = -1.5e3 * i
    m.pose.pose.position.z = 0.25
    m.pose.pose.orientation.w = 1.0
    m.pose.covariance[0] = 1e-3 * (i + 1)
    m.pose.covariance[35] = -2.0
    m.twist.twist.linear.x = 7.5e3
    m.twist.twist.linear.z = -0.125 * i
    m.twist.covariance[7] = 3.5
    return m


def _clock(i: int) -> Clock:
    return Clock(clock=Time(sec=i, nanosec=123_456_789))


def _diagnostics(i: int) -> DiagnosticArray:
    return DiagnosticArray(
        header=_header(i, ""),
        status=[
            DiagnosticStatus(
                level=DiagnosticStatus.WARN,
                name="guidance",
                message=f"burn {i}",
                hardware_id="deputy1",
                values=[KeyValue(key="dv_mps", value=str(0.5 * i)), KeyValue(key="k", value="")],
            ),
            DiagnosticStatus(level=DiagnosticStatus.OK, name="sim", message="ok"),
        ],
    )


def _accel(i: int) -> Vector3Stamped:
    return Vector3Stamped(
        header=_header(i, "chief_lvlh"), vector=Vector3(x=8.4e-4, y=-1e-5 * i, z=0.0)
    )


def _schedule(i: int) -> MultiDOFJointTrajectory:
    points = [
        MultiDOFJointTrajectoryPoint(
            transforms=[Transform()],
            velocities=[Twist()],
            accelerations=[Twist(linear=Vector3(x=1e-4 * k, y=2e-4, z=-3e-4))],
            time_from_start=Duration(sec=60 * k, nanosec=k),
        )
        for k in range(i + 1)
    ]
    return MultiDOFJointTrajectory(
        header=_header(i, "eci"), joint_names=["deputy1"], points=points
    )


def _path(i: int) -> Path_:
    poses = []
    for k in range(i + 2):
        pose = PoseStamped(header=_header(k, "chief_lvlh"))
        pose.pose.position.x, pose.pose.position.y = 10.0 * k, 1000.0 - 3.5 * k
        pose.pose.orientation.w = 1.0
        poses.append(pose)
    return Path_(header=_header(i, "chief_lvlh"), poses=poses)


def _markers(i: int) -> MarkerArray:
    line = Marker(header=_header(i, "chief_lvlh"), ns="target_orbit", id=i, type=Marker.LINE_STRIP)
    line.points = [Point(x=float(k), y=500.0, z=-1.0 * k) for k in range(3)]
    line.color = ColorRGBA(r=0.5, g=0.25, b=1.0, a=0.75)
    line.colors = [ColorRGBA(r=1.0, a=1.0)]
    line.lifetime = Duration(sec=2, nanosec=i)
    line.text = f"orbit {i}"
    sphere = Marker(ns="deputy", id=1, type=Marker.SPHERE, frame_locked=True)
    sphere.scale = Vector3(x=20.0, y=20.0, z=20.0)
    sphere.mesh_file.filename = "x.stl"
    sphere.mesh_file.data = [1, 2, 255]
    return MarkerArray(markers=[line, sphere])


BUILDERS = {
    "std_msgs/msg/Header": lambda i: _header(i, f"formation_guidance/deputy{i}"),
    "nav_msgs/msg/Path": _path,
    "visualization_msgs/msg/MarkerArray": _markers,
    "rosgraph_msgs/msg/Clock": _clock,
    "diagnostic_msgs/msg/DiagnosticArray": _diagnostics,
    "nav_msgs/msg/Odometry": _odometry,
    "geometry_msgs/msg/Vector3Stamped": _accel,
    "trajectory_msgs/msg/MultiDOFJointTrajectory": _schedule,
}


def assert_same(expected: Any, actual: Any, where: str = "msg") -> None:
    """Field-by-field equality of an rclpy message and a decoded message of another library."""
    if hasattr(expected, "get_fields_and_field_types"):
        for name in expected.get_fields_and_field_types():
            assert hasattr(actual, name), f"{where}.{name} missing in {type(actual)}"
            assert_same(getattr(expected, name), getattr(actual, name), f"{where}.{name}")
    elif isinstance(expected, bytes) and len(expected) == 1 and not isinstance(actual, bytes):
        assert expected[0] == actual, where  # rclpy gives 'byte' as bytes, the others as int
    elif isinstance(expected, str | int | float | bool):
        assert expected == actual, f"{where}: {expected!r} != {actual!r}"
    else:  # sequences: list, array.array, numpy arrays
        exp, act = list(expected), list(actual)
        assert len(exp) == len(act), f"{where}: length {len(exp)} != {len(act)}"
        for k, (e, a) in enumerate(zip(exp, act, strict=True)):
            assert_same(e, a, f"{where}[{k}]")


def _write_table_bag(path: Path, compression: str, per_topic: int = 3) -> dict[str, list[Any]]:
    """Write every topic of the table with ``per_topic`` messages; return what was written."""
    table = topic_table("chief", DEPUTIES)
    written: dict[str, list[Any]] = {spec.name: [] for spec in table}
    with BagWriter(path, compression=compression, chunk_size=4096) as writer:
        for spec in table:
            writer.add_topic(spec)
        t_ns = 1_700_000_000_000_000_000
        for i in range(per_topic):
            for spec in table:
                msg = BUILDERS[spec.type_name](i)
                t_ns += 1_000_000
                writer.write(spec.name, serialize_message(msg), t_ns, t_ns - 1000)
                written[spec.name].append(msg)
    return written
