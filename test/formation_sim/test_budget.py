"""The simulator never delivers more than accel_max_mps2 nor more than the delta-v budget,
whatever is commanded or scheduled (issue 16 item 2), and says so in its ledger; an infinite
component saturates along its sign, not to NaN."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from formation_guidance.errors import FormationError
from formation_guidance.propagator import Burn
from formation_guidance.scenario import load_scenario
from formation_sim.simulator import SimSettings, Simulator

A_MAX = 0.0008475


def _scenario(budget: float | None):
    data = copy.deepcopy(load_scenario("canx45_ato1000_ato500").source)
    data["deputies"][0]["thruster"] = {"accel_max_mps2": A_MAX}
    if budget is not None:
        data["deputies"][0]["thruster"]["dv_budget_mps"] = budget
    return load_scenario(data)


def test_schedule_beyond_the_budget_is_cut_where_the_budget_is_spent() -> None:
    sim = Simulator(_scenario(0.05))
    # 2 x 100 s at the limit: 0.1695 m/s asked, 0.05 m/s allowed
    sim.set_schedule(
        "deputy1", [Burn(1, 5.0, 100.0, (A_MAX, 0, 0)), Burn(1, 200, 100, (0, A_MAX, 0))]
    )
    for _ in range(40):
        sim.step()
    led = sim.ledgers["deputy1"]
    assert led.dv_used_mps == pytest.approx(0.05, rel=1e-12)
    assert led.budget_clipped >= 1


def test_commands_beyond_the_budget_deliver_nothing_more() -> None:
    sim = Simulator(_scenario(0.02), SimSettings(cmd_timeout_s=1e6))
    sim.set_command("deputy1", 0.0, np.array([1e308, 0, 0]), "eci")
    for _ in range(10):
        sim.step()
    led = sim.ledgers["deputy1"]
    assert led.saturated == 1 and led.dv_used_mps == pytest.approx(0.02, rel=1e-12)
    assert led.budget_clipped >= 1


def test_settings_budget_overrides_the_scenario_and_none_is_unlimited() -> None:
    assert Simulator(_scenario(None)).dv_budget(1) == math.inf
    assert Simulator(_scenario(1.0), SimSettings(dv_budget_mps=0.5)).dv_budget(1) == 0.5
    sim = Simulator(_scenario(None), SimSettings(cmd_timeout_s=1e6))
    sim.set_command("deputy1", 0.0, np.array([A_MAX, 0, 0]), "eci")
    for _ in range(10):
        sim.step()
    assert sim.ledgers["deputy1"].dv_used_mps == pytest.approx(100 * A_MAX, rel=1e-12)
    assert sim.ledgers["deputy1"].budget_clipped == 0


def test_infinite_components_saturate_along_their_sign_nan_is_refused() -> None:
    sim = Simulator(_scenario(None))
    sim.set_command("deputy1", 0.0, np.array([math.inf, -math.inf, 1.0]), "eci")
    a = sim.commands[1].accel_eci_mps2
    assert np.all(np.isfinite(a)) and np.linalg.norm(a) == pytest.approx(A_MAX, rel=1e-12)
    assert a[0] > 0 > a[1] and a[2] == 0.0
    with pytest.raises(FormationError, match="NaN"):
        sim.set_command("deputy1", 0.0, np.array([math.nan, 0, 0]), "eci")
