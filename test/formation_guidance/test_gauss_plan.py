"""Method gauss_impulsive end to end: plan, plan JSON, simulate, the relative orbit reached,
and refused targets (Sengupta 2003 Sec. 5.2 flown as finite burns in J2-J6)."""

from __future__ import annotations

import dataclasses
import itertools
import json

import numpy as np
import pytest

from formation_guidance import methods
from formation_guidance.errors import ScenarioError
from formation_guidance.gauss import apply_impulse_mean
from formation_guidance.gauss_impulsive import (
    FEASIBLE_M,
    apply_impulse_thesis,
    fit_pco,
    pco_target_lvlh,
)
from formation_guidance.mean_elements import mean_elements_from_eci
from formation_guidance.offline import plan_scenario
from formation_guidance.planning import PLAN_INTEGRATOR, PLANNERS, plan_from_dict, plan_maneuver
from formation_guidance.propagator import propagate
from formation_guidance.scenario import load_scenario
from formation_sim.offline import simulate_scenario

SCENARIO = "sengupta_lowe_pco1000_pco2000_a0_gauss_impulsive"


@pytest.fixture(scope="module")
def planned():
    sc = load_scenario(SCENARIO)
    (plan,) = plan_scenario(sc)
    return sc, plan


def test_registered_as_an_impulsive_method_with_a_planner():
    m = methods.method("gauss_impulsive", node=True)
    assert m.kind == "impulsive" and "gauss_impulsive" in PLANNERS


def test_plan_meets_its_constraints(planned):
    """Eq. 5.2 met in the mean-element model, the burns inside the window and apart, their
    dv the impulses', and the nonlinear prediction within the scenario's tolerances."""
    sc, plan = planned
    info = plan.extra["gauss_impulsive"]
    assert plan.method == "gauss_impulsive"
    assert np.max(np.abs(info["residual_m"])) <= FEASIBLE_M
    assert info["dv_impulsive_mps"] == pytest.approx(1.180, rel=0.05)  # Table 5.1 row 0
    burns = sorted(plan.burns, key=lambda b: b.t_start_s)
    assert burns[0].t_start_s >= plan.t0_s and burns[-1].t_end_s <= plan.t_final_s + 1e-9
    assert all(a.t_end_s <= b.t_start_s + 1e-9 for a, b in itertools.pairwise(burns))
    assert sum(b.dv_mps for b in burns) == pytest.approx(info["dv_impulsive_mps"], rel=1e-9)
    assert plan.predicted.meets(sc.maneuver.pos_tol_m, sc.maneuver.vel_tol_mps)
    # The optimiser's impulse model is the physical one (dv on the osculating state), so the
    # finite burns land within 0.1% of rho of the target (Eq. 2.21 alone: ~0.5-1%).
    assert plan.predicted.Ex_m < 0.001 * sc.deputies[0].target.params["radius_m"]


def test_plan_json_and_simulate_round_trip(planned):
    """The plan JSON read back and flown by `formation simulate`'s core reproduces the
    prediction; the deputy then flies the target PCO: radius and phase within 1% of rho."""
    sc, plan = planned
    back = plan_from_dict(json.loads(json.dumps(plan.to_dict())))
    result = simulate_scenario(sc, [back])
    err = result["errors_vs_target"]["deputy1"]
    np.testing.assert_allclose(err["pos_err_m"], plan.predicted.pos_err_m, atol=1e-3)
    np.testing.assert_allclose(err["vel_err_mps"], plan.predicted.vel_err_mps, atol=1e-6)
    final = np.array([np.r_[v["r_eci_m"], v["v_eci_mps"]] for v in result["final"].values()])
    T = sc.period_s
    grid = sc.t_final_s + np.linspace(0.0, T, 181)
    traj = propagate(final, sc.t_final_s, grid[-1], sc.gravity, (), PLAN_INTEGRATOR, t_eval=grid)
    chief_a = mean_elements_from_eci(final[0, :3], final[0, 3:]).a_m
    fit = fit_pco(traj.states, sc.gravity, chief_a)
    rho = sc.deputies[0].target.params["radius_m"]
    phase = sc.deputies[0].target.params["phase_rad"]
    assert abs(fit.radius_m - rho) < 0.01 * rho
    assert abs(fit.phase_rad - phase) * rho < 0.01 * rho


def test_thesis_impulse_scheme_moves_mean_elements_by_gauss():
    """Sec. 5.2.3's osculating -> mean, + dv, -> osculating: the mean elements after it are
    the mean elements before plus G dv (Eq. 2.21) to first order in dv (small dv: at e =
    0.005 the second-order term of e is |dv / v|^2 / e)."""
    sc = load_scenario(SCENARIO)
    x = sc.initial_states()[1]
    j2 = sc.gravity.zonals[2]
    before = mean_elements_from_eci(x[:3], x[3:], j2=j2)
    dv = np.array([0.02, -0.01, 0.03])
    after = mean_elements_from_eci(*np.split(apply_impulse_thesis(x, dv, sc.gravity), 2), j2=j2)
    expect = apply_impulse_mean(before, dv)
    d = after.as_array() - expect.as_array()
    d[2:] = (d[2:] + np.pi) % (2 * np.pi) - np.pi
    scale = np.abs(expect.as_array() - before.as_array())
    assert np.all(np.abs(d) <= 1e-3 * scale + 1e-12)


def test_pco_target_is_the_scenarios_pco_elements_placement():
    """pco_target_lvlh (what plans aim at and the demo judges) places a deputy exactly where
    a scenario's pco_elements initial state does, and differs for another radius."""
    from formation_guidance.frames import relative_state

    sc = load_scenario(SCENARIO)
    x = sc.initial_states()
    d = sc.deputies[0]
    rel = relative_state(x[0], x[1], sc.gravity)
    np.testing.assert_allclose(pco_target_lvlh(x[0], d.initial, sc.gravity), rel, atol=1e-6)
    other = pco_target_lvlh(x[0], d.target, sc.gravity)
    assert np.linalg.norm(other[:3]) > 1.5 * np.linalg.norm(rel[:3])


@pytest.mark.parametrize(
    ("scenario", "target_type"),
    [("canx45_ato1000_ato500", "ato"), ("canx45_pco50_pco100", "pco")],
)
def test_other_targets_are_refused_naming_the_key(scenario, target_type):
    sc = load_scenario(scenario)
    spec = sc.guidance_spec(None, "gauss_impulsive")
    x = sc.initial_states()
    with pytest.raises(ScenarioError, match=rf"target\.type.*pco_elements.*'{target_type}'"):
        plan_maneuver(spec, x[0], x[1])


def test_cli_refuses_a_bad_target_without_a_traceback(capsys):
    from formation_guidance.cli import main

    assert main(["plan", "canx45_ato1000_ato500", "--method", "gauss_impulsive"]) != 0
    err = capsys.readouterr().err
    assert "target.type" in err and "Traceback" not in err


def test_demo_preflight_refuses_a_bad_target():
    from formation_guidance.demo import preflight

    sc = load_scenario("canx45_ato1000_ato500")
    sc = dataclasses.replace(
        sc, maneuver=dataclasses.replace(sc.maneuver, method="gauss_impulsive")
    )
    with pytest.raises(ScenarioError, match=r"target\.type"):
        preflight(sc)
    assert preflight(load_scenario(SCENARIO)) == ["deputy1"]


@pytest.mark.ros
@pytest.mark.slow
def test_demo_flies_it_over_dds_as_scheduled_burns(tmp_path):
    """`formation demo` with the guidance node planning gauss_impulsive and the sim flying its
    burn schedule (no node change): the flight meets the scenario's tolerances."""
    import yaml
    from common import run_demo

    from formation_guidance.scenario import builtin_scenarios

    data = yaml.safe_load(builtin_scenarios()[SCENARIO].read_text())
    data["maneuver"]["periods"] = 0.55  # impulses ~180 deg apart fit in just over half an orbit
    scenario = tmp_path / "short.yaml"
    scenario.write_text(yaml.safe_dump(data))
    proc = run_demo(scenario, tmp_path / "bag", tmp_path, "--no-plots")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "method gauss_impulsive" in proc.stdout
    assert "constraints       met" in proc.stdout


def test_a_nearly_circular_chief_is_refused_with_the_reason():
    """Table 3.2's dM = rho / (2 a e) must be small (Sec. 3.4): e = 1e-5 is refused."""
    from formation_guidance.elements import OrbitalElements, eci_from_elements
    from formation_guidance.errors import PlanningError

    spec = load_scenario(SCENARIO).guidance_spec()
    r, v = eci_from_elements(OrbitalElements(7.1e6, 1e-5, np.radians(70.0), 0.0, 0.0, 0.0))
    chief0 = np.r_[r, v]
    deputy0 = chief0 + np.r_[0.0, 0.0, 1000.0, 0.0, 0.0, 0.0]
    with pytest.raises(PlanningError, match=r"rho / \(2 a e\)"):
        plan_maneuver(spec, chief0, deputy0)
