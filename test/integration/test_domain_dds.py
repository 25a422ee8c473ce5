"""The demo refuses to start a flight on a ROS domain that already has a sim (issue 16 item
3): two flights on one domain would share /clock and every topic and both fail."""

from __future__ import annotations

from pathlib import Path

import pytest
from common import run_demo, start_test_node, stop_process, wait_for

from msgs_py.graph import clock_publishers

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]


def test_demo_refuses_a_domain_with_a_sim(tmp_path: Path, monkeypatch) -> None:
    from common import TEST_DOMAIN_ID

    monkeypatch.setenv("ROS_DOMAIN_ID", str(TEST_DOMAIN_ID))
    assert clock_publishers(1.0) == 0
    sim = start_test_node(
        "sim",
        "formation_sim.sim_node",
        {"min_subscribers": 99, "hold_timeout_s": 120.0},  # holds, publishing /clock
        log_dir=tmp_path,
    )
    try:
        wait_for(lambda: clock_publishers(3.0) == 1, 30, message=lambda: sim.log_tail())
        p = run_demo(REPO / "bags" / "canx45_stm.scenario.yaml", tmp_path / "bag", tmp_path)
        assert p.returncode == 2, p.stdout + p.stderr
        assert "already has 1 publisher(s) of /clock" in p.stderr
        assert not (tmp_path / "bag").exists()  # nothing was started
    finally:
        stop_process(sim)
