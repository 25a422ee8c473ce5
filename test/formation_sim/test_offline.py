"""``formation simulate`` for every method kind (formation_sim.offline.simulate_scenario): the
result JSON's final ECI states re-checked with another integrator, its LVLH finals, dv and
errors; impulsive through the propagator, continuous closed loop, none a coast."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from formation_guidance import cli, methods
from formation_guidance.frames import relative_state
from formation_guidance.propagator import IntegratorSettings, propagate
from formation_guidance.scenario import load_scenario
from formation_sim.closed_loop import fly_continuous
from formation_sim.offline import simulate_scenario

# scipy's DOP853 segment by segment: another integrator than the PLAN_INTEGRATOR flown.
OTHER = IntegratorSettings(method="scipy_dop853", rtol=1e-12, atol=1e-6)
CHIEF = {"a_m": 7100000, "e": 0.005, "i_deg": 70, "raan_deg": 0, "argp_deg": 0, "M_deg": 0}
CONTINUOUS = {
    "name": "short_pco_elements",
    "chief": CHIEF,
    "deputies": [
        {
            "name": "deputy1",
            "initial": {"type": "pco_elements", "radius_m": 1000, "phase_deg": 0},
            "target": {"type": "pco_elements", "radius_m": 1100, "phase_deg": 0},
            "thruster": {"accel_max_mps2": 0.01},
        },
        {
            "name": "deputy2",
            "initial": {"type": "pco_elements", "radius_m": 1000, "phase_deg": 180},
            "target": {"type": "pco_elements", "radius_m": 1100, "phase_deg": 180},
            "thruster": {"accel_max_mps2": 0.01},
        },
    ],
    "maneuver": {"method": "lyapunov", "duration_s": 300, "control_period_s": 10},
    "gravity": {"zonals": [2, 3, 4, 5, 6]},
}
IMPULSIVE = {
    "name": "short_ato1000_ato900",
    "chief": {"perigee_alt_m": 550000, "e": 0.025, "i_deg": 97.6, "raan_deg": 99.56},
    "deputies": [
        {
            "name": "deputy1",
            "initial": {"type": "ato", "separation_m": 1000},
            "target": {"type": "ato", "separation_m": 900},
        },
        {
            "name": "behind",
            "initial": {"type": "ato", "separation_m": -700},
            "target": {"type": "ato", "separation_m": -800},
        },
    ],
    "maneuver": {"method": "stm_corrected", "duration_s": 1500, "t1_s": 10.0, "t2_s": 1100.0},
}


def _state(d: dict) -> np.ndarray:
    return np.concatenate([d["r_eci_m"], d["v_eci_mps"]])


def _coast_finals(sc, t_f: float) -> np.ndarray:
    return propagate(sc.initial_states(), 0.0, t_f, sc.gravity, (), OTHER).final


def _check_contract(result: dict, sc) -> None:
    assert set(result) == {
        "scenario", "method", "t_final_s", "final", "relative_lvlh_final", "dv_used_mps",
        "errors_vs_target",
    }  # fmt: skip
    assert list(result["final"]) == sc.spacecraft_names
    assert list(result["relative_lvlh_final"]) == [d.name for d in sc.deputies]
    final = {n: _state(s) for n, s in result["final"].items()}
    for d in sc.deputies:
        rel = relative_state(final[sc.chief_name], final[d.name], sc.gravity)
        got = result["relative_lvlh_final"][d.name]
        np.testing.assert_allclose(np.r_[got["r_m"], got["v_mps"]], rel, atol=1e-9)


def test_every_registered_method_kind_is_tested() -> None:
    kinds = {methods.METHODS[n].kind for n in methods.names()}
    assert kinds == {"impulsive", "continuous", "coast", "formation"}  # the tests below


def test_impulsive_plan_flown_by_the_propagator_checks_with_another_integrator() -> None:
    sc = load_scenario(IMPULSIVE)
    result = simulate_scenario(sc)
    _check_contract(result, sc)
    assert result["method"] == "stm_corrected" and result["t_final_s"] == 1500.0
    # Anyone can re-fly the plans: the scenario's initial states, the plans' burns, scipy.
    from formation_guidance.offline import plan_scenario

    burns = []
    for plan in plan_scenario(sc):
        err = result["errors_vs_target"][plan.deputy]
        assert err["Ex_m"] == pytest.approx(plan.predicted.Ex_m, abs=1e-6)
        assert err["Ex_m"] < sc.maneuver.pos_tol_m
        assert result["dv_used_mps"][plan.deputy] == pytest.approx(plan.predicted.dv_total_mps)
        burns += plan.burns_on(sc.deputy_index(plan.deputy))
    ref = propagate(sc.initial_states(), 0.0, 1500.0, sc.gravity, burns, OTHER).final
    for k, n in enumerate(sc.spacecraft_names):
        np.testing.assert_allclose(_state(result["final"][n])[:3], ref[k, :3], atol=1e-3)


def test_formation_plans_flown_by_the_propagator_check_with_another_integrator() -> None:
    # collocation (issue 13): all deputies in one solve; Case I with 7 nodes.
    data = copy.deepcopy(load_scenario("lim_bang_case1_triangle").source)
    data["maneuver"]["collocation_nodes"] = 7
    sc = load_scenario(data)
    result = simulate_scenario(sc)
    _check_contract(result, sc)
    assert result["method"] == "collocation"
    from formation_guidance.offline import plan_scenario

    burns = []
    for plan in plan_scenario(sc):
        err = result["errors_vs_target"][plan.deputy]
        assert err["Ex_m"] == pytest.approx(plan.predicted.Ex_m, abs=1e-6)
        assert result["dv_used_mps"][plan.deputy] == pytest.approx(plan.predicted.dv_total_mps)
        burns += plan.burns_on(sc.deputy_index(plan.deputy))
    t_f = result["t_final_s"]
    ref = propagate(sc.initial_states(), 0.0, t_f, sc.gravity, burns, OTHER).final
    for k, n in enumerate(sc.spacecraft_names):
        np.testing.assert_allclose(_state(result["final"][n])[:3], ref[k, :3], atol=1e-3)


# low_thrust first solves a shooting problem per deputy (about 90 s for this case here), so
# its offline flight is left to test_low_thrust.py's executive test and the demo.
FEEDBACK_LAWS = [m for m in methods.names("continuous") if m != "low_thrust"]


@pytest.mark.parametrize("method", FEEDBACK_LAWS)
def test_continuous_methods_fly_closed_loop_for_every_deputy(method: str) -> None:
    sc = load_scenario(CONTINUOUS)
    result = simulate_scenario(sc, method=method)
    _check_contract(result, sc)
    assert result["method"] == method and result["t_final_s"] == pytest.approx(300.0)
    # The chief flies no thrust: its final state is a coast, by another integrator too.
    chief = _coast_finals(sc, 300.0)[0]
    np.testing.assert_allclose(_state(result["final"]["chief"])[:3], chief[:3], atol=1e-3)
    for dep in ("deputy1", "deputy2"):
        run = fly_continuous(sc, dep, method=method)
        k = sc.deputy_index(dep)
        np.testing.assert_array_equal(_state(result["final"][dep]), run.states_eci[-1][k])
        assert result["dv_used_mps"][dep] == pytest.approx(run.dv_used_mps) and run.dv_used_mps > 0
        err = result["errors_vs_target"][dep]
        want = run.rel_deputy_lvlh[-1] - run.rel_desired_lvlh[-1]
        np.testing.assert_allclose(np.r_[err["pos_err_m"], err["vel_err_mps"]], want)


def test_none_coasts_every_spacecraft() -> None:
    data = copy.deepcopy(IMPULSIVE)
    data["maneuver"] = {"method": "none", "duration_s": 1500}
    sc = load_scenario(data)
    result = simulate_scenario(sc)
    _check_contract(result, sc)
    assert result["method"] == "none"
    ref = _coast_finals(sc, 1500.0)
    for k, n in enumerate(sc.spacecraft_names):
        np.testing.assert_allclose(_state(result["final"][n])[:3], ref[k, :3], atol=1e-3)
    assert set(result["dv_used_mps"].values()) == {0.0}
    # The target is still judged: a coast from 1000 m does not reach 900 m.
    assert result["errors_vs_target"]["deputy1"]["Ex_m"] > 50


def test_cli_simulate_flies_a_continuous_method(tmp_path, capsys) -> None:
    import yaml

    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(CONTINUOUS))
    out = tmp_path / "result.json"
    assert cli.main(["simulate", str(path), "-o", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["method"] == "lyapunov" and set(result["dv_used_mps"]) == {"deputy1", "deputy2"}
    assert "deputy2: lyapunov, dv=" in capsys.readouterr().err


def test_cli_simulate_refuses_method_with_plan(tmp_path, capsys) -> None:
    assert cli.main(["simulate", "canx45_ato1000_ato500", "--plan", "p.json", "--method", "none"])
    assert "--method: not with --plan" in capsys.readouterr().err
