"""msgs_py.convert's checked decoders (issue 16 item 1): each kind of bad message is refused
with a MessageError naming why, a good one decodes exactly as the plain decoder does, and a
Boundary counts refusals and judges stamps against the receiver's time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_guidance.errors import MessageError
from formation_guidance.propagator import Burn
from msgs_py import convert

R = np.array([7.0e6, 0.0, 0.0])
V = np.array([0.0, 7.5e3, 0.0])
BURNS = [Burn(1, 100.0, 50.0, (1e-4, 0.0, 0.0)), Burn(1, 3000.0, 20.0, (0.0, 2e-4, 0.0))]


def _boundary(now: float = 100.0, step: float = 10.0, stale: float = 60.0) -> convert.Boundary:
    return convert.Boundary(stale_s=stale, step_s=step, now_s=now)


def _state(t: float = 100.0, frame: str = "eci", name: str = "chief", r=R, v=V):
    msg = convert.odometry_from_state(t, name, np.zeros(3), np.zeros(3), frame)
    p = msg.pose.pose.position
    p.x, p.y, p.z = (float(c) for c in r)
    lin = msg.twist.twist.linear
    lin.x, lin.y, lin.z = (float(c) for c in v)
    return msg


def test_good_messages_decode_as_the_plain_decoders() -> None:
    s = convert.checked_state(_state(), _boundary())
    plain = convert.state_from_odometry(_state())
    assert (s.t_s, s.frame_id, s.name) == (plain.t_s, plain.frame_id, plain.name)
    assert np.array_equal(s.vector, [*R, *V])
    cmd = convert.accel_cmd_from_vector(100.0, np.array([1e-4, 0, 0]), "chief_lvlh")
    assert convert.checked_accel_cmd(cmd, _boundary(), "chief")[1] == "lvlh"
    msg = convert.schedule_from_burns("deputy1", 90.0, BURNS)
    assert convert.checked_schedule(msg, "deputy1", 600.0) == convert.burns_from_schedule(msg)
    assert convert.checked_schedule(convert.schedule_from_burns("deputy1", 5.0, []), "deputy1",
                                    1.0)[2] == []  # fmt: skip


@pytest.mark.parametrize(
    ("msg", "reason"),
    [
        (_state(r=[math.nan, 0, 0]), "position: not finite"),
        (_state(v=[0, math.inf, 0]), "velocity: not finite"),
        (_state(frame="bogus_frame"), "frame_id 'bogus_frame' is not 'eci'"),
        (_state(frame="chief_lvlh"), "is not 'eci'"),  # a relative state on a state topic
        (_state(name=""), "empty child_frame_id"),
        (_state(t=1e6), "ahead of"),
        (_state(t=111.0), "ahead of"),  # more than one step
        (_state(t=39.0), "61 s old"),
    ],
)
def test_bad_states_are_refused(msg, reason: str) -> None:
    with pytest.raises(MessageError, match=reason):
        convert.checked_state(msg, _boundary())


def test_state_older_than_the_last_accepted_is_refused() -> None:
    b = _boundary()
    with pytest.raises(MessageError, match="older than the last one"):
        convert.checked_state(_state(t=60.0), b, latest_s=100.0)
    assert convert.checked_state(_state(t=110.0), b, latest_s=100.0).t_s == 110.0


def test_negative_stamps_and_clocks_are_refused() -> None:
    clock = convert.clock_from_seconds(0.0)
    clock.clock.sec = -5
    with pytest.raises(MessageError, match="negative"):
        convert.checked_clock(clock)
    b = _boundary(now=-math.inf)
    msg = _state()
    msg.header.stamp.sec = -5
    with pytest.raises(MessageError, match="negative"):
        convert.checked_state(msg, b)
    b = _boundary(now=100.0)
    assert convert.checked_clock(convert.clock_from_seconds(100.0), b) == 100
    with pytest.raises(MessageError, match="went back from t=100 s to t=50 s"):
        convert.checked_clock(convert.clock_from_seconds(50.0), b)


def test_a_clock_behind_newer_states_is_not_a_clock_going_back() -> None:
    # After a cut link the repaired /clock backlog lags states already taken (t=570 s):
    # only a clock behind the last accepted clock is a second or restarted sim.
    b = _boundary(now=570.0)
    b.clock_s = 330.0
    assert convert.checked_clock(convert.clock_from_seconds(450.0), b) == 450.0
    assert b.clock_s == 450.0
    with pytest.raises(MessageError, match="went back from t=450 s to t=440 s"):
        convert.checked_clock(convert.clock_from_seconds(440.0), b)


@pytest.mark.parametrize(
    ("frame", "accel", "t", "reason"),
    [
        (
            "bogus_frame",
            [1e-4, 0, 0],
            100.0,
            "frame_id 'bogus_frame' is not 'eci' or 'chief_lvlh'",
        ),
        ("deputy1_lvlh", [1e-4, 0, 0], 100.0, "is not 'eci' or 'chief_lvlh'"),
        ("eci", [math.nan, 0, 0], 100.0, "not finite"),
        ("eci", [math.inf, 0, 0], 100.0, "not finite"),
        ("eci", [1e-4, 0, 0], 1e6, "ahead of"),
        ("eci", [1e-4, 0, 0], 20.0, "old"),
    ],
)
def test_bad_commands_are_refused(frame: str, accel, t: float, reason: str) -> None:
    msg = convert.accel_cmd_from_vector(t, np.zeros(3), frame)
    msg.vector.x, msg.vector.y, msg.vector.z = (float(c) for c in accel)
    with pytest.raises(MessageError, match=reason):
        convert.checked_accel_cmd(msg, _boundary(), "chief")


def _schedule(**change):
    msg = convert.schedule_from_burns("deputy1", 90.0, BURNS)
    for key, value in change.items():
        k, attr = key.split("_", 1)
        pt = msg.points[int(k)]
        if attr == "accel":
            pt.accelerations[0].linear.x = value
        elif attr == "empty":
            pt.accelerations = []
        elif attr == "t":
            pt.time_from_start = convert.duration_from_seconds(value)
    return msg


@pytest.mark.parametrize(
    ("msg", "reason"),
    [
        (_schedule(**{"0_accel": math.nan}), "point 0 acceleration: not finite"),
        (_schedule(**{"0_accel": math.inf}), "point 0 acceleration: not finite"),
        (_schedule(**{"1_empty": True}), "point 1 has no accelerations"),
        (_schedule(**{"2_t": 5.0}), "strictly increasing"),  # unsorted points
        (_schedule(**{"1_t": 1e9}), "strictly increasing"),
        (_schedule(**{"3_accel": 1e-4}), "last point's acceleration is not zero"),
        (_schedule(**{"3_t": 1e9}), "point 2 lasts 9.99997e\\+08 s"),  # a 1e9 s burn
    ],
)
def test_bad_schedules_are_refused(msg, reason: str) -> None:
    with pytest.raises(MessageError, match=reason):
        convert.checked_schedule(msg, "deputy1", 600.0)


def test_back_to_back_burns_pass_the_checked_decoder() -> None:
    """A burn starting where the previous one ends (finite burns split into segments) gives
    two points at one time: a zero-length coast, not an unsorted schedule."""
    burns = [Burn(1, 100.0, 50.0, (1e-4, 0.0, 0.0)), Burn(1, 150.0, 30.0, (0.0, 2e-4, 0.0))]
    msg = convert.schedule_from_burns("deputy1", 90.0, burns)
    _, _, got = convert.checked_schedule(msg, "deputy1", 600.0)
    assert [(b.t_start_s, b.duration_s) for b in got] == [(100.0, 50.0), (150.0, 30.0)]
    np.testing.assert_array_equal(got[1].accel_eci_mps2, burns[1].accel_eci_mps2)
    # A tie after a thrusting point would be a zero-length burn: still refused.
    msg.points[1].time_from_start = msg.points[0].time_from_start
    with pytest.raises(MessageError, match="strictly increasing"):
        convert.checked_schedule(msg, "deputy1", 600.0)


def test_schedule_for_another_deputy_or_frame_is_refused() -> None:
    msg = convert.schedule_from_burns("deputy2", 90.0, BURNS)
    with pytest.raises(MessageError, match="joint_names"):
        convert.checked_schedule(msg, "deputy1", 600.0)
    msg = convert.schedule_from_burns("deputy1", 90.0, BURNS)
    msg.header.frame_id = "chief_lvlh"
    with pytest.raises(MessageError, match="frame_id"):
        convert.checked_schedule(msg, "deputy1", 600.0)


def test_boundary_without_a_step_bounds_the_future_by_the_stale_limit_and_counts() -> None:
    b = convert.Boundary(stale_s=60.0)
    b.check_stamp(1e9, "x")  # no time known yet: only the sign is judged
    b.advance(20.0)
    b.advance(10.0)
    assert b.now_s == 20.0  # never back
    b.check_stamp(79.0, "x")  # a topic lagging another by a few steps is fine
    with pytest.raises(MessageError, match="ahead") as exc:
        b.check_stamp(81.0, "state")
    assert b.refuse("/chief/state", exc.value)
    assert not b.refuse("/chief/state", exc.value)  # the same reason again: not re-reported
    assert b.total == 2 and b.refused["/chief/state"] == 2
    status = convert.status_from_diagnostics(b.diagnostics(20.0, "node", "/chief/state"))[0]
    assert status["name"] == "node/input" and status["level"] == 1
    assert status["values"]["refused_total"] == "2" and "ahead" in status["message"]


def test_non_finite_state_is_refused_with_what_it_said() -> None:
    with pytest.raises(MessageError) as exc:
        convert.checked_state(_state(v=[0, math.nan, 0]), _boundary())
    assert exc.value.decoded is not None and np.isnan(exc.value.decoded.v_mps[1])
    with pytest.raises(MessageError) as exc:
        convert.checked_state(_state(frame="bogus"), _boundary())
    assert exc.value.decoded is None
