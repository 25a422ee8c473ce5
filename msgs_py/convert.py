"""Conversions between domain values and common_interfaces messages, one function per direction.

Frames and units are those of the topic table (``msgs_py.topics``): ECI states in m and m/s,
accelerations in m/s^2, times in s since the scenario epoch (= ROS sim time).

Decoders (``*_from_<message>``) only read attributes, so the same function takes a live rclpy
message or one decoded from a bag by ``mcap_ros2.decoder.DecoderFactory`` (as
``msgs_py.bag.read_messages`` yields them). Encoders build rclpy message classes, imported on
first use: importing this module loads no rclpy and no ``*_msgs`` package.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from formation_guidance.propagator import Burn
from msgs_py.topics import ECI_FRAME, message_class

# diagnostic_msgs/msg/DiagnosticStatus level constants (a ``byte`` field: rclpy holds it as
# one-byte bytes, mcap_ros2 decodes it as an int).
DIAG_LEVELS = {"ok": b"\x00", "warn": b"\x01", "error": b"\x02", "stale": b"\x03"}


@functools.cache
def _cls(type_name: str) -> Any:
    """The rclpy class of ``pkg/msg/Type``, imported once, when an encoder first needs it."""
    return message_class(type_name)


def _ns_parts(t_s: float) -> tuple[int, int]:
    """(sec, nanosec) of a time or duration in s (>= 0), rounded to the nanosecond."""
    ns = round(t_s * 1e9)
    return ns // 1_000_000_000, ns % 1_000_000_000


def time_from_seconds(t_s: float) -> Any:
    """builtin_interfaces/Time of a sim time (s, >= 0), rounded to the nanosecond."""
    sec, nanosec = _ns_parts(t_s)
    return _cls("builtin_interfaces/msg/Time")(sec=sec, nanosec=nanosec)


def seconds_from_time(stamp: Any) -> float:
    """Seconds of a builtin_interfaces/Time (``sec`` + ``nanosec``)."""
    return stamp.sec + stamp.nanosec * 1e-9


def duration_from_seconds(dt_s: float) -> Any:
    """builtin_interfaces/Duration of a span (s, >= 0), rounded to the nanosecond."""
    sec, nanosec = _ns_parts(dt_s)
    return _cls("builtin_interfaces/msg/Duration")(sec=sec, nanosec=nanosec)


def seconds_from_duration(d: Any) -> float:
    """Seconds of a builtin_interfaces/Duration."""
    return d.sec + d.nanosec * 1e-9


def clock_from_seconds(t_s: float) -> Any:
    """rosgraph_msgs/Clock of a sim time (s)."""
    return _cls("rosgraph_msgs/msg/Clock")(clock=time_from_seconds(t_s))


def seconds_from_clock(msg: Any) -> float:
    """Sim time (s) of a rosgraph_msgs/Clock."""
    return seconds_from_time(msg.clock)


def _vec(v: NDArray | Sequence[float]) -> Any:
    return _cls("geometry_msgs/msg/Vector3")(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _arr(v: Any) -> NDArray:
    """[x, y, z] of a Vector3 or Point."""
    return np.array([v.x, v.y, v.z])


@dataclass(frozen=True)
class StampedState:
    """A state decoded from an Odometry: time (s), frame, body name, r (m), v (m/s)."""

    t_s: float
    frame_id: str
    name: str
    r_m: NDArray
    v_mps: NDArray

    @property
    def vector(self) -> NDArray:
        return np.concatenate([self.r_m, self.v_mps])


def odometry_from_state(
    t_s: float,
    name: str,
    r_m: NDArray,
    v_mps: NDArray,
    frame_id: str = ECI_FRAME,
    sigmas: tuple[float, float] | None = None,
) -> Any:
    """nav_msgs/Odometry of a position and velocity, both expressed in ``frame_id`` axes;
    ``sigmas`` (m, m/s) fill the position and velocity variances on the covariance diagonals."""
    msg = _cls("nav_msgs/msg/Odometry")()
    if sigmas is not None:
        pv, vv = float(sigmas[0]) ** 2, float(sigmas[1]) ** 2
        msg.pose.covariance = [pv if k in (0, 7, 14) else 0.0 for k in range(36)]
        msg.twist.covariance = [vv if k in (0, 7, 14) else 0.0 for k in range(36)]
    msg.header.stamp = time_from_seconds(t_s)
    msg.header.frame_id = frame_id
    msg.child_frame_id = name
    p = msg.pose.pose.position
    p.x, p.y, p.z = (float(c) for c in r_m)
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear = _vec(v_mps)
    return msg


def state_from_odometry(msg: Any) -> StampedState:
    """The state of an Odometry (the inverse of ``odometry_from_state``; covariances dropped)."""
    return StampedState(
        seconds_from_time(msg.header.stamp),
        msg.header.frame_id,
        msg.child_frame_id,
        _arr(msg.pose.pose.position),
        _arr(msg.twist.twist.linear),
    )


def sigmas_from_odometry(msg: Any) -> tuple[float, float]:
    """(position sigma m, velocity sigma m/s) from the x variances on the covariance diagonals
    (the ``sigmas`` of ``odometry_from_state``; (0, 0) for a state without navigation error)."""
    return float(np.sqrt(msg.pose.covariance[0])), float(np.sqrt(msg.twist.covariance[0]))


def ack_from_time(t_s: float, node_id: str) -> Any:
    """Lockstep ack: node ``node_id`` has finished with sim time t_s (topics.LOCKSTEP_ACK)."""
    return _cls("std_msgs/msg/Header")(stamp=time_from_seconds(t_s), frame_id=node_id)


def time_from_ack(msg: Any) -> tuple[float, str]:
    """(sim time s, node id) of a lockstep ack; the inverse of ``ack_from_time``."""
    return seconds_from_time(msg.stamp), msg.frame_id


def accel_cmd_from_vector(t_s: float, accel_mps2: NDArray, frame_id: str = ECI_FRAME) -> Any:
    """geometry_msgs/Vector3Stamped acceleration command (m/s^2) in ``frame_id`` (``eci`` or
    ``<chief>_lvlh``)."""
    msg = _cls("geometry_msgs/msg/Vector3Stamped")()
    msg.header.stamp = time_from_seconds(t_s)
    msg.header.frame_id = frame_id
    msg.vector = _vec(accel_mps2)
    return msg


def vector_from_accel_cmd(msg: Any) -> tuple[float, str, NDArray]:
    """(time s, frame_id, acceleration m/s^2) of an acceleration command."""
    return seconds_from_time(msg.header.stamp), msg.header.frame_id, _arr(msg.vector)


def schedule_from_burns(deputy: str, t0_s: float, burns: Sequence[Burn]) -> Any:
    """Burn schedule as a piecewise-constant acceleration profile (MultiDOFJointTrajectory).

    header.stamp = plan epoch t0, frame ``eci``, joint_names = [deputy]; each burn gives a
    point at its start (accelerations[0].linear = thrust acceleration, m/s^2) and a point at
    its end with zero acceleration; time_from_start is relative to t0. No points = cancel.
    """
    msg = _cls("trajectory_msgs/msg/MultiDOFJointTrajectory")()
    point, transform, twist = (
        _cls("trajectory_msgs/msg/MultiDOFJointTrajectoryPoint"),
        _cls("geometry_msgs/msg/Transform"),
        _cls("geometry_msgs/msg/Twist"),
    )
    msg.header.stamp = time_from_seconds(t0_s)
    msg.header.frame_id = ECI_FRAME
    msg.joint_names = [deputy]
    for b in sorted(burns, key=lambda b: b.t_start_s):
        for t, a in ((b.t_start_s, b.accel_eci_mps2), (b.t_start_s + b.duration_s, np.zeros(3))):
            pt = point()
            pt.transforms = [transform()]
            pt.velocities = [twist()]
            pt.accelerations = [twist(linear=_vec(a))]
            pt.time_from_start = duration_from_seconds(t - t0_s)
            msg.points.append(pt)
    return msg


def burns_from_schedule(msg: Any) -> tuple[str, float, list[Burn]]:
    """(deputy, t0 s, burns) of a burn schedule; the inverse of ``schedule_from_burns``.

    The burns are on row 1 (a chief/deputy pair) and carry no planned impulse."""
    t0 = seconds_from_time(msg.header.stamp)
    deputy = msg.joint_names[0] if msg.joint_names else ""
    burns = []
    for cur, nxt in itertools.pairwise(list(msg.points)):
        a = _arr(cur.accelerations[0].linear)
        if np.any(a != 0.0):
            ta = t0 + seconds_from_duration(cur.time_from_start)
            tb = t0 + seconds_from_duration(nxt.time_from_start)
            burns.append(Burn(1, ta, tb - ta, a))
    return deputy, t0, burns


def diagnostics_from_status(
    t_s: float,
    name: str,
    level: str,
    message: str,
    values: Mapping[str, object] | None = None,
    hardware_id: str = "",
) -> Any:
    """A one-status diagnostic_msgs/DiagnosticArray; ``level`` is ok, warn, error or stale;
    floats are written with 9 significant digits."""
    status = _cls("diagnostic_msgs/msg/DiagnosticStatus")(
        level=DIAG_LEVELS[level], name=name, message=message, hardware_id=hardware_id
    )
    key_value = _cls("diagnostic_msgs/msg/KeyValue")
    status.values = [key_value(key=str(k), value=_fmt(v)) for k, v in (values or {}).items()]
    arr = _cls("diagnostic_msgs/msg/DiagnosticArray")(status=[status])
    arr.header.stamp = time_from_seconds(t_s)
    return arr


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.9g}"
    return str(v)


def status_from_diagnostics(msg: Any) -> list[dict[str, object]]:
    """Each status as {name, level (int), message, values: {key: str}}."""
    return [
        {
            "name": s.name,
            "level": int.from_bytes(s.level, "little")
            if isinstance(s.level, bytes)
            else int(s.level),
            "message": s.message,
            "values": {kv.key: kv.value for kv in s.values},
        }
        for s in msg.status
    ]
