"""Fault detection by QoS over DDS: a killed sim is detected by the guidance's state
subscriptions (liveliness lease, deadline) and a killed guidance by the sim's command
subscription, each reacting with zero thrust and an ERROR status naming the topic."""

from __future__ import annotations

import time

import numpy as np
import pytest
import yaml
from common import init_test_context, start_test_node, stop_process, wait_for

from formation_guidance.scenario import load_scenario
from msgs_py import convert, qos, topics

pytestmark = [pytest.mark.ros, pytest.mark.slow]

GUIDANCE = "formation_guidance/deputy1"
ERROR = 2  # diagnostic_msgs/DiagnosticStatus.ERROR


@pytest.fixture()
def scenario_file(tmp_path):
    data = load_scenario("sengupta_lowe_pco1000_pco2000_a0_j2j6").source
    data = {**data, "maneuver": {**data["maneuver"], "duration_s": 3000.0}}
    data["maneuver"].pop("periods")
    path = tmp_path / "lyap.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


class Listener:
    """This test's node: /clock, /diagnostics by status name, the deputy's commands."""

    def __init__(self, procs) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = init_test_context()
        self.node = rclpy.create_node("faults_test", context=self.context)
        self.ex = SingleThreadedExecutor(context=self.context)
        self.ex.add_node(self.node)
        self.procs = procs
        self.clock: list[float] = []
        self.statuses: dict[str, list[dict]] = {}
        self.cmds: list[tuple[float, float, np.ndarray]] = []  # (wall, stamp, accel)
        table = topics.TopicIndex.of("chief", ["deputy1"])

        def on_diag(msg) -> None:
            for s in convert.status_from_diagnostics(msg):
                self.statuses.setdefault(s["name"], []).append(s)

        def on_cmd(msg) -> None:
            t, _, a = convert.vector_from_accel_cmd(msg)
            self.cmds.append((time.monotonic(), t, a))

        for spec, cb in (
            (table.get(topics.Role.CLOCK), lambda m: self.clock.append(m.clock.sec)),
            (table.get(topics.Role.DIAGNOSTICS), on_diag),
            (table.get(topics.Role.ACCEL_CMD, "deputy1"), on_cmd),
            (table.get(topics.Role.STATE, "chief"), lambda m: None),  # sim's min_subscribers
        ):
            self.node.create_subscription(
                spec.msg_class, spec.name, cb, qos.requested_qos(spec.qos)
            )

    def until(self, cond, timeout, what):
        def step():
            self.ex.spin_once(timeout_sec=0.05)
            return cond()

        logs = lambda: "\n".join(p.log_tail() for p in self.procs if p is not None)  # noqa: E731
        return wait_for(step, timeout, message=lambda: f"{what}\n{logs()}")

    def errors(self, name: str, text: str) -> list[dict]:
        return [
            s for s in self.statuses.get(name, []) if s["level"] == ERROR and text in s["message"]
        ]

    def close(self) -> None:
        import rclpy

        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _sim_params(scenario_file) -> dict[str, object]:
    # Paced (0.1 s wall per 10 s step) so the flight outlives the kill by far.
    return {
        "scenario": str(scenario_file),
        "step_s": 10.0,
        "real_time_factor": 100.0,
        "min_subscribers": 2,
        "hold_until_command": True,
    }


def test_guidance_holds_when_the_sim_is_killed(scenario_file, tmp_path) -> None:
    guidance = start_test_node(
        "guidance",
        "formation_guidance.guidance_node",
        {"scenario": str(scenario_file), "state_deadline_s": 1.0, "state_lease_s": 1.0},
        log_dir=tmp_path,
    )
    sim = start_test_node("sim", "formation_sim.sim_node", _sim_params(scenario_file),
                          log_dir=tmp_path)  # fmt: skip
    ros = Listener([guidance, sim])
    try:
        # The listener's command reader may match after the flight started: wait for both.
        ros.until(
            lambda: ros.clock and ros.clock[-1] >= 200 and ros.cmds, 60, "the flight did not start"
        )
        assert np.any(ros.cmds[-1][2] != 0.0)  # controlling
        sim.popen.kill()  # no clean shutdown: the process is gone
        killed = time.monotonic()
        ros.until(lambda: ros.errors(GUIDANCE, "lost its liveliness"), 15, "no liveliness error")
        held = ros.errors(GUIDANCE, "holding zero thrust")
        assert held and any(t in held[0]["message"] for t in ("/chief/state", "/deputy1/state"))
        zero = [c for c in ros.cmds if c[0] > killed]
        assert zero and np.all(zero[-1][2] == 0.0)  # zero thrust commanded after the kill
        assert guidance.running()  # it holds; it does not crash
    finally:
        for p in (sim, guidance):
            stop_process(p, timeout=10)
        ros.close()


def test_sim_zeroes_the_command_when_the_guidance_is_killed(scenario_file, tmp_path) -> None:
    guidance = start_test_node(
        "guidance", "formation_guidance.guidance_node", {"scenario": str(scenario_file)},
        log_dir=tmp_path,
    )  # fmt: skip
    sim = start_test_node(
        "sim",
        "formation_sim.sim_node",
        {**_sim_params(scenario_file), "cmd_lease_s": 1.0, "cmd_deadline_s": 1.0},
        log_dir=tmp_path,
    )
    ros = Listener([guidance, sim])
    try:
        ros.until(lambda: ros.clock and ros.clock[-1] >= 200, 60, "the flight did not start")
        guidance.popen.kill()
        ros.until(
            lambda: ros.errors("formation_sim", "command zeroed"), 15, "no zeroed-command error"
        )
        msg = ros.errors("formation_sim", "command zeroed")[0]["message"]
        assert msg.startswith("deputy1: ") and "/deputy1/accel_cmd" in msg
        assert sim.running()  # the sim flies on with zero thrust
    finally:
        for p in (sim, guidance):
            stop_process(p, timeout=10)
        ros.close()
