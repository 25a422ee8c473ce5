"""Conversions between domain values and common_interfaces messages, one function per direction.

Frames and units are those of the topic table (``msgs_py.topics``): ECI states in m and m/s,
accelerations in m/s^2, times in s since the scenario epoch (= ROS sim time).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Transform, Twist, Vector3, Vector3Stamped
from nav_msgs.msg import Odometry
from numpy.typing import NDArray
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from formation_guidance.propagator import Burn
from msgs_py.topics import ECI_FRAME

DIAG_LEVELS = {
    "ok": DiagnosticStatus.OK,
    "warn": DiagnosticStatus.WARN,
    "error": DiagnosticStatus.ERROR,
    "stale": DiagnosticStatus.STALE,
}


def time_from_seconds(t_s: float) -> Time:
    """builtin_interfaces/Time of a sim time (s, >= 0), rounded to the nanosecond."""
    ns = round(t_s * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds_from_time(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def duration_from_seconds(dt_s: float) -> Duration:
    ns = round(dt_s * 1e9)
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds_from_duration(d: Duration) -> float:
    return d.sec + d.nanosec * 1e-9


def clock_from_seconds(t_s: float) -> Clock:
    return Clock(clock=time_from_seconds(t_s))


def seconds_from_clock(msg: Clock) -> float:
    return seconds_from_time(msg.clock)


def _vec(v: NDArray) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _arr(v: Vector3) -> NDArray:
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
) -> Odometry:
    """Odometry of a position and velocity, both expressed in ``frame_id`` axes; ``sigmas``
    (m, m/s) fill the position and velocity variances on the covariance diagonals."""
    msg = Odometry()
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


def state_from_odometry(msg: Odometry) -> StampedState:
    p = msg.pose.pose.position
    return StampedState(
        seconds_from_time(msg.header.stamp),
        msg.header.frame_id,
        msg.child_frame_id,
        np.array([p.x, p.y, p.z]),
        _arr(msg.twist.twist.linear),
    )


def ack_from_time(t_s: float, node_id: str) -> Header:
    """Lockstep ack: node ``node_id`` has finished with sim time t_s (topics.LOCKSTEP_ACK)."""
    return Header(stamp=time_from_seconds(t_s), frame_id=node_id)


def time_from_ack(msg: Header) -> tuple[float, str]:
    """(sim time s, node id) of a lockstep ack; the inverse of ``ack_from_time``."""
    return seconds_from_time(msg.stamp), msg.frame_id


def accel_cmd_from_vector(
    t_s: float, accel_mps2: NDArray, frame_id: str = ECI_FRAME
) -> Vector3Stamped:
    """Acceleration command (m/s^2) in ``frame_id`` (``eci`` or ``<chief>_lvlh``)."""
    msg = Vector3Stamped()
    msg.header.stamp = time_from_seconds(t_s)
    msg.header.frame_id = frame_id
    msg.vector = _vec(accel_mps2)
    return msg


def vector_from_accel_cmd(msg: Vector3Stamped) -> tuple[float, str, NDArray]:
    """(time s, frame_id, acceleration m/s^2) of an acceleration command."""
    return seconds_from_time(msg.header.stamp), msg.header.frame_id, _arr(msg.vector)


def schedule_from_burns(
    deputy: str, t0_s: float, burns: Sequence[Burn]
) -> MultiDOFJointTrajectory:
    """Burn schedule as a piecewise-constant acceleration profile.

    header.stamp = plan epoch t0, frame ``eci``, joint_names = [deputy]; each burn gives a
    point at its start (accelerations[0].linear = thrust acceleration, m/s^2) and a point at
    its end with zero acceleration; time_from_start is relative to t0. No points = cancel.
    """
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = time_from_seconds(t0_s)
    msg.header.frame_id = ECI_FRAME
    msg.joint_names = [deputy]
    for b in sorted(burns, key=lambda b: b.t_start_s):
        for t, a in ((b.t_start_s, b.accel_eci_mps2), (b.t_start_s + b.duration_s, np.zeros(3))):
            pt = MultiDOFJointTrajectoryPoint()
            pt.transforms = [Transform()]
            pt.velocities = [Twist()]
            pt.accelerations = [Twist(linear=_vec(a))]
            pt.time_from_start = duration_from_seconds(t - t0_s)
            msg.points.append(pt)
    return msg


def burns_from_schedule(msg: MultiDOFJointTrajectory) -> tuple[str, float, list[Burn]]:
    """(deputy, t0 s, burns) of a burn schedule; the inverse of ``schedule_from_burns``.

    The burns are on row 1 (a chief/deputy pair) and carry no planned impulse."""
    t0 = seconds_from_time(msg.header.stamp)
    deputy = msg.joint_names[0] if msg.joint_names else ""
    burns = []
    pts = list(msg.points)
    for cur, nxt in itertools.pairwise(pts):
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
) -> DiagnosticArray:
    """A one-status DiagnosticArray; ``level`` is ok, warn, error or stale."""
    status = DiagnosticStatus(
        level=DIAG_LEVELS[level], name=name, message=message, hardware_id=hardware_id
    )
    status.values = [KeyValue(key=str(k), value=_fmt(v)) for k, v in (values or {}).items()]
    arr = DiagnosticArray(status=[status])
    arr.header.stamp = time_from_seconds(t_s)
    return arr


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.9g}"
    return str(v)


def status_from_diagnostics(msg: DiagnosticArray) -> list[dict[str, object]]:
    """Each status as {name, level, message, values: {key: str}}."""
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
