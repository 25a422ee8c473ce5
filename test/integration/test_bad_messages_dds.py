"""Bad messages over DDS (issue 16 items 1 and 2): a rogue publisher in the test process
sends what the issue found to stop or fool a node; each is refused, counted and reported as
a WARN ``<node>/input`` status with the reason, and the node runs on.

The sim runs in lockstep with this test as its only lockstep node, so every bad message is
taken before the step it was sent for (no dependence on machine speed); the guidance runs
against states and a /clock this test publishes, as the sim would."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from common import init_test_context, start_test_node, stop_process, wait_for

from formation_guidance.propagator import Burn
from formation_guidance.scenario import load_scenario
from msgs_py import convert, qos, topics

pytestmark = pytest.mark.ros

SCENARIO = "canx45_ato1000_ato500"
DEPUTY = "deputy1"
DRIVER_ID = "rogue_driver"
A_MAX = 0.0008475


class Rogue:
    """A test-process node: publishes on the table's topics, keeps statuses and the clock."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = init_test_context()
        self.node = rclpy.create_node("rogue", context=self.context)
        self.table = {s.name: s for s in topics.topic_table("chief", [DEPUTY])}
        self.statuses: list[dict] = []
        self.clock: list[float] = []
        self.pubs = {
            name: self.node.create_publisher(spec.msg_class, name, qos.rclpy_qos(spec.qos))
            for name, spec in self.table.items()
        }
        diag = self.table[topics.DIAGNOSTICS]
        self.node.create_subscription(
            diag.msg_class,
            diag.name,
            lambda m: self.statuses.extend(convert.status_from_diagnostics(m)),
            qos.rclpy_qos(diag.qos),
        )
        clock = self.table[topics.CLOCK]
        self.node.create_subscription(
            clock.msg_class,
            clock.name,
            lambda m: self.clock.append(convert.seconds_from_clock(m)),
            qos.rclpy_qos(clock.qos),
        )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition, timeout: float, message) -> object:
        def poll():
            self.executor.spin_once(timeout_sec=0.02)
            return condition()

        return wait_for(poll, timeout, interval=0.0, message=message)

    def publish(self, topic: str, msg, readers: int = 1) -> None:
        self.spin_until(
            lambda: self.node.count_subscribers(topic) >= readers,
            30,
            f"{topic} unmatched {self.node.get_topic_names_and_types()}",
        )
        self.pubs[topic].publish(msg)

    def named(self, name: str) -> list[dict]:
        return [s for s in self.statuses if s["name"] == name]

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _cmd(t: float, a, frame: str = "eci"):
    msg = convert.accel_cmd_from_vector(max(t, 0.0), np.zeros(3), frame)
    msg.vector.x, msg.vector.y, msg.vector.z = (float(c) for c in a)
    if t < 0:
        msg.header.stamp.sec = int(t)
    return msg


def _schedule(t: float, change: str):
    msg = convert.schedule_from_burns(DEPUTY, t, [Burn(1, t + 1.0, 5.0, (A_MAX, 0.0, 0.0))])
    first, last = msg.points
    if change == "nan":
        first.accelerations[0].linear.x = math.nan
    elif change == "empty":
        last.accelerations = []
    elif change == "unsorted":
        msg.points = [last, first]
    elif change == "1e9 s":
        last.time_from_start = convert.duration_from_seconds(1e9)
    elif change == "no end":
        last.accelerations[0].linear.y = 1e-4
    return msg


CMD = topics.accel_cmd_topic(DEPUTY)
SCHED = topics.burn_schedule_topic(DEPUTY)
# (what is sent, the reason the sim must give), one per lockstep step from t = 10 s
SIM_CASES = [
    (lambda t: (CMD, _cmd(t, [math.nan, 0, 0])), "accel_cmd: not finite"),
    (lambda t: (CMD, _cmd(t, [math.inf, 0, 0])), "accel_cmd: not finite"),
    (lambda t: (CMD, _cmd(t, [1e-4, 0, 0], "bogus_frame")), "frame_id 'bogus_frame'"),
    (lambda t: (CMD, _cmd(t + 1e6, [1e-4, 0, 0])), "ahead of"),
    (lambda t: (CMD, _cmd(-5.0, [1e-4, 0, 0])), "negative"),
    (lambda t: (SCHED, _schedule(t, "nan")), "point 0 acceleration: not finite"),
    (lambda t: (SCHED, _schedule(t, "empty")), "point 1 has no accelerations"),
    (lambda t: (SCHED, _schedule(t, "unsorted")), "strictly increasing"),
    (lambda t: (SCHED, _schedule(t, "1e9 s")), "lasts"),
    (lambda t: (SCHED, _schedule(t, "no end")), "no burn end"),
]


def test_sim_survives_bad_commands_and_schedules_and_keeps_the_budget(tmp_path: Path) -> None:
    """Every bad command or schedule is refused with its reason; a 1e308 m/s^2 command is
    saturated and cut off at the delta-v budget; the sim finishes with exit 0."""
    budget = 0.02  # m/s: 23.6 s at the limit, spent within the flight
    step = 10.0
    t_end = step * (len(SIM_CASES) + 3)
    rogue = Rogue()
    sim = None
    try:
        sim = start_test_node(
            "sim",
            "formation_sim.sim_node",
            {
                "scenario": SCENARIO,
                "step_s": step,
                "t_end_s": t_end,
                "lockstep": True,
                "lockstep_nodes": [DRIVER_ID],
                "lockstep_timeout_s": 60.0,
                "dv_budget_mps": budget,
                "cmd_timeout_s": 1000.0,
            },
            log_dir=tmp_path,
        )
        t = 0.0
        k = 0
        while t <= t_end + 1e-9:
            rogue.spin_until(lambda t=t: t in rogue.clock, 60, lambda: sim.log_tail())
            if k == 0:
                rogue.publish(CMD, _cmd(t, [1e308, 0, 0]))  # saturated, held, then budget
            elif k <= len(SIM_CASES):
                topic, msg = SIM_CASES[k - 1][0](t)
                rogue.publish(topic, msg)
            rogue.publish(topics.LOCKSTEP_ACK, convert.ack_from_time(t, DRIVER_ID))
            t, k = t + step, k + 1
        assert sim.wait(60) == 0, sim.log_tail()
        rogue.spin_until(
            lambda: any(s["message"] == "finished" for s in rogue.named("formation_sim")),
            30,
            "no final status",
        )
        refusals = [s["message"] for s in rogue.named("formation_sim/input")]
        for _, reason in SIM_CASES:
            assert any(reason in m for m in refusals), (reason, refusals)
        final = [s for s in rogue.named("formation_sim") if s["message"] == "finished"][-1]
        values = final["values"]
        assert int(values["refused_messages"]) == len(SIM_CASES)
        assert int(values[f"{DEPUTY}.saturated"]) >= 1
        assert int(values[f"{DEPUTY}.budget_clipped"]) >= 1
        assert float(values[f"{DEPUTY}.dv_used_mps"]) == pytest.approx(budget, rel=1e-6)
    finally:
        stop_process(sim)
        rogue.close()


def _state(t: float, name: str, x: np.ndarray, frame: str = topics.ECI_FRAME):
    return convert.odometry_from_state(t, name, x[:3], x[3:], frame)


def test_guidance_survives_bad_states_and_clocks_and_refuses_a_chief_at_the_centre(
    tmp_path: Path,
) -> None:
    """Bad /clock and state messages are refused with their reasons, the node stays up; a
    start from a chief at r = 0 is refused by the state gate (no ZeroDivisionError)."""
    from std_srvs.srv import Trigger

    x = load_scenario(SCENARIO).initial_states()
    rogue = Rogue()
    guidance = None
    name = f"formation_guidance/{DEPUTY}"
    try:
        guidance = start_test_node(
            "guidance",
            "formation_guidance.guidance_node",
            {"scenario": SCENARIO, "deputy": DEPUTY, "autostart": False, "stale_after_s": 60.0},
            log_dir=tmp_path,
        )
        chief, dep = topics.state_topic("chief"), topics.state_topic(DEPUTY)

        def tick(t: float) -> None:
            rogue.publish(topics.CLOCK, convert.clock_from_seconds(t))
            rogue.publish(chief, _state(t, "chief", x[0]))
            rogue.publish(dep, _state(t, DEPUTY, x[1]))

        for t in (0.0, 10.0, 20.0, 30.0, 40.0, 50.0):
            tick(t)
        bad_clock = convert.clock_from_seconds(0.0)
        bad_clock.clock.sec = -5
        nan = x[0].copy()
        nan[0] = math.nan
        cases = [
            (topics.CLOCK, bad_clock, "clock: -5.0 s is negative"),
            (topics.CLOCK, convert.clock_from_seconds(20.0), "clock: went back"),
            (chief, _state(50.0, "chief", x[0], "bogus_frame"), "frame_id 'bogus_frame'"),
            (chief, _state(50.0, "chief", nan), "position: not finite"),
            (chief, _state(10.0, "chief", x[0]), "older than the last one"),  # 40 s old
            (chief, _state(1e6, "chief", x[0]), "ahead of"),
        ]
        for topic, msg, _ in cases:
            rogue.publish(topic, msg)
        for _, _, reason in cases:
            rogue.spin_until(
                lambda r=reason: any(r in s["message"] for s in rogue.named(f"{name}/input")),
                20,
                lambda r=reason: f"no refusal {r!r}\n{guidance.log_tail()}",
            )
        assert guidance.poll() is None, guidance.log_tail()
        # Good states still arrive after the bad ones; then a chief at the centre.
        tick(60.0)
        centre = x[0].copy()
        centre[:3] = 0.0
        rogue.publish(topics.CLOCK, convert.clock_from_seconds(70.0))
        rogue.publish(chief, _state(70.0, "chief", centre))
        rogue.publish(dep, _state(70.0, DEPUTY, x[1]))
        client = rogue.node.create_client(Trigger, topics.start_service(DEPUTY))
        rogue.spin_until(lambda: client.service_is_ready(), 30, "no start service")

        def refused_at_centre():
            future = client.call_async(Trigger.Request())
            rogue.spin_until(future.done, 30, "start service did not answer")
            r = future.result()
            return (not r.success and "chief is at r = 0" in r.message) and r

        rogue.spin_until(refused_at_centre, 20, lambda: guidance.log_tail())
        assert guidance.poll() is None, guidance.log_tail()
        assert "Traceback" not in guidance.log_tail(20000)
    finally:
        assert stop_process(guidance), guidance.log_tail() if guidance else ""
        rogue.close()


def test_guidance_holds_and_reports_stale_when_everything_goes_silent(tmp_path: Path) -> None:
    """Issue 16 item 3: while a plan executes, no /clock and no state for stale_after_wall_s
    of wall time is reported STALE and the schedule is cancelled (thrust held at zero); a
    second publisher of /clock is reported as another sim on the domain."""
    x = load_scenario(SCENARIO).initial_states()
    rogue = Rogue()
    guidance = None
    name = f"formation_guidance/{DEPUTY}"
    schedules: list = []
    spec = rogue.table[SCHED]
    rogue.node.create_subscription(
        spec.msg_class, SCHED, schedules.append, qos.rclpy_qos(spec.qos)
    )
    try:
        guidance = start_test_node(
            "guidance",
            "formation_guidance.guidance_node",
            {"scenario": SCENARIO, "deputy": DEPUTY, "method": "stm", "stale_after_wall_s": 2.0},
            log_dir=tmp_path,
        )
        chief, dep = topics.state_topic("chief"), topics.state_topic(DEPUTY)
        t = 0.0

        def tick() -> bool:
            nonlocal t
            rogue.publish(topics.CLOCK, convert.clock_from_seconds(t))
            rogue.publish(chief, _state(t, "chief", x[0]))
            rogue.publish(dep, _state(t, DEPUTY, x[1]))
            t += 10.0
            return bool(schedules)

        # Fly on (as a sim would, 1 step per 0.1 s) until the plan is out and executing.
        rogue.spin_until(
            lambda: tick() and any(s["values"].get("stage") in ("waiting_for_burn", "burning")
                                   for s in rogue.named(name)),
            90,
            lambda: guidance.log_tail(),
        )  # fmt: skip
        _, _, burns = convert.burns_from_schedule(schedules[0])
        assert burns
        silent_from = len(rogue.statuses)
        rogue.spin_until(  # now silence: nothing published
            lambda: any(s["level"] == 3 for s in rogue.statuses[silent_from:]
                        if s["name"] == name),
            20,
            lambda: guidance.log_tail(),
        )  # fmt: skip
        stale = next(s for s in rogue.statuses[silent_from:] if s["level"] == 3)
        assert "s of wall time" in stale["message"] and "holding" in stale["message"]
        rogue.spin_until(lambda: len(schedules) >= 2, 10, "no cancel")
        assert convert.burns_from_schedule(schedules[-1])[2] == []  # thrust held at zero
        # A second /clock publisher: another sim on this domain.
        spec = rogue.table[topics.CLOCK]
        rogue.node.create_publisher(spec.msg_class, topics.CLOCK, qos.rclpy_qos(spec.qos))
        rogue.spin_until(
            lambda: any("2 publishers of /clock" in s["message"]
                        for s in rogue.named(f"{name}/input")),
            20,
            lambda: guidance.log_tail(),
        )  # fmt: skip
        assert guidance.poll() is None, guidance.log_tail()
    finally:
        assert stop_process(guidance), guidance.log_tail() if guidance else ""
        rogue.close()
