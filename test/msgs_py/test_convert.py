"""msgs_py.convert: every encoder/decoder pair round-trips, on the live rclpy message and on a
copy serialized by rclpy, written to MCAP and decoded by mcap_ros2 (as bag tools see it).

Times are quantised to the nanosecond by the encoders (builtin_interfaces sec/nanosec), so a
time comes back within half a nanosecond plus float64 rounding of the addition; everything
stored as float64 comes back exactly.
"""

from __future__ import annotations

import io
import math
import os
import string
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message

from formation_guidance.propagator import Burn
from msgs_py import convert
from msgs_py.msg_definitions import message_definition_text

REPO = Path(__file__).resolve().parents[2]
T_MAX_S = 1.0e6  # ~11.6 days since the epoch: far beyond any scenario
# Half a nanosecond of quantisation plus float64 rounding of t0 + offset at T_MAX_S.
TIME_ATOL_S = 0.5e-9 + 4 * T_MAX_S * sys.float_info.epsilon

times = st.floats(0.0, T_MAX_S, allow_nan=False)
names = st.text(string.ascii_letters + string.digits + "_/", min_size=1, max_size=24)
positions = st.lists(st.floats(-1e8, 1e8, allow_nan=False), min_size=3, max_size=3)
velocities = st.lists(st.floats(-2e4, 2e4, allow_nan=False), min_size=3, max_size=3)
accels = st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=3, max_size=3)
SETTINGS = settings(max_examples=40, deadline=None)  # no deadline: tests ignore machine speed


def _type_name(msg: Any) -> str:
    """``pkg/msg/Type`` of an rclpy message object."""
    return f"{type(msg).__module__.split('.')[0]}/msg/{type(msg).__name__}"


def _bag_copy(msg: Any) -> Any:
    """The message serialized by rclpy, written to an in-memory MCAP with rosbag2's schema
    text and read back by mcap_ros2's DecoderFactory, as ``msgs_py.bag.read_messages`` does."""
    type_name = _type_name(msg)
    buf = io.BytesIO()
    writer = Writer(buf)
    writer.start(profile="ros2")
    schema = writer.register_schema(
        name=type_name, encoding="ros2msg", data=message_definition_text(type_name).encode()
    )
    channel = writer.register_channel(topic="/t", message_encoding="cdr", schema_id=schema)
    writer.add_message(channel, log_time=0, data=serialize_message(msg), publish_time=0)
    writer.finish()
    buf.seek(0)
    reader = make_reader(buf, decoder_factories=[DecoderFactory()])
    ((_, _, _, decoded),) = list(reader.iter_decoded_messages())
    assert type(decoded) is not type(msg)  # really the bag decoder's object, not rclpy's
    return decoded


def _both(msg: Any) -> list[Any]:
    return [msg, _bag_copy(msg)]


def test_import_loads_no_ros() -> None:
    """Importing convert (and the bag reader) loads no rclpy and no message package."""
    code = (
        "import sys, msgs_py.convert, msgs_py.bag\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] == 'rclpy'\n"
        "             or m.split('.')[0].endswith('_msgs')\n"
        "             or m.split('.')[0] == 'builtin_interfaces')\n"
        "print(bad)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(REPO))
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


@SETTINGS
@given(times)
def test_time_round_trip(t: float) -> None:
    msg = convert.time_from_seconds(t)
    assert isinstance(msg.sec, int) and 0 <= msg.nanosec < 1_000_000_000
    for m in _both(msg):
        back = convert.seconds_from_time(m)
        assert abs(back - t) <= TIME_ATOL_S
        again = convert.time_from_seconds(back)  # the quantised value is a fixed point
        assert (again.sec, again.nanosec) == (msg.sec, msg.nanosec)


@SETTINGS
@given(times)
def test_duration_round_trip(dt: float) -> None:
    msg = convert.duration_from_seconds(dt)
    assert 0 <= msg.nanosec < 1_000_000_000
    for m in _both(msg):
        assert abs(convert.seconds_from_duration(m) - dt) <= TIME_ATOL_S


@SETTINGS
@given(times)
def test_clock_round_trip(t: float) -> None:
    for m in _both(convert.clock_from_seconds(t)):
        assert abs(convert.seconds_from_clock(m) - t) <= TIME_ATOL_S


@SETTINGS
@given(
    times,
    names,
    positions,
    velocities,
    st.sampled_from(["eci", "chief_lvlh"]),
    st.one_of(st.none(), st.tuples(st.floats(1e-3, 1e4), st.floats(1e-6, 10.0))),
)
def test_state_round_trip(
    t: float,
    name: str,
    r: list[float],
    v: list[float],
    frame: str,
    sigmas: tuple[float, float] | None,
) -> None:
    msg = convert.odometry_from_state(t, name, np.array(r), np.array(v), frame, sigmas)
    for m in _both(msg):
        s = convert.state_from_odometry(m)
        assert abs(s.t_s - t) <= TIME_ATOL_S
        assert (s.frame_id, s.name) == (frame, name)
        assert s.r_m.tolist() == r and s.v_mps.tolist() == v
        assert s.vector.tolist() == r + v
        assert convert.sigmas_from_odometry(m) == (sigmas or (0.0, 0.0))


@SETTINGS
@given(times, names)
def test_ack_round_trip(t: float, node_id: str) -> None:
    for m in _both(convert.ack_from_time(t, node_id)):
        t_back, id_back = convert.time_from_ack(m)
        assert abs(t_back - t) <= TIME_ATOL_S and id_back == node_id


@SETTINGS
@given(times, accels, st.sampled_from(["eci", "chief_lvlh"]))
def test_accel_cmd_round_trip(t: float, a: list[float], frame: str) -> None:
    for m in _both(convert.accel_cmd_from_vector(t, np.array(a), frame)):
        t_back, frame_back, a_back = convert.vector_from_accel_cmd(m)
        assert abs(t_back - t) <= TIME_ATOL_S
        assert frame_back == frame and a_back.tolist() == a


@st.composite
def schedules(draw: st.DrawFn) -> tuple[float, list[Burn]]:
    """A plan epoch and non-overlapping burns after it, each with a non-zero acceleration."""
    t0 = draw(st.floats(0.0, T_MAX_S / 2))
    t = t0
    burns = []
    for _ in range(draw(st.integers(0, 4))):
        t += draw(st.floats(0.0, 1e4))
        duration = draw(st.floats(1e-3, 1e3))
        a = draw(accels.filter(lambda a: any(c != 0.0 for c in a)))
        burns.append(Burn(1, t, duration, a))
        t += duration
    return t0, burns


@SETTINGS
@given(names, schedules())
def test_schedule_round_trip(deputy: str, schedule: tuple[float, list[Burn]]) -> None:
    t0, burns = schedule
    msg = convert.schedule_from_burns(deputy, t0, burns)
    for m in _both(msg):
        dep_back, t0_back, back = convert.burns_from_schedule(m)
        assert dep_back == deputy and abs(t0_back - t0) <= TIME_ATOL_S
        assert len(back) == len(burns)
        for got, want in zip(back, burns, strict=True):
            assert (got.index, got.dv_lvlh_mps) == (1, None)
            assert got.accel_eci_mps2 == want.accel_eci_mps2
            assert abs(got.t_start_s - want.t_start_s) <= TIME_ATOL_S
            # The end and the start are each quantised, so the duration carries both errors.
            assert abs(got.duration_s - want.duration_s) <= 2 * TIME_ATOL_S


def test_empty_schedule_is_a_cancel() -> None:
    for m in _both(convert.schedule_from_burns("deputy1", 12.5, [])):
        assert convert.burns_from_schedule(m) == ("deputy1", 12.5, [])


values = st.dictionaries(
    st.text(string.ascii_letters + "_.", min_size=1, max_size=16),
    st.one_of(
        st.floats(-1e9, 1e9, allow_nan=False),
        st.integers(-(10**9), 10**9),
        st.text(string.ascii_letters + " -", max_size=16),
    ),
    max_size=6,
)


@SETTINGS
@given(times, names, st.sampled_from(list(convert.DIAG_LEVELS)), names, values)
def test_status_round_trip(
    t: float, name: str, level: str, message: str, vals: dict[str, object]
) -> None:
    msg = convert.diagnostics_from_status(t, name, level, message, vals)
    for m in _both(msg):
        assert abs(convert.seconds_from_time(m.header.stamp) - t) <= TIME_ATOL_S
        (status,) = convert.status_from_diagnostics(m)
        assert status["name"] == name and status["message"] == message
        assert status["level"] == list(convert.DIAG_LEVELS).index(level)
        back: dict[str, str] = status["values"]  # type: ignore[assignment]
        assert list(back) == list(vals)
        for key, want in vals.items():
            if isinstance(want, float):
                # Floats travel as 9 significant digits: half a unit in the 9th digit.
                assert math.isclose(float(back[key]), want, rel_tol=5e-9, abs_tol=0.0)
            else:
                assert back[key] == str(want)


def test_encoders_filling_a_reused_message_give_what_a_new_one_would() -> None:
    """The sim reuses one message per topic (``into``): every field is the new step's, the
    same message object comes back, and the covariances of a navigation state stay."""
    r0, v0 = np.array([7.0e6, -1.5, 2.25]), np.array([0.5, 7.5e3, -3.0])
    msg = convert.odometry_from_state(10.0, "deputy1", r0, v0, sigmas=(2.0, 0.1))
    again = convert.odometry_from_state(
        20.000000001, "deputy1", 2 * r0, -v0, "chief_lvlh", into=msg
    )
    assert again is msg
    fresh = convert.odometry_from_state(
        20.000000001, "deputy1", 2 * r0, -v0, "chief_lvlh", sigmas=(2.0, 0.1)
    )
    assert serialize_message(again) == serialize_message(fresh)
    clock = convert.clock_from_seconds(5.0)
    assert convert.clock_from_seconds(17861.575278983, into=clock) is clock
    assert serialize_message(clock) == serialize_message(
        convert.clock_from_seconds(17861.575278983)
    )
