"""The lyapunov mode over DDS: formation-sim and formation-guidance as separate processes,
the test listening on /diagnostics (V, errors) and /deputy1/accel_cmd."""

from __future__ import annotations

import signal
import subprocess
import sys

import numpy as np
import pytest
import yaml
from common import init_test_context, ros_test_env, wait_for

from formation_guidance.scenario import load_scenario

pytestmark = pytest.mark.ros

DURATION_S = 600.0


@pytest.fixture()
def scenario_file(tmp_path):
    data = load_scenario("sengupta_lowe_pco1000_pco2000_a0_j2j6").source
    data = {**data, "maneuver": {**data["maneuver"], "duration_s": DURATION_S}}
    data["maneuver"].pop("periods")
    path = tmp_path / "lyap.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_lyapunov_mode_over_dds(scenario_file, tmp_path) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Vector3Stamped

    from msgs_py.convert import status_from_diagnostics

    env = ros_test_env()
    common_args = ["--ros-args", "-p", f"scenario:={scenario_file}"]
    guidance = subprocess.Popen(
        [sys.executable, "-m", "formation_guidance.guidance_node", *common_args],
        env=env,
        stdout=(tmp_path / "guidance.log").open("w"),
        stderr=subprocess.STDOUT,
    )
    sim = None
    context = init_test_context()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    node = rclpy.create_node("lyap_listener", context=context)
    statuses: list[dict] = []
    cmds: list[float] = []
    node.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        lambda m: statuses.extend(
            s for s in status_from_diagnostics(m) if s["name"] == "formation_guidance/deputy1"
        ),
        100,
    )
    node.create_subscription(
        Vector3Stamped, "/deputy1/accel_cmd", lambda m: cmds.append(m.header.stamp.sec), 100
    )
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    try:
        # Start the sim only once the guidance's publishers reach this listener, so the
        # first statuses (V at t = 0) are not lost to discovery.
        def connected():
            ex.spin_once(timeout_sec=0.05)
            return node.count_publishers("/deputy1/accel_cmd") >= 1

        wait_for(connected, 60, message="guidance did not come up")
        sim = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "formation_sim.sim_node",
                *common_args,
                "-p",
                "step_s:=10.0",
                "-p",
                "real_time_factor:=100.0",
                "-p",
                "min_subscribers:=1",
                "-p",
                "hold_timeout_s:=60.0",
            ],
            env=env,
            stdout=(tmp_path / "sim.log").open("w"),
            stderr=subprocess.STDOUT,
        )

        def finished():
            ex.spin_once(timeout_sec=0.05)
            return sim.poll() is not None

        wait_for(finished, 120, message=lambda: "sim did not finish")
        end = __import__("time").monotonic() + 1.0
        while __import__("time").monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        assert sim.returncode == 0, (tmp_path / "sim.log").read_text()
    finally:
        for p in (sim, guidance):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)  # as formation demo stops nodes
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(timeout=10)
                    pytest.fail(
                        f"{p.args[2]} ignored SIGTERM: "
                        + (tmp_path / "guidance.log").read_text()[-3000:]
                    )
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    controlling = [s for s in statuses if s["message"].endswith("controlling")]
    assert len(controlling) >= 20, (tmp_path / "guidance.log").read_text()[-2000:]
    V = np.array([float(s["values"]["V"]) for s in controlling])
    pos = np.array([float(s["values"]["pos_err_m"]) for s in controlling])
    assert V[-1] < 0.7 * V[0]  # 0.1 orbit: offline the same run ends at 0.57 V0
    assert np.all(np.diff(V) <= 1e-9 * V[0])  # a missed control period would show here
    assert pos[0] > 900 and pos[-1] < pos[0]
    assert len(cmds) >= 20
