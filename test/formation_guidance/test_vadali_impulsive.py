"""Vadali 1999 multi-impulse establishment (vadali_impulsive.py): the rate-matched
differences, constraints met by returned solutions and plans, Table 1, plan round trip."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from formation_guidance.elements import OrbitalElements
from formation_guidance.vadali_impulsive import (
    MultiImpulseProblem,
    solve_multi_impulse,
    table1_problem,
)


def test_table1_targets_the_papers_rate_matched_da_and_de():
    # Vadali 1999, Fuel-Optimal Multi-Impulse Control example: da = -0.00193 km, de = .0005767.
    p = table1_problem()
    assert p.target[0] == pytest.approx(-1.93, rel=0.01)
    assert p.target[1] == pytest.approx(0.0005767, rel=0.01)
    assert p.target[2] == pytest.approx(math.radians(0.006))


def _inclination_problem(n_impulses: int = 2) -> MultiImpulseProblem:
    chief = OrbitalElements(7000e3, 0.02, math.radians(50), 0.0, math.radians(30), 0.0)
    deputy = OrbitalElements(7000e3, 0.02, math.radians(50.02), 0.0, math.radians(30), 0.0)
    T = 2 * math.pi * math.sqrt(chief.a_m**3 / 3.986004418e14)
    # The target keeps the inclination difference's drift out: zero differences, J2 off.
    return MultiImpulseProblem(chief, deputy, np.zeros(6), T, j2=0.0, n_impulses=n_impulses)


def test_returned_solution_meets_the_terminal_constraints_and_window():
    p = _inclination_problem()
    sol = solve_multi_impulse(p, starts=2)
    assert sol.residual_km < 1e-6
    assert np.all(p.spacing(sol.x) >= -1e-9)
    assert 0.0 <= sol.times_s.min() and sol.tf_s <= p.window_s + 1e-6
    # A pure plane change: normal impulses at the nodes, |dv| >= |di| H / r_max (cos <= 1),
    # and no worse than one impulse at the better node (theta = pi here: r larger there).
    mu, c = p.mu, p.chief0
    pp = c.a_m * (1 - c.e**2)
    h = math.sqrt(mu * pp)
    di = math.radians(0.02)
    lower = di * h / (c.a_m * (1 + c.e))
    f_node = math.pi - c.argp_rad  # theta = pi
    one_impulse = di * h / (pp / (1 + c.e * math.cos(f_node)))
    assert lower <= sol.dv_total_mps <= one_impulse * 1.001
    assert np.all(np.abs(sol.dv_rtn_mps[:, 2]) >= np.abs(sol.dv_rtn_mps[:, :2]).max(axis=1))


@pytest.mark.slow
def test_table1_total_within_5_percent_with_two_normal_impulses_near_theta_pi():
    # Three of the six impulses and one start keep the test short; the report solves six
    # from several starts (reports/vadali_report.py).
    p = table1_problem(n_impulses=3)
    sol = solve_multi_impulse(p, starts=1)
    assert sol.residual_km < 1e-6
    assert sol.dv_total_mps == pytest.approx(6.204, rel=0.05)
    big = np.linalg.norm(sol.dv_rtn_mps, axis=1) > 0.5
    # The dominant impulses are normal and placed near theta = argp + f = pi.
    assert np.all(
        np.abs(sol.dv_rtn_mps[big, 2]) > 0.95 * np.linalg.norm(sol.dv_rtn_mps[big], axis=1)
    )
    n = math.sqrt(p.mu / p.chief0.a_m**3)
    from formation_guidance.kepler import true_from_mean

    M = p.chief0.M_rad + n * sol.times_s[big]
    theta = p.chief0.argp_rad + np.asarray(true_from_mean(M, p.chief0.e))
    assert np.all(np.abs(np.cos(theta) + 1) < 0.05)


SMALL = {
    "name": "vadali_small",
    "chief": {"a_m": 7000e3, "e": 0.02, "i_deg": 50, "raan_deg": 0, "argp_deg": 30, "M_deg": 0},
    "deputies": [
        {
            "name": "deputy1",
            "initial": {"type": "elements_delta", "di_deg": 0.03},
            "target": {"type": "elements_delta", "di_deg": 0.01, "dM_deg": 0.01},
            "thruster": {"accel_max_mps2": 0.05},
        }
    ],
    "maneuver": {
        "method": "vadali_multi_impulse",
        "periods": 1,
        "impulses": 2,
        "starts": 1,
        "pos_tol_m": 20.0,
        "vel_tol_mps": 0.05,
    },
    "gravity": {"zonals": [2]},
}


@pytest.fixture(scope="module")
def small_plan():
    from formation_guidance.offline import plan_scenario
    from formation_guidance.scenario import load_scenario

    sc = load_scenario(SMALL)
    return sc, plan_scenario(sc)[0]


def test_plan_burns_are_valid_and_meet_the_mean_constraints(small_plan):
    sc, plan = small_plan
    assert plan.method == "vadali_multi_impulse"
    v = plan.extra["vadali"]
    assert v["mean_residual_km"] < 1e-6
    assert plan.t0_s <= plan.burns[0].t_start_s
    assert all(b0.t_end_s <= b1.t_start_s for b0, b1 in itertools.pairwise(plan.burns))
    assert plan.burns[-1].t_end_s <= plan.t_final_s <= sc.t_final_s + 1e-6
    # The nonlinear correction moves the mean-model impulses a little, and helps.
    dv = sum(np.linalg.norm(d) for d in v["dv_rtn_mps"])
    assert plan.predicted.dv_total_mps == pytest.approx(dv, rel=0.01)
    hist = v["correction_Ex_m"]
    assert hist[-1] < hist[0] and plan.predicted.Ex_m == pytest.approx(hist[-1])
    assert sc.guidance_spec("deputy1").meets(plan.predicted.err)
    for b in plan.burns:  # each burn flies its impulse: |a| T_on = |dv|, a at the thruster's
        assert np.linalg.norm(b.accel_eci_mps2) == pytest.approx(0.05)
        assert b.dv_mps == pytest.approx(np.linalg.norm(b.dv_lvlh_mps), rel=1e-9)


def test_plan_json_round_trip_and_resimulation(small_plan, tmp_path):
    import json

    from formation_guidance.planning import plan_from_dict
    from formation_sim.offline import simulate_scenario

    sc, plan = small_plan
    path = tmp_path / "plan.json"
    plan.write(path)
    back = plan_from_dict(json.loads(path.read_text()))
    assert back.burns == plan.burns and back.method == plan.method
    res = simulate_scenario(sc, [back])
    err = res["errors_vs_target"]["deputy1"]
    # Re-flown, the result is the plan's prediction; the mean-element model's own error
    # against the desired state stays within 1% of the ~1.2 km relative orbit (a di).
    assert np.allclose(err["pos_err_m"], plan.predicted.pos_err_m, atol=1e-3)
    size = 7000e3 * np.radians(0.01)
    assert err["Ex_m"] < 0.01 * size
