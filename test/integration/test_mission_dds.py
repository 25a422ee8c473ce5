"""The CanX-4&5 campaign (``canx45_campaign``) flown by the real nodes over DDS, coasts
shortened to a quarter orbit (issue 16 item 7; the full 50 orbits per formation is
benchmarks/bench_soak_dds.py): sim, guidance and recorder as separate processes, lockstep as
fast as possible. Every reconfiguration is planned at the scenario's phase epoch and meets
its tolerances, the guidance node reports each phase, the bag holds every step."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from common import init_test_context, ros_test_env

from formation_guidance.mission import with_coasts
from formation_guidance.scenario import load_scenario
from formation_sim.mission import CAMPAIGN
from formation_sim.mission_dds import fly_mission_dds

pytestmark = pytest.mark.ros

STEP_S = 60.0  # lands on no phase epoch; at most stale_after_s (60 s) of the guidance
COAST_PERIODS = 0.25  # orbits per formation (1490 s > PHASE_LEAD_S: each phase planned ahead)


@pytest.mark.slow
def test_shortened_campaign_over_dds_meets_every_tolerance_and_records_every_step(
    tmp_path: Path,
) -> None:
    sc = load_scenario(with_coasts(load_scenario(CAMPAIGN), COAST_PERIODS))
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(sc.source, sort_keys=False))
    f = fly_mission_dds(
        path, tmp_path / "flight", STEP_S, 0.2, timeout_s=240.0, env=ros_test_env()
    )
    logs = "\n".join((tmp_path / "flight" / f"{n}.log").read_text()[-2000:] for n in f.codes)
    assert f.clean_exit, (f.codes, logs)
    phases = f.phases()
    assert [p["scenario"] for p in phases] == [p.name for p in sc.mission.phases], logs
    for got, planned in zip(phases, sc.mission.phases, strict=True):
        assert got["met"], got
        # Planned from the states coasted to the phase's epoch (no step lands on one).
        assert got["t0_s"] == pytest.approx(planned.t_start_s, abs=1e-3)
        assert got["t_final_s"] == pytest.approx(planned.t_final_s, abs=1e-3)
        assert got["achieved_Ex_m"] < 2.5 and got["dv_planned_mps"] > 0.01
    assert str(f.guidance_status["message"]).startswith("mission complete: 3 of 3"), logs
    assert f.sim_status["message"] == "finished"
    # The sim delivered what was planned, no more (diagnostics carry 9 digits).
    planned = sum(p["dv_planned_mps"] for p in phases)
    assert f.dv_delivered_mps() == pytest.approx(planned, rel=1e-7)
    assert f.bag_ok, f.bag_problems
    for t in f.topics:  # every sim time of the run, on every per-step topic
        assert t.complete and t.largest_gap_s <= STEP_S + 1e-6, t
    assert f.topics[0].expected == f.steps + 1 > 300
    # Each process's memory, sampled through the flight, flat once the first phase is over.
    growth = f.memory_growth()
    assert set(growth) == {"sim", "guidance", "recorder"}
    assert all(g < 0.10 for g in growth.values()), growth


def test_guidance_node_refuses_to_fly_a_mission_with_a_continuous_method() -> None:
    import rclpy

    from formation_guidance.errors import ParameterError
    from formation_guidance.guidance_node import make_node

    context = init_test_context()
    args = ["--ros-args", "-p", f"scenario:={CAMPAIGN}", "-p", "method:=lyapunov"]
    try:
        with pytest.raises(ParameterError, match="parameter method: a mission is flown as burns"):
            make_node(context=context, cli_args=args)
    finally:
        rclpy.try_shutdown(context=context)
