"""Several deputies in one scenario: each planned, flown together for the closest approach of
every pair (formation_guidance.separation), re-timed or refused inside maneuver.keep_out_m."""

from __future__ import annotations

import copy
import json

import numpy as np
import prefetch
import pytest
import yaml

from formation_guidance import cli
from formation_guidance.offline import keep_out_m, plan_scenario, plans_json
from formation_guidance.planning import PLAN_INTEGRATOR, plan_from_dict
from formation_guidance.propagator import propagate
from formation_guidance.scenario import builtin_scenarios, load_scenario
from formation_guidance.separation import min_separations
from formation_sim.offline import simulate_scenario

ISSUE_CASE = "two_deputies_pco200_pco400"
# The issue's case at 3e-3 m/s^2 instead of 1e-3: today's planner plans it.
FEASIBLE = yaml.safe_load(builtin_scenarios()[ISSUE_CASE].read_text())
for _d in FEASIBLE["deputies"]:
    _d["thruster"]["accel_max_mps2"] = 3e-3


def _with_keep_out(keep_out: float) -> dict:
    data = copy.deepcopy(FEASIBLE)
    data["maneuver"]["keep_out_m"] = keep_out
    return data


# Planned once for the tests below, started early on a spare core (prefetch.py).
_FEASIBLE_SC = load_scenario(FEASIBLE)
_ISSUE_SC = load_scenario(ISSUE_CASE)
PREFETCH = {
    "feasible": [(plan_scenario, (_FEASIBLE_SC,))],
    "issue_plans": [(plan_scenario, (_ISSUE_SC,))],
}


@pytest.fixture(scope="module")
def issue_plans(request):
    (plans,) = prefetch.results(request)
    return plans


@pytest.fixture(scope="module")
def feasible(request):
    (plans,) = prefetch.results(request)
    return _FEASIBLE_SC, plans


def test_the_issue_two_deputy_case_plans_within_tolerances(issue_plans) -> None:
    """Two deputies 200 m -> 400 m PCO in one orbit at 1e-3 m/s^2 (issue 10); re-flown."""
    sc, plans = _ISSUE_SC, issue_plans
    result = simulate_scenario(sc, plans)
    for name, err in result["errors_vs_target"].items():
        assert max(map(abs, err["pos_err_m"])) <= sc.maneuver.pos_tol_m, name
        assert max(map(abs, err["vel_err_mps"])) <= sc.maneuver.vel_tol_mps, name
    assert [p.deputy for p in plans] == ["deputy1", "deputy2"]
    for p in plans:
        assert p.predicted.meets(sc.maneuver.pos_tol_m, sc.maneuver.vel_tol_mps)
        assert p.extra["separation"]["pairs"][0]["distance_m"] >= keep_out_m(sc)


def test_keep_out_defaults_to_10_m() -> None:
    assert keep_out_m(load_scenario(ISSUE_CASE)) == 10.0
    assert keep_out_m(load_scenario(_with_keep_out(25.0))) == 25.0


def test_every_pair_is_reported_in_each_plan(feasible) -> None:
    sc, plans = feasible
    assert len(plans) == 2
    for p in plans:
        assert p.predicted.meets(sc.maneuver.pos_tol_m, sc.maneuver.vel_tol_mps)
        sep = p.extra["separation"]
        assert sep["keep_out_m"] == 10.0
        pairs = {(a["a"], a["b"]) for a in sep["pairs"]}
        assert pairs == {("chief", "deputy1"), ("chief", "deputy2"), ("deputy1", "deputy2")}
        distances = [a["distance_m"] for a in sep["pairs"]]
        assert distances == sorted(distances) and distances[0] >= 10.0


def test_closest_approach_matches_dense_sampling(feasible) -> None:
    """Truth: the same flight sampled every second, the minimum of each pair's distance; the
    10 s grid refined on its Hermite interpolant must match it."""
    sc, plans = feasible
    burns = [b for p in plans for b in p.burns_on(sc.deputy_index(p.deputy))]
    t_f = sc.t_final_s
    t = np.linspace(0.0, t_f, int(t_f) + 1)
    traj = propagate(sc.initial_states(), 0.0, t_f, sc.gravity, burns, PLAN_INTEGRATOR, t_eval=t)
    got = min_separations(
        sc.spacecraft_names, sc.initial_states(), 0.0, t_f, sc.gravity, burns, PLAN_INTEGRATOR
    )
    names = sc.spacecraft_names
    for a in got:
        i, j = names.index(a.a), names.index(a.b)
        d = np.linalg.norm(traj.states[:, j, :3] - traj.states[:, i, :3], axis=1)
        k = int(np.argmin(d))
        assert a.distance_m == pytest.approx(d[k], abs=1e-3)  # <= the 1 s samples' minimum
        assert a.distance_m <= d[k] + 1e-6
        assert abs(a.t_s - t[k]) <= 1.0


def test_a_pair_inside_the_keep_out_is_re_timed_clear(feasible) -> None:
    _, plans = feasible
    closest = plans[0].extra["separation"]["pairs"][0]["distance_m"]
    keep_out = closest + 0.5  # the default plans violate it by half a metre
    sc = load_scenario(_with_keep_out(keep_out))
    retimed = plan_scenario(sc)
    moved = [p for p in retimed if "retimed" in p.extra]
    assert len(moved) == 1
    assert moved[0].extra["retimed"]["because"]["distance_m"] == pytest.approx(closest)
    for p in retimed:
        assert p.predicted.meets(sc.maneuver.pos_tol_m, sc.maneuver.vel_tol_mps)
        assert p.extra["separation"]["pairs"][0]["distance_m"] >= keep_out


def test_several_plans_round_trip_and_fly_as_predicted(feasible, tmp_path) -> None:
    sc, plans = feasible
    data = json.loads(json.dumps(plans_json(plans)))
    assert [d["deputy"] for d in data["plans"]] == ["deputy1", "deputy2"]
    reread = [plan_from_dict(d) for d in data["plans"]]
    result = simulate_scenario(sc, reread)
    for p in plans:
        err = result["errors_vs_target"][p.deputy]
        assert err["Ex_m"] == pytest.approx(p.predicted.Ex_m, abs=1e-4)
        assert result["dv_used_mps"][p.deputy] == pytest.approx(p.predicted.dv_total_mps)


def test_cli_plan_prints_the_closest_approaches(tmp_path, capsys) -> None:
    path = tmp_path / "two.yaml"
    path.write_text(yaml.safe_dump(FEASIBLE))
    assert cli.main(["plan", str(path), "-o", str(tmp_path / "plan.json")]) == 0
    assert "closest approaches (keep-out 10 m): chief-deputy" in capsys.readouterr().err
    assert len(json.loads((tmp_path / "plan.json").read_text())["plans"]) == 2


@pytest.mark.slow
def test_a_pair_no_re_timing_clears_is_refused_with_pair_time_and_distance(
    tmp_path, capsys
) -> None:
    path = tmp_path / "two.yaml"
    path.write_text(yaml.safe_dump(_with_keep_out(1000.0)))  # wider than the formation
    assert cli.main(["plan", str(path), "-o", str(tmp_path / "plan.json")]) == 2
    msg = capsys.readouterr().err
    assert "chief and deputy" in msg and " m of each other at t = " in msg
    assert "maneuver.keep_out_m = 1000 m" in msg and "re-timing" in msg
    assert not (tmp_path / "plan.json").exists()
