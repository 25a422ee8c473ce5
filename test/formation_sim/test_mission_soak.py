"""The CanX-4&5 campaign (``canx45_campaign``) as one flight in one process, coasts shortened
to one orbit (issue 16 item 7; the full 50 orbits per formation is benchmarks/bench_soak.py,
over DDS benchmarks/bench_soak_dds.py): every reconfiguration meets its tolerances on the
scenario's timeline, the delivered delta-v is the planned one, peak memory stays flat after
warm-up and the bag holds every step."""

from __future__ import annotations

from pathlib import Path

import pytest

from formation_guidance.mission import with_coasts
from formation_guidance.scenario import load_scenario
from formation_sim.mission import CAMPAIGN, fly_mission
from msgs_py import bag_check
from msgs_py.bag import BagWriter, bag_summary
from msgs_py.bag_tools import StateRecorder


@pytest.mark.slow
def test_shortened_campaign_meets_every_tolerance_with_flat_memory(tmp_path: Path) -> None:
    full = load_scenario(CAMPAIGN)
    sc = load_scenario(with_coasts(full, 1.0))
    bag = tmp_path / "soak"
    with BagWriter(bag) as writer:
        rec = StateRecorder(writer, ("chief", "deputy1"))
        result = fly_mission(sc, step_s=60.0, hook=rec)
    names = [p.name for p in full.mission.phases]
    assert [p.outcome.name for p in result.phases] == names
    for p, planned in zip(result.phases, sc.mission.phases, strict=True):
        assert p.met, p
        # Planned from the states coasted to the phase's start (a step of 60 s lands on none).
        assert p.outcome.t0_s == pytest.approx(planned.t_start_s, abs=1e-6)
        assert p.outcome.t_final_s == pytest.approx(planned.t_final_s, abs=1e-6)
        assert p.dv_used_mps == pytest.approx(p.outcome.dv_planned_mps, rel=1e-9)
    assert result.t_end_s == pytest.approx(sc.t_final_s)
    assert result.memory_growth < 0.10
    counts = bag_summary(bag).counts
    assert all(counts[t] == result.steps + 1 for t in rec.topics), counts
    assert bag_check.check_bag(bag).ok
