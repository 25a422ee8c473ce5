"""The CanX-4&5 campaign as one flight, shortened (issue 16 item 7; the full 50 orbits per
formation is benchmarks/bench_soak.py): every reconfiguration meets its tolerances, the
delivered delta-v is the planned one, peak memory stays flat after warm-up and the bag holds
every step."""

from __future__ import annotations

from pathlib import Path

import pytest

from formation_sim.mission import CANX45_CAMPAIGN, fly_campaign
from msgs_py import bag_check
from msgs_py.bag import BagWriter, bag_summary
from msgs_py.bag_tools import StateRecorder


@pytest.mark.slow
def test_shortened_campaign_meets_every_tolerance_with_flat_memory(tmp_path: Path) -> None:
    bag = tmp_path / "soak"
    with BagWriter(bag) as writer:
        rec = StateRecorder(writer, ("chief", "deputy1"))
        result = fly_campaign([(n, 1.0) for n, _ in CANX45_CAMPAIGN], 1.0, step_s=60.0, hook=rec)
    assert [p.scenario for p in result.phases] == [n for n, _ in CANX45_CAMPAIGN]
    for p in result.phases:
        assert p.met, p
        assert p.dv_used_mps == pytest.approx(p.dv_planned_mps, rel=1e-9)
    assert result.t_end_s > 6 * 5900.0  # 4 coasts of an orbit and 3 windows (one of half)
    assert result.memory_growth < 0.10
    counts = bag_summary(bag).counts
    assert all(counts[t] == result.steps + 1 for t in rec.topics), counts
    assert bag_check.check_bag(bag).ok
