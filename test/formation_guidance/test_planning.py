"""Two-impulse plans, the plan JSON, offline simulation and the CLI (planning, offline, cli)."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import yaml

from formation_guidance import cli
from formation_guidance.errors import PlanningError
from formation_guidance.frames import dcm_lvlh_eci
from formation_guidance.planning import (
    PLAN_INTEGRATOR,
    correct_two_impulse,
    plan_from_dict,
    plan_two_impulse,
)
from formation_guidance.propagator import propagate
from formation_guidance.scenario import builtin_scenarios, load_scenario
from formation_sim.offline import simulate_scenario

BUILTIN = "canx45_ato1000_ato500"
T1, T2 = 4.35, 4768.73  # Eyer & Damaren 2009 Table 4 impulse times (s)
PLAN_KEYS = {
    "scenario", "method", "deputy", "t0_s", "t_final_s", "chief0", "deputy0", "burns",
    "target_lvlh_final", "predicted", "model",
}  # fmt: skip
RESULT_KEYS = {
    "scenario",
    "method",
    "t_final_s",
    "final",
    "relative_lvlh_final",
    "dv_used_mps",
    "errors_vs_target",
}


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(BUILTIN)


@pytest.fixture(scope="module")
def plan(scenario):
    x = scenario.initial_states()
    return plan_two_impulse(scenario.guidance_spec("deputy1"), x[0], x[1], T1, T2)


@pytest.fixture(scope="module")
def corrected(plan, scenario):
    return correct_two_impulse(plan, scenario.guidance_spec("deputy1"))


def test_two_burns_with_consistent_durations_and_directions(plan, scenario):
    accel_max = scenario.deputies[0].thruster.accel_max_mps2
    assert len(plan.burns) == 2
    assert [b.t_start_s for b in plan.burns] == [T1, T2]
    chief_at = propagate(
        plan.chief0, 0.0, T2, scenario.gravity, (), PLAN_INTEGRATOR, t_eval=np.array([T1, T2])
    )
    for b, chief in zip(plan.burns, chief_at.states[:, 0], strict=True):
        dv = np.linalg.norm(b.dv_lvlh_mps)
        assert b.duration_s == pytest.approx(dv / accel_max, rel=1e-14)
        assert np.linalg.norm(b.accel_eci_mps2) == pytest.approx(accel_max, rel=1e-14)
        # The ECI thrust direction is the LVLH impulse direction at the burn start. The
        # planner takes the chief's frame from its interpolated ephemeris (two_impulse.py,
        # documented to 1e-9 rad); this propagation rounds differently, so 1e-10 rad.
        C = dcm_lvlh_eci(chief[:3], chief[3:])
        np.testing.assert_allclose(
            C @ b.accel_eci_mps2 / accel_max, np.asarray(b.dv_lvlh_mps) / dv, rtol=0, atol=1e-10
        )
        assert b.dv_mps == pytest.approx(dv, rel=1e-14)
    total = sum(np.linalg.norm(b.dv_lvlh_mps) for b in plan.burns)
    assert plan.predicted.dv_total_mps == pytest.approx(total, rel=1e-14)
    # Eyer & Damaren 2009 Table 4 reports ~0.089 m/s for this transfer.
    assert 0.08 < plan.predicted.dv_total_mps < 0.1
    # Burns end inside the manoeuvre and do not overlap.
    assert plan.burns[0].t_start_s + plan.burns[0].duration_s < plan.burns[1].t_start_s
    assert plan.burns[1].t_start_s + plan.burns[1].duration_s <= plan.t_final_s


def test_target_is_the_500m_ato(plan, scenario):
    np.testing.assert_array_equal(plan.target_lvlh_final, [0, 500, 0, 0, 0, 0])
    assert plan.t_final_s == pytest.approx(scenario.period_s)
    # Uncorrected HCW plan in the J2-J6 model: metres of miss, but not wildly off.
    assert 0.1 < plan.predicted.Ex_m < 50.0


def test_plan_json_round_trip(plan):
    d = plan.to_dict()
    assert PLAN_KEYS <= set(d)
    assert set(d["burns"][0]) == {"t_start_s", "duration_s", "accel_eci_mps2", "dv_lvlh_mps"}
    assert set(d["predicted"]) == {"dv_total_mps", "pos_err_m", "vel_err_mps", "Ex_m"}
    assert set(d["model"]) == {"mu", "re_m", "zonals", "integrator"}
    assert set(d["model"]["zonals"]) == {"J2", "J3", "J4", "J5", "J6"}
    assert set(d["chief0"]) == set(d["deputy0"]) == {"r_eci_m", "v_eci_mps"}
    text = json.dumps(d)
    back = plan_from_dict(json.loads(text))
    assert back.to_dict() == d
    np.testing.assert_array_equal(back.chief0, plan.chief0)
    np.testing.assert_array_equal(back.burns[1].accel_eci_mps2, plan.burns[1].accel_eci_mps2)
    assert back.model == plan.model


def _errors(result: dict, deputy: str = "deputy1") -> tuple[np.ndarray, np.ndarray]:
    e = result["errors_vs_target"][deputy]
    return np.array(e["pos_err_m"]), np.array(e["vel_err_mps"])


def test_resimulating_reproduces_predicted(plan, scenario):
    # Through JSON, as `formation simulate --plan` does.
    reread = plan_from_dict(json.loads(json.dumps(plan.to_dict())))
    result = simulate_scenario(scenario, [reread])
    pos, vel = _errors(result)
    # Same propagator, settings and burn splits: only the state stack ordering differs, so
    # they agree bit for bit (observed: zero difference); 1e-6 m / 1e-9 m/s is the contract.
    np.testing.assert_allclose(pos, plan.predicted.pos_err_m, rtol=0, atol=1e-6)
    np.testing.assert_allclose(vel, plan.predicted.vel_err_mps, rtol=0, atol=1e-9)
    assert result["dv_used_mps"]["deputy1"] == pytest.approx(plan.predicted.dv_total_mps)
    assert result["errors_vs_target"]["deputy1"]["Ex_m"] == pytest.approx(
        plan.predicted.Ex_m, abs=1e-6
    )


def test_correction_converges_and_meets_tolerances(corrected, plan, scenario):
    hist = corrected.extra["correction"]["Ex_history_m"]
    assert corrected.predicted.Ex_m < 1e-3
    assert corrected.extra["correction"]["propagations"] <= 8
    assert hist[-1] == corrected.predicted.Ex_m
    assert corrected.method == "stm_corrected"
    result = simulate_scenario(scenario, [corrected])
    pos, vel = _errors(result)
    m = scenario.maneuver
    assert np.all(np.abs(pos) <= m.pos_tol_m) and np.all(np.abs(vel) <= m.vel_tol_mps)
    np.testing.assert_allclose(pos, corrected.predicted.pos_err_m, rtol=0, atol=1e-6)
    assert np.linalg.norm(pos) < 1e-3
    # Removing a miss of Ex metres costs impulses of order n Ex each (HCW scaling); two of
    # them with a factor-2 margin bounds the change (observed 0.0091 m/s for Ex = 4.6 m).
    change = abs(corrected.predicted.dv_total_mps - plan.predicted.dv_total_mps)
    assert change < 4 * scenario.mean_motion * plan.predicted.Ex_m


@pytest.mark.parametrize("t1, t2", [(100.0, 100.0), (200.0, 100.0), (-1.0, 100.0)])
def test_bad_impulse_times_raise(scenario, t1, t2):
    with pytest.raises(PlanningError):
        x = scenario.initial_states()
        plan_two_impulse(scenario.guidance_spec("deputy1"), x[0], x[1], t1, t2)


def test_cli_plan_and_simulate(tmp_path, capsys):
    plan_path = tmp_path / "plan.json"
    result_path = tmp_path / "result.json"
    assert cli.main(["plan", BUILTIN, "-o", str(plan_path)]) == 0
    plan = json.loads(plan_path.read_text())
    assert PLAN_KEYS <= set(plan)
    assert plan["scenario"] == BUILTIN and plan["deputy"] == "deputy1"
    assert len(plan["burns"]) == 2
    assert plan["predicted"]["Ex_m"] < 1e-3  # the built-in asks for stm_corrected
    assert "constraints met" in capsys.readouterr().err
    assert cli.main(["simulate", BUILTIN, "--plan", str(plan_path), "-o", str(result_path)]) == 0
    result = json.loads(result_path.read_text())
    assert set(result) == RESULT_KEYS
    assert set(result["final"]) == {"chief", "deputy1"}
    assert set(result["final"]["chief"]) == {"r_eci_m", "v_eci_mps"}
    assert set(result["relative_lvlh_final"]["deputy1"]) == {"r_m", "v_mps"}
    assert set(result["errors_vs_target"]["deputy1"]) == {"pos_err_m", "vel_err_mps", "Ex_m"}
    np.testing.assert_allclose(
        result["errors_vs_target"]["deputy1"]["pos_err_m"],
        plan["predicted"]["pos_err_m"],
        rtol=0,
        atol=1e-6,
    )
    np.testing.assert_allclose(
        result["relative_lvlh_final"]["deputy1"]["r_m"], [0, 500, 0], rtol=0, atol=1e-3
    )
    assert result["dv_used_mps"]["deputy1"] == pytest.approx(plan["predicted"]["dv_total_mps"])


def test_cli_plan_with_method_to_stdout(capsys, tmp_path):
    # Fixed impulse times (maneuver.t1_s, t2_s) skip the optimisation: cheap.
    data = yaml.safe_load(builtin_scenarios()[BUILTIN].read_text())
    data["maneuver"].update(t1_s=T1, t2_s=T2)
    path = tmp_path / "fixed.yaml"
    path.write_text(yaml.safe_dump(data))
    assert cli.main(["plan", str(path), "--method", "stm"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "stm"
    assert out["extra"]["t1_s"] == T1 and out["extra"]["t2_s"] == T2
    assert out["predicted"]["Ex_m"] > 0.1  # uncorrected


def test_cli_bad_scenario_exits_2_naming_the_key(tmp_path, capsys):
    data = yaml.safe_load(builtin_scenarios()[BUILTIN].read_text())
    bad = copy.deepcopy(data)
    bad["chief"]["e"] = 1.5
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(bad))
    out = tmp_path / "never.json"
    for command in (["plan", str(path), "-o", str(out)], ["simulate", str(path), "-o", str(out)]):
        assert cli.main(command) == 2
        err = capsys.readouterr().err
        assert "chief.e" in err
    assert not out.exists()
    bad = copy.deepcopy(data)
    bad["deputies"][0]["thruster"]["accel_max_mps2"] = -1
    path.write_text(yaml.safe_dump(bad))
    assert cli.main(["plan", str(path)]) == 2
    assert "deputies[0].thruster.accel_max_mps2" in capsys.readouterr().err


def test_every_impulsive_registered_method_has_a_planner():
    from formation_guidance import methods
    from formation_guidance.planning import PLANNERS

    assert set(PLANNERS) == set(methods.names("impulsive"))


def test_an_unplanned_method_is_refused_naming_the_known_ones(scenario):
    from formation_guidance.planning import plan_maneuver

    x = scenario.initial_states()
    with pytest.raises(PlanningError, match=r"no planner .*stm"):
        plan_maneuver(scenario.guidance_spec("deputy1", "lyapunov"), x[0], x[1])
