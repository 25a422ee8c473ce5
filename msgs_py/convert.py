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
import math
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from formation_guidance.errors import MessageError
from formation_guidance.propagator import Burn
from msgs_py.topics import ECI_FRAME, lvlh_frame, message_class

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


def clock_from_seconds(t_s: float, into: Any = None) -> Any:
    """rosgraph_msgs/Clock of a sim time (s); ``into``: a Clock to fill and return instead
    of a new one (see ``odometry_from_state``)."""
    if into is None:
        return _cls("rosgraph_msgs/msg/Clock")(clock=time_from_seconds(t_s))
    into.clock.sec, into.clock.nanosec = _ns_parts(t_s)
    return into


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
    into: Any = None,
) -> Any:
    """nav_msgs/Odometry of a position and velocity, both expressed in ``frame_id`` axes;
    ``sigmas`` (m, m/s) fill the position and velocity variances on the covariance diagonals.

    ``into``: an Odometry made by this function to fill and return instead of a new one, for
    a publisher that sends one per step (rclpy serializes at ``publish``, so the message may
    change right after; building one costs ~20x filling it). Its covariances are kept
    unless ``sigmas`` is given: reuse a message for one topic, whose sigmas do not change."""
    msg = _cls("nav_msgs/msg/Odometry")() if into is None else into
    if sigmas is not None:
        pv, vv = float(sigmas[0]) ** 2, float(sigmas[1]) ** 2
        msg.pose.covariance = [pv if k in (0, 7, 14) else 0.0 for k in range(36)]
        msg.twist.covariance = [vv if k in (0, 7, 14) else 0.0 for k in range(36)]
    msg.header.stamp.sec, msg.header.stamp.nanosec = _ns_parts(t_s)
    msg.header.frame_id = frame_id
    msg.child_frame_id = name
    p = msg.pose.pose.position
    p.x, p.y, p.z = (float(c) for c in r_m)
    msg.pose.pose.orientation.w = 1.0
    w = msg.twist.twist.linear
    w.x, w.y, w.z = (float(c) for c in v_mps)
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


# -- validation at the boundary --------------------------------------------------------------
# The decoders above read what a message says; the ``checked_*`` decoders below also judge it
# (finite values, known frames, sane stamps, well-formed schedules) and raise MessageError
# with the reason. Node shells call these on everything they receive from a topic, count a
# refusal in their ``Boundary`` and report it on /diagnostics; nothing refused reaches a core.

FUTURE_SLACK_S = 1e-6  # a stamp up to this past "one step ahead" is the same step (ns rounding)


def checked_seconds(stamp: Any, what: str) -> float:
    """Seconds of a builtin_interfaces Time/Duration that must be finite and >= 0."""
    sec, nanosec = stamp.sec, stamp.nanosec
    if not (0 <= nanosec < 1_000_000_000):
        raise MessageError(f"{what}: nanosec {nanosec} outside [0, 1e9)")
    t = sec + nanosec * 1e-9
    if not (math.isfinite(t) and t >= 0.0):
        raise MessageError(f"{what}: {t} s is negative")
    return t


def _finite_vec(v: Any, what: str) -> NDArray:
    a = _arr(v)
    if not np.all(np.isfinite(a)):
        raise MessageError(f"{what}: not finite ({a[0]}, {a[1]}, {a[2]})")
    return a


@dataclass
class Boundary:
    """A receiver's view for judging stamps, and its count of refused messages.

    ``now_s`` is the receiver's sim time (-inf until it knows one: stamps are then only
    checked for sign); a stamp more than ``step_s`` ahead of it or more than ``stale_s``
    behind it is refused. ``step_s`` NaN (a node that does not own the clock, such as
    guidance: its topics may lag each other by a few steps under load) bounds the future by
    ``stale_s`` too."""

    stale_s: float
    step_s: float = math.nan
    now_s: float = -math.inf
    clock_s: float = -math.inf  # the newest /clock accepted (checked_clock)
    refused: Counter = field(default_factory=Counter)  # topic -> messages refused
    last_reason: dict[str, str] = field(default_factory=dict)
    _reported: tuple[str, float] = ("", -math.inf)  # last reported reason, wall time

    def advance(self, t_s: float) -> None:
        """An accepted time (clock or stamp): moves ``now_s`` forward, never back."""
        self.now_s = max(self.now_s, t_s)

    def check_stamp(self, t_s: float, what: str) -> None:
        """Refuse a stamp from the future (beyond one step) or older than the stale limit."""
        if not math.isfinite(self.now_s):
            return
        ahead = self.stale_s if math.isnan(self.step_s) else self.step_s
        if t_s > self.now_s + ahead + FUTURE_SLACK_S:
            raise MessageError(
                f"{what}: stamped t={t_s:.6g} s, {t_s - self.now_s:.6g} s ahead of "
                f"t={self.now_s:.6g} s (more than {ahead:.6g} s)"
            )
        if t_s < self.now_s - self.stale_s:
            raise MessageError(
                f"{what}: stamped t={t_s:.6g} s, {self.now_s - t_s:.6g} s old "
                f"(stale after {self.stale_s:.6g} s)"
            )

    def refuse(self, topic: str, exc: MessageError) -> bool:
        """Count a refused message; True when it should be reported now (a new reason, or
        one second of wall time since the last report: a flood is reported, not echoed)."""
        self.refused[topic] += 1
        reason = str(exc)
        self.last_reason[topic] = reason
        wall = time.monotonic()
        if reason != self._reported[0] or wall - self._reported[1] >= 1.0:
            self._reported = (reason, wall)
            return True
        return False

    @property
    def total(self) -> int:
        return sum(self.refused.values())

    def diagnostics(self, t_s: float, name: str, topic: str) -> Any:
        """The WARN status of a refusal on ``topic`` (``<name>/input`` on /diagnostics)."""
        values: dict[str, object] = {"refused_total": self.total}
        values.update({f"refused.{k}": v for k, v in sorted(self.refused.items())})
        stamp = t_s if math.isfinite(t_s) and t_s >= 0 else 0.0
        return diagnostics_from_status(
            stamp, f"{name}/input", "warn", f"refused {topic}: {self.last_reason[topic]}", values
        )


def checked_clock(msg: Any, boundary: Boundary | None = None) -> float:
    """Sim time (s) of a /clock message: finite, >= 0 and, with a ``boundary``, not behind
    the last /clock it accepted (a clock going back is a second sim or a restarted one).
    The last clock, not ``now_s``: after a cut link DDS repairs each topic at its own pace,
    so a /clock may arrive behind states already taken without any clock going back."""
    t = checked_seconds(msg.clock, "clock")
    if boundary is not None:
        if t < boundary.clock_s - FUTURE_SLACK_S:
            raise MessageError(f"clock: went back from t={boundary.clock_s:.6g} s to t={t:.6g} s")
        boundary.clock_s = max(boundary.clock_s, t)
    return t


def checked_state(
    msg: Any,
    boundary: Boundary,
    frames: Sequence[str] = (ECI_FRAME,),
    latest_s: float = -math.inf,
) -> StampedState:
    """``state_from_odometry`` of a state that is usable: frame in ``frames``, a body name,
    finite values, stamp per ``boundary`` and not older than ``latest_s`` (the newest state
    already accepted for that body: states of one body arrive in time order). A well-stamped
    state with non-finite values is refused with the decoded state as ``exc.decoded``."""
    frame = msg.header.frame_id
    name = msg.child_frame_id
    what = f"state of {name or '(no name)'}"
    if frame not in frames:
        raise MessageError(f"{what}: frame_id {frame!r} is not {' or '.join(map(repr, frames))}")
    if not name:
        raise MessageError("state: empty child_frame_id (the body's name)")
    t = checked_seconds(msg.header.stamp, what)
    boundary.check_stamp(t, what)
    if t < latest_s - FUTURE_SLACK_S:
        raise MessageError(f"{what}: stamped t={t:.6g} s, older than the last one t={latest_s}")
    try:
        r = _finite_vec(msg.pose.pose.position, f"{what} position")
        v = _finite_vec(msg.twist.twist.linear, f"{what} velocity")
    except MessageError as exc:
        # Refused, yet it says something: navigation failed. The receiver's state gate holds.
        raise MessageError(str(exc), decoded=state_from_odometry(msg)) from None
    return StampedState(t, frame, name, r, v)


def checked_accel_cmd(msg: Any, boundary: Boundary, chief: str) -> tuple[float, str, NDArray]:
    """``vector_from_accel_cmd`` of a usable command: frame ``eci`` or ``<chief>_lvlh``
    (returned as ``eci`` or ``lvlh``), finite, stamp per ``boundary``."""
    frame = msg.header.frame_id
    frames = {ECI_FRAME: "eci", lvlh_frame(chief): "lvlh"}
    if frame not in frames:
        raise MessageError(
            f"accel_cmd: frame_id {frame!r} is not {ECI_FRAME!r} or {lvlh_frame(chief)!r}"
        )
    t = checked_seconds(msg.header.stamp, "accel_cmd")
    boundary.check_stamp(t, "accel_cmd")
    return t, frames[frame], _finite_vec(msg.vector, "accel_cmd")


def checked_schedule(msg: Any, deputy: str, max_burn_s: float) -> tuple[str, float, list[Burn]]:
    """``burns_from_schedule`` of a well-formed schedule for ``deputy``: frame ``eci``,
    points strictly in time order (a burn's zero end point may share its time with the next
    burn's start), each with an acceleration, finite, the last one zero (a
    burn must end), each burn no longer than ``max_burn_s``. No points: a cancel."""
    what = f"burn_schedule of {deputy}"
    if msg.header.frame_id != ECI_FRAME:
        raise MessageError(f"{what}: frame_id {msg.header.frame_id!r} is not {ECI_FRAME!r}")
    if list(msg.joint_names) not in ([deputy], []):
        raise MessageError(f"{what}: joint_names {list(msg.joint_names)} are not [{deputy!r}]")
    t0 = checked_seconds(msg.header.stamp, what)
    points = list(msg.points)
    times, accels = [], []
    for k, pt in enumerate(points):
        if len(pt.accelerations) == 0:
            raise MessageError(f"{what}: point {k} has no accelerations")
        times.append(checked_seconds(pt.time_from_start, f"{what}: point {k} time_from_start"))
        accels.append(_finite_vec(pt.accelerations[0].linear, f"{what}: point {k} acceleration"))
    # Back-to-back burns (schedule_from_burns) give a burn's zero end point and the next
    # burn's start the same time: a zero-length coast, allowed; any other tie or step back is
    # refused, so a burn always has a positive duration.
    for k, (a, b) in enumerate(itertools.pairwise(times)):
        if b < a or (b == a and np.any(accels[k] != 0.0)):
            raise MessageError(f"{what}: points are not in strictly increasing time order")
    if accels and np.any(accels[-1] != 0.0):
        raise MessageError(f"{what}: the last point's acceleration is not zero (no burn end)")
    burns = []
    for k in range(len(points) - 1):
        if np.any(accels[k] != 0.0):
            ta, tb = t0 + times[k], t0 + times[k + 1]  # as burns_from_schedule computes them
            duration = tb - ta
            if duration > max_burn_s:
                raise MessageError(
                    f"{what}: burn at point {k} lasts {duration:.6g} s "
                    f"(more than {max_burn_s:.6g} s)"
                )
            burns.append(Burn(1, ta, duration, accels[k]))
    return deputy, t0, burns
