"""The guidance node configured from ROS parameters alone, over DDS.

formation-guidance starts with nothing but ``--params-file`` of
config/guidance_canx45_ato500.params.yaml (no scenario: it knows its task, not the true
initial state) against formation-sim flying the
scenario canx45_ato1000_ato500, paced as the demo paces it; the guidance plans from the
states it receives and reports on /diagnostics a 'complete' whose errors at t_f meet the
tolerances. A bad parameter ends the node with exit code 2 and a line naming it.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from common import StatusListener, start_test_node, stop_process

from formation_guidance.scenario import load_scenario

pytestmark = pytest.mark.ros

PARAMS_FILE = Path(__file__).resolve().parents[2] / "config/guidance_canx45_ato500.params.yaml"
SCENARIO = "canx45_ato1000_ato500"
STATUS_NAME = "formation_guidance/deputy1"


@pytest.mark.slow
def test_guidance_from_params_file_alone_completes_within_tolerances(tmp_path) -> None:
    assert (
        "scenario"
        not in yaml.safe_load(PARAMS_FILE.read_text())["formation_guidance"]["ros__parameters"]
    )
    guidance = start_test_node(
        "guidance", "formation_guidance.guidance_node", log_dir=tmp_path, params_file=PARAMS_FILE
    )
    sim = None
    listener = StatusListener("params_dds_listener", STATUS_NAME, lambda: [guidance, sim])
    statuses, spin_until = listener.statuses, listener.spin_until
    try:
        spin_until(lambda: statuses, 60, "no guidance status")  # its heartbeat reaches us
        sim = start_test_node(
            "sim",
            "formation_sim.sim_node",
            {
                "scenario": SCENARIO,
                "step_s": 10.0,
                "real_time_factor": 1000.0,  # the demo's pace for impulsive methods
                "min_subscribers": 1,
                "hold_until_schedule": True,
                "hold_timeout_s": 90.0,
            },
            log_dir=tmp_path,
        )
        spin_until(lambda: sim.poll() is not None, 180, "sim did not finish")
        assert sim.returncode == 0, listener.logs()
        spin_until(
            lambda: any(s["values"].get("stage") == "complete" for s in statuses),
            30,
            "no complete status",
        )
    finally:
        stop_process(sim)
        stop_process(guidance)
        listener.close()

    final = next(s for s in statuses if s["values"].get("stage") == "complete")
    v = final["values"]
    assert final["level"] == 0, final
    assert v["constraints_met"] == "True", final
    assert v["evaluated"] == "received state at t_f"
    # The window came from periods: 1 and the received chief state, not from a scenario
    # (diagnostic values carry 6 significant digits).
    assert float(v["t_s"]) == pytest.approx(load_scenario(SCENARIO).t_final_s, rel=1e-6)
    for c in "xyz":
        assert abs(float(v[f"pos_err_{c}_m"])) <= 2.5
        assert abs(float(v[f"vel_err_{c}_mps"])) <= 0.1


BAD = [
    ({"target_type": "lvlh"}, "parameter target_type"),
    ({"periods": -1.0}, "parameter periods"),
    ({"target_type": "pco", "target_radius_m": -1.0}, "parameter target_radius_m"),
    ({"accel_max_mps2": "fast"}, "parameter accel_max_mps2"),
    ({"gravity_zonals": [2, 9]}, "parameter gravity_zonals"),
    ({"method": "warp"}, "parameter method"),
]


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory) -> list:
    """One guidance process per BAD case, all started at once (each exits at its parameter
    check, sharing nothing with the others), each waited for up to 30 s."""
    procs = [
        start_test_node(
            "guidance",
            "formation_guidance.guidance_node",
            params,
            log_dir=tmp_path_factory.mktemp(f"bad{k}"),
            params_file=PARAMS_FILE,
        )
        for k, (params, _) in enumerate(BAD)
    ]
    try:
        for proc in procs:
            proc.wait(30)  # one still running fails its test below, with its log
    finally:
        for proc in procs:
            stop_process(proc)
    return procs


@pytest.mark.parametrize("k", range(len(BAD)), ids=[named for _, named in BAD])
def test_a_bad_parameter_exits_2_naming_it(k: int, bad_runs) -> None:
    proc, named = bad_runs[k], BAD[k][1]
    assert proc.returncode == 2, proc.log_tail()
    assert named in proc.last_error_line(), proc.log_tail()
