"""The stm_corrected mode over DDS: formation-sim and formation-guidance as separate processes.

The guidance waits (autostart false) until this test calls its std_srvs/Trigger start
service; the sim holds at t = 0 until the plan arrives on the burn schedule, then runs as fast
as possible. The test sees the plan, the stages on /diagnostics in order and a final
'complete' whose achieved errors (from the states the guidance received) meet the tolerances.
"""

from __future__ import annotations

import time

import pytest
import yaml
from common import StatusListener, start_test_node, stop_process
from sample_scenarios import DEPUTY, SCENARIO

from msgs_py import convert, topics

pytestmark = [pytest.mark.ros, pytest.mark.slow]

STATUS_NAME = f"formation_guidance/{DEPUTY}"


def test_start_service_plans_executes_and_reports(tmp_path) -> None:
    from std_srvs.srv import Trigger

    scenario_file = tmp_path / "short.yaml"
    scenario_file.write_text(yaml.safe_dump(SCENARIO))

    scenario_param = {"scenario": str(scenario_file)}
    guidance = start_test_node(
        "guidance",
        "formation_guidance.guidance_node",
        {**scenario_param, "autostart": False, "status_wall_period_s": 0.2},
        log_dir=tmp_path,
    )
    sim = None
    listener = StatusListener("guidance_dds_listener", STATUS_NAME, lambda: [guidance, sim])
    statuses, schedules = listener.statuses, []
    table = topics.TopicIndex.of("chief", [DEPUTY])
    listener.subscribe(table.get(topics.Role.BURN_SCHEDULE, DEPUTY), schedules.append)
    client = listener.node.create_client(Trigger, topics.start_service(DEPUTY))
    spin_until = listener.spin_until

    try:
        # The guidance reports (heartbeat) before any state: start the sim once heard.
        spin_until(lambda: statuses, 60, "no guidance status")
        sim = start_test_node(
            "sim",
            "formation_sim.sim_node",
            {
                **scenario_param,
                "step_s": 10.0,
                "real_time_factor": 0.0,
                "min_subscribers": 1,
                "hold_until_schedule": True,
                "hold_timeout_s": 90.0,
            },
            log_dir=tmp_path,
        )
        # Without a start request the guidance only reports that it waits for one.
        spin_until(
            lambda: any(s["message"] == "idle: waiting for a start request" for s in statuses),
            60,
            "guidance never had usable states",
        )
        assert not schedules
        spin_until(lambda: client.service_is_ready(), 30, "no start service")
        future = client.call_async(Trigger.Request())
        spin_until(future.done, 30, "start service did not answer")
        resp = future.result()
        assert resp.success, resp.message
        assert resp.message == "planning (stm_corrected) from t=0.0s"
        spin_until(lambda: sim.poll() is not None, 120, "sim did not finish")
        assert sim.returncode == 0, listener.logs()
        spin_until(
            lambda: any(s["values"].get("stage") == "complete" for s in statuses),
            30,
            "no complete status",
        )
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            listener.ex.spin_once(timeout_sec=0.05)
    finally:
        stop_process(sim)
        stop_process(guidance)
        listener.close()

    assert len(schedules) == 1
    _, t0, burns = convert.burns_from_schedule(schedules[0])
    assert t0 == 0.0 and len(burns) == 2
    # Stages in order, each burn seen, nothing else in between.
    stages = [s["values"]["stage"] for s in statuses]
    order = ["idle", "planning", "waiting_for_burn", "burning", "coasting", "complete"]
    dedup = [s for i, s in enumerate(stages) if i == 0 or s != stages[i - 1]]
    assert dedup == [
        "idle", "planning", "waiting_for_burn", "burning", "waiting_for_burn", "burning",
        "coasting", "complete",
    ], dedup  # fmt: skip
    assert set(stages) == set(order)
    burning = {
        s["message"].split(" until")[0] for s in statuses if s["values"]["stage"] == "burning"
    }
    assert burning == {"burning 1 of 2", "burning 2 of 2"}
    final = next(s for s in statuses if s["values"]["stage"] == "complete")
    v = final["values"]
    assert final["level"] == 0, final
    assert v["evaluated"] == "received state at t_f"
    assert float(v["t_s"]) == pytest.approx(1500.0)
    for c in "xyz":
        assert abs(float(v[f"pos_err_{c}_m"])) <= 2.5
        assert abs(float(v[f"vel_err_{c}_mps"])) <= 0.1
    assert v["constraints_met"] == "True"
    # The sim flew the plan: the achieved overshoot is the predicted one (same model).
    assert float(v["achieved_Ex_m"]) == pytest.approx(float(v["predicted_Ex_m"]), abs=1e-3)
