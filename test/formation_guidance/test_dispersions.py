"""Execution dispersions (formation_guidance/dispersions.py) and the planners' ``robust``
option: dispersed burns keep what they should, robust times beat the optimum's p95."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from formation_guidance.dispersions import dispersed_burns, sample_normals
from formation_guidance.errors import PlanningError, ScenarioError
from formation_guidance.planning import plan_maneuver
from formation_guidance.propagator import Burn
from formation_guidance.scenario import load_scenario

BURN = Burn(1, 100.0, 50.0, (3e-4, -4e-4, 5e-4), (0.01, 0.02, 0.0))


def test_dispersed_burns_shift_scale_and_rotate_as_drawn() -> None:
    z = np.array([[1.5, -2.0, 0.3, -0.4]])
    (same,) = dispersed_burns([BURN], z, {}, index=3)
    assert same == BURN.on(3)
    disp = {"burn_start_s": 2.0, "thrust_magnitude_frac": 0.01, "pointing_deg": 0.1}
    (b,) = dispersed_burns([BURN], z, disp)
    a0, a1 = np.array(BURN.accel_eci_mps2), np.array(b.accel_eci_mps2)
    assert b.t_start_s == pytest.approx(103.0) and b.duration_s == BURN.duration_s
    assert np.linalg.norm(a1) == pytest.approx(np.linalg.norm(a0) * (1 - 0.02), rel=1e-12)
    angle = math.degrees(math.acos(a0 @ a1 / np.linalg.norm(a0) / np.linalg.norm(a1)))
    assert angle == pytest.approx(0.1 * math.hypot(0.3, -0.4), rel=1e-6)
    assert sample_normals(3, 5, 2).shape == (22,)


@pytest.fixture(scope="module")
def robust_scenario():
    sc = load_scenario("canx45_ato1000_ato500")
    data = copy.deepcopy(sc.source)
    data["maneuver"] = {
        "method": "stm", "periods": 1, "pos_tol_m": 2.5, "vel_tol_mps": 0.1,
        "robust": {"burn_start_s": 2.0, "thrust_magnitude_frac": 0.01, "pointing_deg": 0.1,
                   "samples": 40, "candidates": 6},
    }  # fmt: skip
    return data


def test_robust_option_picks_times_with_the_least_p95(robust_scenario) -> None:
    sc = load_scenario(robust_scenario)
    x = sc.initial_states()
    plan = plan_maneuver(sc.guidance_spec(), x[0], x[1])
    rob = plan.extra["robust"]
    assert rob["candidates"] >= 2 and rob["samples"] == 40
    assert rob["robust"]["Ex_p95_m"] <= rob["nominal"]["Ex_p95_m"]
    assert (plan.extra["t1_s"], plan.extra["t2_s"]) == (
        rob["robust"]["t1_s"],
        rob["robust"]["t2_s"],
    )
    # The plan flies Eq. 14 at the chosen times: its nominal Ex is the candidate's.
    assert plan.predicted.Ex_m == pytest.approx(rob["robust"]["Ex_nominal_m"], abs=1e-3)


def test_robust_option_refusals(robust_scenario) -> None:
    data = copy.deepcopy(robust_scenario)
    data["maneuver"]["robust"]["jitter"] = 1.0
    with pytest.raises(ScenarioError, match=r"maneuver\.robust\.jitter: unknown key"):
        load_scenario(data)
    for change in ({"t1_s": 10.0, "t2_s": 4000.0}, {"method": "stm_corrected"}):
        data = copy.deepcopy(robust_scenario)
        data["maneuver"] |= change
        sc = load_scenario(data)
        x = sc.initial_states()
        with pytest.raises(PlanningError, match=r"maneuver\.robust"):
            plan_maneuver(sc.guidance_spec(), x[0], x[1])
