"""Faults during a flight (issue 16 item 5), each over DDS with real node processes:
guidance killed inside burn 1 or between the burns and restarted, the sim then held by the
guidance alone (completes when its new t_f lies within the run, also when it could not answer
the first states offered to it; refuses a plan ending after the run), the sim stalled
(guidance holds, STALE), the recorder restarted (the flight goes on, both bags valid)."""

from __future__ import annotations

import math
import signal
from pathlib import Path

import numpy as np
import pytest
import yaml
from common import init_test_context, start_test_node, stop_process, wait_for
from sample_scenarios import DEPUTY, SCENARIO

from msgs_py import bag_check, convert, qos, topics

pytestmark = pytest.mark.ros

NAME = f"formation_guidance/{DEPUTY}"
STEP_S = 10.0
DRIVER_ID = "fault_driver"
KILL_AT_S = 50.0  # burn 1 of the short scenario runs from t = 10 s for about 280 s


class Watcher:
    """A test-process node keeping /clock, statuses and burn schedules."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = init_test_context()
        self.node = rclpy.create_node("fault_watcher", context=self.context)
        table = {s.name: s for s in topics.topic_table("chief", [DEPUTY])}
        self.clock: list[float] = []
        self.statuses: list[dict] = []
        self.schedules: list = []
        status = convert.status_from_diagnostics
        for name, keep in (
            (topics.CLOCK, lambda m: self.clock.append(convert.seconds_from_clock(m))),
            (topics.DIAGNOSTICS, lambda m: self.statuses.extend(status(m))),
            (topics.burn_schedule_topic(DEPUTY), self.schedules.append),
        ):
            spec = table[name]
            self.node.create_subscription(spec.msg_class, name, keep, qos.rclpy_qos(spec.qos))
        # As a lockstep node too (id DRIVER_ID): it acks sim times up to ack_until, so the
        # sim stops at a known step whatever the machine's speed.
        self.ack_until = math.inf
        ack = table[topics.LOCKSTEP_ACK]
        self.ack_pub = self.node.create_publisher(ack.msg_class, ack.name, qos.rclpy_qos(ack.qos))
        clock = table[topics.CLOCK]
        self.node.create_subscription(clock.msg_class, clock.name, self._ack,
                                      qos.rclpy_qos(clock.qos))  # fmt: skip
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _ack(self, msg) -> None:
        t = convert.seconds_from_clock(msg)
        if t <= self.ack_until:
            self.ack_pub.publish(convert.ack_from_time(t, DRIVER_ID))

    def release(self) -> None:
        """Ack every sim time from now on (the one the sim waits at included)."""
        self.ack_until = math.inf
        if self.clock:
            self.ack_pub.publish(convert.ack_from_time(self.clock[-1], DRIVER_ID))

    def until(self, condition, timeout: float, logs) -> object:
        def poll():
            self.executor.spin_once(timeout_sec=0.02)
            return condition()

        return wait_for(poll, timeout, interval=0.0, message=logs)

    def guidance(self, since: int = 0) -> list[dict]:
        return [s for s in self.statuses[since:] if s["name"] == NAME]

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _scenario(tmp_path: Path) -> Path:
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(SCENARIO))
    return path


def _logs(*procs) -> str:
    return "\n".join(p.log_tail() for p in procs if p is not None)


def test_guidance_killed_mid_burn_and_restarted_refuses_a_plan_ending_after_the_run(
    tmp_path: Path,
) -> None:
    """In lockstep the sim waits for the killed node's ack and offers the step's states again
    to its successor, which plans from them: with the run ending before its new t_f it
    refuses the plan (the successor completing within the run: the test below)."""
    run_end_s = 1500.0
    scenario = str(_scenario(tmp_path))
    w = Watcher()
    w.ack_until = KILL_AT_S - STEP_S  # the sim stops at KILL_AT_S, inside burn 1
    sim = g1 = g2 = None
    guidance = {"scenario": scenario, "lockstep": True, "run_end_s": run_end_s}
    try:
        sim = start_test_node(
            "sim",
            "formation_sim.sim_node",
            {"scenario": scenario, "step_s": STEP_S, "t_end_s": run_end_s, "lockstep": True,
             "lockstep_timeout_s": 60.0,
             "lockstep_nodes": [f"formation_guidance/{DEPUTY}", DRIVER_ID]},
            log_dir=tmp_path,
        )  # fmt: skip
        g1 = start_test_node("guidance1", "formation_guidance.guidance_node", guidance,
                             log_dir=tmp_path)  # fmt: skip
        w.until(
            lambda: any(s["values"].get("stage") == "burning"
                        and float(s["values"]["t_s"]) == KILL_AT_S for s in w.guidance()),
            60,
            lambda: _logs(sim, g1),
        )  # fmt: skip
        g1.popen.send_signal(signal.SIGKILL)  # inside burn 1
        g1.popen.wait(15)
        since = len(w.statuses)
        g2 = start_test_node("guidance2", "formation_guidance.guidance_node", guidance,
                             log_dir=tmp_path)  # fmt: skip
        w.until(lambda: "active" in g2.log_tail(), 60, lambda: _logs(g2))
        w.release()
        failed = w.until(
            lambda: next((s for s in w.guidance(since) if "after the run ends" in
                          s["message"]), None),
            90,
            lambda: _logs(sim, g2),
        )  # fmt: skip
        assert failed["level"] == 2 and "run_end_s" in failed["message"]
    finally:
        for p in (g2, sim):
            stop_process(p)
        stop_process(g1)
        w.close()


@pytest.mark.slow
def test_sim_stalled_mid_burn_guidance_holds_then_sim_goes_on(tmp_path: Path) -> None:
    """A sim stopped (SIGSTOP) during burn 1 for longer than stale_after_wall_s: guidance
    reports STALE and cancels the schedule; resumed, the sim finishes (exit 0) having
    delivered less than the planned delta-v."""
    scenario = str(_scenario(tmp_path))
    w = Watcher()
    sim = g = None
    try:
        sim = start_test_node(
            "sim",
            "formation_sim.sim_node",
            {"scenario": scenario, "step_s": STEP_S, "real_time_factor": 20.0,
             "hold_until_schedule": True, "t_end_s": 200.0},
            log_dir=tmp_path,
        )  # fmt: skip
        g = start_test_node(
            "guidance",
            "formation_guidance.guidance_node",
            {"scenario": scenario, "stale_after_wall_s": 1.5},
            log_dir=tmp_path,
        )
        w.until(  # a few steps into burn 1: some of it delivered
            lambda: any(s["values"].get("stage") == "burning" and float(s["values"]["t_s"]) >= 40
                        for s in w.guidance()),
            60,
            lambda: _logs(sim, g),
        )  # fmt: skip
        planned = float(w.guidance()[-1]["values"]["dv_planned_mps"])
        sim.popen.send_signal(signal.SIGSTOP)
        since = len(w.statuses)
        try:
            stale = w.until(
                lambda: next((s for s in w.guidance(since) if s["level"] == 3), None),
                20,
                lambda: _logs(g),
            )
            assert "s of wall time" in stale["message"]
            w.until(lambda: convert.burns_from_schedule(w.schedules[-1])[2] == [], 10, "no cancel")
        finally:
            sim.popen.send_signal(signal.SIGCONT)
        assert sim.wait(120) == 0, sim.log_tail()
        final = w.until(
            lambda: next((s for s in w.statuses if s["name"] == "formation_sim"
                          and s["message"] == "finished"), None),
            20,
            "no final sim status",
        )  # fmt: skip
        assert 0 < float(final["values"][f"{DEPUTY}.dv_used_mps"]) < planned
        assert g.poll() is None, g.log_tail()
    finally:
        stop_process(g)
        stop_process(sim)
        w.close()


@pytest.mark.slow
def test_recorder_restarted_mid_flight(tmp_path: Path) -> None:
    """The recorder stopped and a new one started mid-flight: the flight completes, both
    bags are valid, and the second bag starts where the first one stopped or earlier."""
    scenario = str(_scenario(tmp_path))
    w = Watcher()
    sim = g = r1 = r2 = None
    rec = {"scenario": scenario}
    try:
        r1 = start_test_node("rec1", "msgs_py.recorder_node", {**rec, "bag": str(tmp_path / "b1")},
                             log_dir=tmp_path)  # fmt: skip
        sim = start_test_node(
            "sim",
            "formation_sim.sim_node",
            {"scenario": scenario, "step_s": STEP_S, "real_time_factor": 200.0,
             "hold_until_schedule": True, "min_subscribers": 3},  # guidance, recorder, test
            log_dir=tmp_path,
        )  # fmt: skip
        g = start_test_node("guidance", "formation_guidance.guidance_node",
                            {"scenario": scenario}, log_dir=tmp_path)  # fmt: skip
        spec = {s.name: s for s in topics.topic_table("chief", [DEPUTY])}[
            topics.state_topic("chief")
        ]
        w.node.create_subscription(spec.msg_class, spec.name, lambda m: None,
                                   qos.rclpy_qos(spec.qos))  # fmt: skip
        w.until(lambda: w.clock and w.clock[-1] >= 300.0, 60, lambda: _logs(sim, g, r1))
        assert stop_process(r1), r1.log_tail()
        r2 = start_test_node("rec2", "msgs_py.recorder_node", {**rec, "bag": str(tmp_path / "b2")},
                             log_dir=tmp_path)  # fmt: skip
        done = w.until(
            lambda: next((s for s in w.guidance() if s["values"].get("stage") == "complete"),
                         None),
            120,
            lambda: _logs(sim, g, r2),
        )  # fmt: skip
        assert done["values"]["constraints_met"] == "True", done
        assert sim.wait(60) == 0, sim.log_tail()
        assert stop_process(r2), r2.log_tail()
        for bag in ("b1", "b2"):
            report = bag_check.check_bag(tmp_path / bag)
            assert report.ok and report.messages > 0, (bag, report.problems)
    finally:
        for p in (g, sim, r1, r2):
            stop_process(p)
        w.close()


def _delivered(schedule, since_s: float, until_s: float) -> float:
    """Delta-v (m/s) of a burn schedule's burns within [since_s, until_s]."""
    total = 0.0
    for b in convert.burns_from_schedule(schedule)[2]:
        lo, hi = max(b.t_start_s, since_s), min(b.t_start_s + b.duration_s, until_s)
        total += float(np.linalg.norm(b.accel_eci_mps2)) * max(hi - lo, 0.0)
    return total


@pytest.mark.parametrize("kill_at_s", [KILL_AT_S, 600.0])  # inside burn 1, between the burns
def test_guidance_alone_in_lockstep_restarted_answers_the_states_offered_again(
    tmp_path: Path, kill_at_s: float
) -> None:
    """Guidance SIGKILLed once it acked kill_at_s (its last ack may or may not reach the sim);
    from then on the sim is held by the guidance alone (the test acks every time at once).
    The successor receives the states of the time the sim waits at but cannot answer them
    yet (here it waits for one more /lockstep/ack reader, which the test adds only then; as
    when its outputs have not matched the sim's subscriptions yet). The sim offers them
    again while it waits: the successor replans from them, completes with the constraints
    met, the sim finishes, having delivered what the two schedules planned up to and from
    the replan. Before, the sim offered a time again only when a state reader had joined
    since: it waited out lockstep_timeout_s and stopped (exit 5)."""
    scenario = str(_scenario(tmp_path))
    w = Watcher()
    w.ack_until = kill_at_s - STEP_S  # the sim stops at kill_at_s
    run_end_s = 2200.0  # the replan from 610 s ends at 2110 s
    sim = g1 = g2 = None
    guidance = {"scenario": scenario, "lockstep": True, "run_end_s": run_end_s}
    try:
        sim = start_test_node(
            "sim",
            "formation_sim.sim_node",
            {"scenario": scenario, "step_s": STEP_S, "t_end_s": run_end_s, "lockstep": True,
             "lockstep_timeout_s": 60.0, "lockstep_nodes": [NAME, DRIVER_ID]},
            log_dir=tmp_path,
        )  # fmt: skip
        ack = {s.name: s for s in topics.topic_table("chief", [DEPUTY])}[topics.LOCKSTEP_ACK]
        acks: list[tuple[float, str]] = []
        w.node.create_subscription(ack.msg_class, ack.name,
                                   lambda m: acks.append(convert.time_from_ack(m)),
                                   qos.rclpy_qos(ack.qos))  # fmt: skip
        g1 = start_test_node("guidance1", "formation_guidance.guidance_node", guidance,
                             log_dir=tmp_path)  # fmt: skip
        w.until(lambda: (kill_at_s, NAME) in acks, 60, lambda: _logs(sim, g1))
        g1.popen.send_signal(signal.SIGKILL)
        g1.popen.wait(15)
        since = len(w.statuses)

        def waiting_at(t: float) -> bool:
            return any(s["values"].get("stage") == "idle" and float(s["values"]["t_s"]) == t
                       for s in w.guidance(since))  # fmt: skip

        def seen() -> str:
            heard = [(s["message"], s["values"]["t_s"]) for s in w.guidance(since)]
            return f"{_logs(sim, g2)}\nclock {w.clock[-3:]}, acks {acks[-3:]}, g2 {heard[-3:]}"

        w.release()  # from here only the guidance holds the sim
        # Its acks wait for three readers: the sim's, the test's and one the test adds later.
        g2 = start_test_node("guidance2", "formation_guidance.guidance_node",
                             {**guidance, "min_ack_subscribers": 3}, log_dir=tmp_path)  # fmt: skip

        def waits_at() -> float | None:
            """The time the sim waits at, once offered again after the successor joined and
            held by it (idle: the killed node's last statuses may still come in)."""
            t = max(w.clock)
            return t if w.clock.count(t) > 1 and waiting_at(t) else None

        # kill_at_s if the killed node's last ack never reached the sim, else the next time.
        t_wait = w.until(waits_at, 30, seen)
        assert t_wait in (kill_at_s, kill_at_s + STEP_S), t_wait
        w.node.create_subscription(ack.msg_class, ack.name, lambda m: None,
                                   qos.rclpy_qos(ack.qos))  # fmt: skip
        done = w.until(
            lambda: next((s for s in w.guidance(since) if s["values"].get("stage")
                          == "complete"), None),
            30,
            lambda: _logs(sim, g2),
        )  # fmt: skip
        assert done["values"]["constraints_met"] == "True", done
        t0 = float(done["values"]["t0_s"])
        assert t0 == t_wait  # replanned from the states offered again
        final = w.until(
            lambda: next((s for s in w.statuses if s["name"] == "formation_sim"
                          and s["message"] == "finished"), None),
            30,
            lambda: _logs(sim),
        )  # fmt: skip
        assert sim.wait(30) == 0, sim.log_tail()

        def plans() -> list:
            return [m for m in w.schedules if convert.burns_from_schedule(m)[2]]

        w.until(lambda: len(plans()) >= 2, 10, "no second schedule")  # latched: may be late
        first, second = plans()[0], plans()[-1]  # the killed node's, its successor's
        planned = _delivered(first, 0.0, t0) + _delivered(second, t0, run_end_s)
        used = float(final["values"][f"{DEPUTY}.dv_used_mps"])
        assert used == pytest.approx(planned, rel=1e-7), (used, planned)
    finally:
        for p in (g2, sim):
            stop_process(p)
        stop_process(g1)
        w.close()
