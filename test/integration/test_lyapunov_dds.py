"""The lyapunov mode over DDS: formation-sim and formation-guidance as separate processes,
the test listening on /diagnostics (V, errors) and /deputy1/accel_cmd."""

from __future__ import annotations

import time

import numpy as np
import pytest
import yaml
from common import (
    init_test_context,
    run_demo,
    start_test_node,
    stop_process,
    wait_for,
)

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

    scenario_param = {"scenario": str(scenario_file)}
    guidance = start_test_node(
        "guidance", "formation_guidance.guidance_node", scenario_param, log_dir=tmp_path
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

        guidance.wait_ready(connected, 60)  # fails at once should the guidance exit
        sim = start_test_node(
            "sim",
            "formation_sim.sim_node",
            {
                **scenario_param,
                "step_s": 10.0,
                "real_time_factor": 100.0,
                "min_subscribers": 1,
                "hold_timeout_s": 60.0,
            },
            log_dir=tmp_path,
        )

        def finished():
            ex.spin_once(timeout_sec=0.05)
            return sim.poll() is not None

        wait_for(finished, 120, message=lambda: "sim did not finish")
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        assert sim.returncode == 0, (tmp_path / "sim.log").read_text()
    finally:
        for p in (sim, guidance):
            if not stop_process(p, timeout=10):
                pytest.fail(f"{p.name} ignored SIGINT:\n{guidance.log_tail()}")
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


@pytest.mark.slow
def test_demo_flies_lyapunov_and_judges_against_the_desired_orbit(scenario_file, tmp_path) -> None:
    """``formation demo`` with a continuous method: paced sim, a command per step, errors
    against the desired orbit, dv from the sim's ledger (0.1 orbit, loose tolerance)."""
    from msgs_py.bag import read_messages

    data = yaml.safe_load(scenario_file.read_text())
    data["maneuver"]["pos_tol_m"] = 1500.0  # 0.1 orbit only starts the reconfiguration
    data["maneuver"]["vel_tol_mps"] = 2.0
    scenario = tmp_path / "demo.yaml"
    scenario.write_text(yaml.safe_dump(data))
    bag = tmp_path / "bag"
    proc = run_demo(scenario, bag, tmp_path, "--no-plots")
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert "(method lyapunov)" in out and "Sengupta 2003, Table 5.1" in out
    cmds = list(read_messages(bag, topics=["/deputy1/accel_cmd"]))
    stamps = [m.message.header.stamp.sec for m in cmds]
    assert stamps == list(range(0, int(DURATION_S) + 1, 10)), stamps
    dv = float(next(ln for ln in out.splitlines() if "dv used" in ln).split()[2])
    assert 0 < dv < 1.0  # the sim's ledger; the whole 3-orbit flight costs 1.54 m/s
    ex = float(out.split("(Ex = ")[1].split()[0])
    assert ex < 1000.0  # started 1000 m from the desired 2 km orbit
