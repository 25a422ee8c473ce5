"""formation_sim/mission.py: a mission flown in one process, the sim core and the mission
executive alternating as in lockstep, every step recorded (issue 16 item 7). The stand-in
planner (no burns) keeps it fast; the real planner flies the campaign over DDS in
test/integration/test_mission_dds.py, the full 50 orbits per formation in
benchmarks/bench_soak.py and benchmarks/bench_soak_dds.py."""

from __future__ import annotations

from pathlib import Path

import pytest
from mission_helpers import coast_planner

from formation_guidance.mission import with_coasts
from formation_guidance.scenario import load_scenario
from formation_sim.mission import CAMPAIGN, fly_mission
from msgs_py import bag_check
from msgs_py.bag import BagWriter, bag_summary
from msgs_py.bag_tools import StateRecorder


def test_mission_in_one_process_flies_every_phase_on_its_timeline(tmp_path: Path) -> None:
    sc = load_scenario(with_coasts(load_scenario(CAMPAIGN), 0.25))
    bag = tmp_path / "soak"
    with BagWriter(bag) as writer:
        rec = StateRecorder(writer, ("chief", "deputy1"))
        result = fly_mission(sc, 120.0, rec, coast_planner({"canx45_pco50_pco100": 3.0}))
    assert [p.outcome.name for p in result.phases] == [p.name for p in sc.mission.phases]
    for p, planned in zip(result.phases, sc.mission.phases, strict=True):
        assert p.outcome.t0_s == pytest.approx(planned.t_start_s, abs=1e-9)
        assert p.outcome.t_final_s == pytest.approx(planned.t_final_s, abs=1e-9)
        assert p.dv_used_mps == 0.0 and p.rss_kib > 0
    assert [p.met for p in result.phases] == [True, True, False]  # 3 m off: beyond 2.5 m
    assert not result.all_met and result.n_phases == 3
    assert result.t_end_s == pytest.approx(sc.t_final_s)
    assert result.steps == -(-sc.t_final_s // 120.0)  # the last step shortened to the end
    counts = bag_summary(bag).counts
    assert all(counts[t] == result.steps + 1 for t in rec.topics), counts
    assert bag_check.check_bag(bag).ok
