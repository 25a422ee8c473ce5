"""Eyer & Damaren 2009: baseline (Table 1, 3), the evaluation layer, the STM optimiser, the
corrected re-optimisation and `formation plan --method` (two_impulse, stm_paper, stm_corrected,
stm_studies, baseline).

Heavy optimisations of the one-orbit manoeuvres live in reports/eyer_damaren_report.py; the
tests here use the half-orbit PCO -> PCO manoeuvre and fixed-time cases.
"""

from __future__ import annotations

import copy
import itertools
import json
import math

import numpy as np
import pytest
import yaml

from formation_guidance import cli
from formation_guidance.baseline import baseline_maneuver, hcw_fly
from formation_guidance.errors import PlanningError, ScenarioError
from formation_guidance.frames import dcm_lvlh_eci, relative_state
from formation_guidance.hcw import solve_two_impulse
from formation_guidance.planning import plan_from_dict, plan_maneuver, plan_maneuvers
from formation_guidance.propagator import Burn, propagate, propagate_ensemble
from formation_guidance.relative_orbits import pco_state
from formation_guidance.scenario import builtin_scenarios, load_scenario
from formation_guidance.stm_corrected import LinearDv, correct_impulses
from formation_guidance.stm_paper import DesignSpace, optimize_stm
from formation_guidance.stm_studies import thrust_error_sensitivity, timing_sensitivity
from formation_guidance.two_impulse import (
    PLAN_INTEGRATOR,
    SEARCH_INTEGRATOR,
    TwoImpulseProblem,
    dv_total,
    fly_relative,
    rotation_about,
    run_steps_batched,
)
from formation_sim.offline import simulate_scenario

ATO_ATO, ATO_PCO, PCO_PCO = "canx45_ato1000_ato500", "canx45_ato500_pco50", "canx45_pco50_pco100"
# Eyer & Damaren 2009 Table 3 baseline delta-v (m/s), as printed.
TABLE3_DV = {ATO_ATO: 0.0559, ATO_PCO: 0.1152, PCO_PCO: 0.06749}
# Table 4 PCO -> PCO impulse times (s).
PCO_T = (0.57, 1639.69)


def _problem(sc) -> TwoImpulseProblem:
    """The scenario's deputy1 problem from its initial states (the edge translation)."""
    x = sc.initial_states()
    return TwoImpulseProblem.from_spec(sc.guidance_spec("deputy1"), x[0], x[1])


def _plan(sc, method: str, x=None, t0_s: float = 0.0):
    x = sc.initial_states() if x is None else x
    return plan_maneuver(sc.guidance_spec("deputy1", method), x[0], x[1], t0_s)


@pytest.fixture(scope="module")
def pco_problem():
    return _problem(load_scenario(PCO_PCO))


def _baseline(name):
    sc = load_scenario(name)
    p = _problem(sc)
    periods = p.duration_s * p.n / (2 * math.pi)
    return sc, p, baseline_maneuver(sc.guidance_spec(), p.n, p.x0_lvlh, p.t0_s, p.tf_s, periods)


# --- baseline (Table 1) -------------------------------------------------------------------


@pytest.mark.parametrize("name", [ATO_ATO, ATO_PCO, PCO_PCO])
def test_baseline_dv_is_table3(name):
    _, _p, bl = _baseline(name)
    # Table 3 prints 3-4 significant figures; our n = sqrt(mu/a^3) (a from perigee altitude
    # and e of Table 2) gives 0.055915, 0.115205, 0.067498, within half a unit of the last
    # printed digit except PCO -> PCO, 0.8 units (the paper's constants are not given).
    assert bl.dv_mps == pytest.approx(TABLE3_DV[name], abs=1e-5 if name == PCO_PCO else 5e-5)


@pytest.mark.parametrize("name", [ATO_ATO, PCO_PCO])
def test_baseline_lands_on_the_target_in_hcw(name):
    _, p, bl = _baseline(name)
    # Exact in the linear model: the Table 1 impulses are HCW solutions. x0 comes back from
    # ECI states at ~1e-9 m and one period of HCW amplifies that by up to 1 + 6 pi ~ 20.
    D = np.array([1, 1, 1, 1 / p.n, 1 / p.n, 1 / p.n])
    np.testing.assert_allclose(bl.hcw_final * D, p.x_target * D, rtol=0, atol=1e-7)
    np.testing.assert_allclose(hcw_fly(p.n, p.x0_lvlh, p.t0_s, bl.impulses, p.tf_s), bl.hcw_final)


def test_baseline_ato_pco_lands_on_a_projected_circle():
    _, p, bl = _baseline(ATO_PCO)
    x = bl.hcw_final
    rho = 50.0
    assert len(bl.impulses) == 4
    # Table 1's phasing: y^2 + z^2 = rho^2 with z = -2x, i.e. the mirror of Eq. 3.12 at phase
    # -pi/2 (see formation_guidance/baseline.py).
    mirror = pco_state(rho, -math.pi / 2, p.n, 0.0) * np.array([1, 1, -1, 1, 1, -1])
    np.testing.assert_allclose(x[:3], mirror[:3], rtol=0, atol=1e-7)  # as above
    np.testing.assert_allclose(x[3:], mirror[3:], rtol=0, atol=1e-10)


def test_baseline_refuses_what_table1_does_not_cover():
    sc = load_scenario(PCO_PCO)
    data = copy.deepcopy(sc.source)
    data["deputies"][0]["target"]["phase_deg"] = 90
    with pytest.raises(PlanningError, match="phase_deg"):
        _plan(load_scenario(data), "baseline")
    data["deputies"][0]["target"] = {"type": "ato", "separation_m": 100}
    with pytest.raises(PlanningError, match="pco->ato"):
        _plan(load_scenario(data), "baseline")


# --- evaluation layer ---------------------------------------------------------------------


def test_linear_impulses_match_eq14_and_nan_on_the_ridge(pco_problem):
    p = pco_problem
    u = p.linear_impulses(*PCO_T)
    dv1, dv2 = solve_two_impulse(p.n, p.x0_lvlh, p.x_target, p.t0_s, *PCO_T, p.tf_s)
    np.testing.assert_allclose(u, np.r_[dv1, dv2], rtol=1e-12, atol=0)
    grid = p.linear_impulses_grid([0.57, 100.0, 200.0], [1639.69, 100.0, 1000.0])
    np.testing.assert_allclose(grid[0], u, rtol=1e-12)
    assert np.all(np.isnan(grid[1])) and np.all(np.isfinite(grid[2]))
    # Table 4 directions of this manoeuvre, to the paper's 2-3 figures (phase_deg 180).
    np.testing.assert_allclose(
        u[:3] / np.linalg.norm(u[:3]), [0.05133, -0.2309, -0.9716], atol=0.03
    )
    np.testing.assert_allclose(u[3:] / np.linalg.norm(u[3:]), [0.9210, 0.3891, 0.01863], atol=0.03)


def test_burn_directions_from_the_ephemeris_are_exact(pco_problem):
    p = pco_problem
    rng = np.random.default_rng(7)
    times = np.sort(np.r_[0.57, 15.0, 123.4567, 1639.69, rng.uniform(0.0, p.tf_s, 50), p.tf_s])
    exact = propagate(p.chief0, p.t0_s, p.tf_s, p.model, (), PLAN_INTEGRATOR, t_eval=times)
    for C, s in zip(p.dcms(times), exact.states[:, 0], strict=True):
        # Quintic Hermite on a 30 s grid: ~h^6 n^6 r / 46080 ~ 1e-7 m, ~1e-13 rad measured;
        # 1e-9 rad is what the planner promises.
        np.testing.assert_allclose(C, dcm_lvlh_eci(s[:3], s[3:]), rtol=0, atol=1e-9)
    with pytest.raises(PlanningError, match="outside"):
        p.dcms([p.tf_s + 1.0])


def test_search_integrator_agrees_with_the_plan_integrator(pco_problem):
    p = pco_problem
    burns = p.burns(
        [(0.57, p.linear_impulses(*PCO_T)[:3]), (1639.69, p.linear_impulses(*PCO_T)[3:])]
    )
    loose, tight = p.evaluate([burns])[0], p.evaluate([burns], PLAN_INTEGRATOR)[0]
    # Chief and deputy share the adaptive steps, so their errors cancel in the relative state.
    np.testing.assert_allclose(loose.pos_err_m, tight.pos_err_m, rtol=0, atol=1e-4)
    np.testing.assert_allclose(loose.vel_err_mps, tight.vel_err_mps, rtol=0, atol=1e-7)


def test_violation_is_scaled_per_component(pco_problem):
    v = pco_problem.violation(np.array([[2.5, -2.5, 0, 0.1, 0, -0.1], [0, 0, 5.0, 0, 0, 0]]))
    np.testing.assert_allclose(v, [0.0, 1.0])
    R = rotation_about([0, 0, 1.0], math.radians(90))
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-15)


def test_design_space_starts_are_islands_then_near_feasible_minima(pco_problem):
    t1, t2 = np.arange(5.0), np.arange(6.0)
    err = np.full((5, 6, 6), 0.0)
    err[..., 0] = 20.0  # infeasible everywhere ...
    err[1, 4, 0] = 1.0  # ... but one feasible point,
    err[3, 1, 0] = 4.0  # a near-feasible local minimum,
    err[4, 5, 0] = 10.0  # and a far one (violation 3 > near = 2).
    dv = np.add.outer(t1, t2) * 0.01
    valid = np.ones((5, 6), bool)
    space = DesignSpace(t1, t2, dv, err, valid, 0, 0.0)
    assert space.starts(pco_problem, max_starts=5) == [(3.0, 1.0), (1.0, 4.0)]
    assert space.starts(pco_problem, max_starts=1) == [(3.0, 1.0)]
    far = DesignSpace(t1, t2, dv, np.full((5, 6, 6), 30.0), valid, 0, 0.0)
    assert len(far.starts(pco_problem)) == 1  # least-violating fallback


# --- correction and studies ---------------------------------------------------------------


@pytest.mark.parametrize("method, max_props", [("chord", 8), ("newton", 22)])
def test_impulse_correction_converges(pco_problem, method, max_props):
    p = pco_problem
    p0 = p.propagations
    corr = correct_impulses(p, PCO_T, method=method, tol_m=1e-4, vel_tol_mps=1e-6)
    assert corr.Ex_history_m[0] > 1.0  # the HCW impulses miss by metres
    assert corr.Ex_m < 1e-4 and np.linalg.norm(corr.err[3:]) < 1e-6
    assert corr.propagations == p.propagations - p0 <= max_props
    # The returned impulses really do it: fly them again.
    e = p.overshoot([(PCO_T, corr.u)])[0]
    np.testing.assert_allclose(e, corr.err, rtol=0, atol=1e-9)
    # Chord form: the HCW solve aimed at x_T + shift gives the corrected impulses.
    np.testing.assert_allclose(
        p.linear_impulses(*PCO_T, target_shift=corr.target_shift), corr.u, rtol=1e-9, atol=1e-12
    )


def test_linear_dv_gradients_are_its_derivatives(pco_problem):
    """The analytic gradients SLSQP gets (stm_corrected.LinearDv) against central differences
    of the values, at times where no impulse is zero."""
    lin = LinearDv(pco_problem, np.array([3.0, -2.0, 1.0, 1e-3, 2e-3, -1e-3]))
    h = 1e-3
    for x in ([0.6, 1639.7], [300.0, 1200.0], [50.0, 2500.0]):
        x = np.array(x)
        steps = [h * np.eye(2)[k] for k in range(2)]
        fd = np.array([(lin.dv(x + e) - lin.dv(x - e)) / (2 * h) for e in steps])
        np.testing.assert_allclose(lin.dv_grad(x), fd, rtol=1e-5, atol=1e-12)
        fd = np.stack([(lin.margins(x + e) - lin.margins(x - e)) / (2 * h) for e in steps], 1)
        np.testing.assert_allclose(lin.margins_jac(x), fd, rtol=1e-5, atol=1e-12)


def test_batched_stm_corrected_plans_are_the_one_by_one_plans():
    """plan_maneuvers (the planners in lockstep, flights in shared ensembles) plans each
    navigation-dispersed pair as plan_maneuver does: the same burns, dv and errors (to
    integration round-off; these pairs' stop tests are not decided by round-off, which for
    some pairs they are: docs/campaign.md)."""
    sc = load_scenario(ATO_ATO)
    spec = sc.guidance_spec("deputy1", "stm_corrected")
    x = sc.initial_states()
    rng = np.random.default_rng(5)
    sigma = np.r_[np.full(3, 0.5), np.full(3, 5e-4)]
    pairs = np.array([x[[0, 1]] + sigma * rng.standard_normal((2, 6)) for _ in range(2)])
    batched = plan_maneuvers(spec, pairs)
    for b, pair in zip(batched, pairs, strict=True):
        one = plan_maneuver(spec, pair[0], pair[1])
        assert b.t_final_s == one.t_final_s and len(b.burns) == len(one.burns) == 2
        for bb, ob in zip(b.burns, one.burns, strict=True):
            assert bb.t_start_s == pytest.approx(ob.t_start_s, abs=1e-6)
            assert bb.duration_s == pytest.approx(ob.duration_s, abs=1e-6)
        assert b.predicted.dv_total_mps == pytest.approx(one.predicted.dv_total_mps, rel=1e-9)
        np.testing.assert_allclose(b.predicted.err, one.predicted.err, atol=1e-5)
        assert spec.meets(b.predicted.err)


def test_flights_end_at_each_cases_own_time_and_errors_stay_per_planner(pco_problem):
    """fly_relative stops every case at its own t_f (ensemble, then the later ones); a
    planner generator that raises gives its error while the others finish."""
    p = pco_problem
    burn = Burn(1, p.t0_s + 10.0, 20.0, (1e-4, -2e-4, 5e-5), (0.0, 0.0, 0.0))
    tf = np.array([p.tf_s, p.tf_s + 0.004, p.tf_s + 0.004])
    y0 = np.array([[p.chief0, p.deputy0]] * 3)
    got = fly_relative(y0, p.t0_s, tf, p.model, [[burn], [burn], []], SEARCH_INTEGRATOR)
    for k in range(3):
        final = propagate_ensemble(
            y0[k : k + 1], p.t0_s, tf[k], p.model, [[[burn], [burn], []][k]], SEARCH_INTEGRATOR
        )[0]
        want = relative_state(final[0], final[1], p.model)
        np.testing.assert_allclose(got[k], want, atol=1e-6)

    def refuses():
        yield from p.evaluate_steps([[]])
        raise PlanningError("no plan")

    def coasts():
        return (yield from p.evaluate_steps([[]]))[0].Ex_m

    ok, bad = run_steps_batched([coasts(), refuses()])
    assert ok == pytest.approx(p.evaluate([[]])[0].Ex_m, abs=1e-9)
    assert isinstance(bad, PlanningError)


def test_timing_and_thrust_sensitivity(pco_problem):
    p = pco_problem
    u = p.linear_impulses(*PCO_T)
    ex, clipped = timing_sensitivity(p, PCO_T, u)
    # t1 = 0.57 s: 10 s earlier is before the manoeuvre starts, so that row is at t0.
    assert clipped[0, :].all() and not clipped[1:, :].any()
    # With corrected impulses the unshifted cell hits the target; every 10 s shift misses
    # (a 10 s slip of a ~0.04 m/s burn moves the deputy by ~0.4 m, then HCW growth).
    corr = correct_impulses(p, (100.0, 1639.69), tol_m=1e-4)
    ex2, clipped2 = timing_sensitivity(p, (100.0, 1639.69), corr.u)
    assert not clipped2.any() and ex2[1, 1] < 1e-4
    assert np.all(np.delete(ex2.ravel(), 4) > 0.1)
    nominal = np.linalg.norm(p.overshoot([(PCO_T, u)])[0][:3])
    assert ex.shape == (3, 3) and ex[1, 1] == pytest.approx(nominal, abs=1e-9)
    assert np.all(ex >= 0)
    s = thrust_error_sensitivity(p, PCO_T, u, mag_error=0.0, pointing_deg=0.0)
    assert s["magnitude_Ex_m"] == pytest.approx(nominal, abs=1e-9)
    assert s["pointing_Ex_m"] == pytest.approx(nominal, abs=1e-9)
    s = thrust_error_sensitivity(p, PCO_T, u)
    # A 1% dv error on ~0.085 m/s is ~1e-3 m/s: metres after half an orbit, not kilometres.
    assert 0.01 < abs(s["magnitude_Ex_m"] - nominal) < 20.0


def test_unknown_solver_and_correction_are_refused(pco_problem):
    space = DesignSpace(np.zeros(1), np.ones(1), np.ones((1, 1)), np.zeros((1, 1, 6)),
                        np.ones((1, 1), bool), 0, 0.0)  # fmt: skip
    with pytest.raises(PlanningError, match="solver"):
        optimize_stm(pco_problem, space=space, solver="magic")
    with pytest.raises(PlanningError, match="chord"):
        correct_impulses(pco_problem, PCO_T, method="magic")


def test_fixed_times_need_both_keys_as_numbers():
    data = copy.deepcopy(load_scenario(PCO_PCO).source)
    data["maneuver"]["t1_s"] = 1.0
    with pytest.raises(PlanningError, match="t2_s"):
        _plan(load_scenario(data), "stm")
    data["maneuver"]["t2_s"] = "late"  # option types are checked when the scenario loads
    with pytest.raises(ScenarioError, match=r"maneuver\.t2_s: must be a number"):
        load_scenario(data)


# --- formation plan --method, re-simulated ------------------------------------------------


@pytest.fixture(scope="module")
def cli_plans(tmp_path_factory):
    out = {}
    for method in ("stm", "stm_corrected", "baseline"):
        path = tmp_path_factory.mktemp(method) / "plan.json"
        assert cli.main(["plan", PCO_PCO, "--method", method, "-o", str(path)]) == 0
        out[method] = json.loads(path.read_text())
    return out


@pytest.mark.slow
@pytest.mark.parametrize("method", ["stm", "stm_corrected", "baseline"])
def test_cli_plan_burns_reproduce_predicted(cli_plans, method):
    d = cli_plans[method]
    sc = load_scenario(PCO_PCO)
    assert d["method"] == method and d["scenario"] == PCO_PCO
    plan = plan_from_dict(d)
    assert json.loads(json.dumps(plan.to_dict())) == d  # the JSON round trip is exact
    result = simulate_scenario(sc, [plan])
    e = result["errors_vs_target"]["deputy1"]
    pr = d["predicted"]
    np.testing.assert_allclose(e["pos_err_m"], pr["pos_err_m"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(e["vel_err_mps"], pr["vel_err_mps"], rtol=0, atol=1e-9)
    assert result["dv_used_mps"]["deputy1"] == pytest.approx(pr["dv_total_mps"], rel=1e-12)
    burns = d["burns"]
    assert all(b["t_start_s"] >= 0 for b in burns)
    assert burns[-1]["t_start_s"] + burns[-1]["duration_s"] <= d["t_final_s"] + 1e-9
    for b0, b1 in itertools.pairwise(burns):
        assert b0["t_start_s"] + b0["duration_s"] <= b1["t_start_s"]
    pos, vel = np.abs(e["pos_err_m"]), np.abs(e["vel_err_mps"])
    if method == "stm":
        # Eyer & Damaren 2009 Table 4: dv 0.0849 m/s, Ex 3.491 m; constraints met.
        assert np.all(pos <= 2.5 + 1e-6) and np.all(vel <= 0.1)
        assert pr["dv_total_mps"] == pytest.approx(0.0849, rel=0.10)
        assert d["extra"]["optimizer"]["feasible"]
    elif method == "stm_corrected":
        # Beyond the paper: Ex < 0.01 m and dv <= 0.8 x Table 4.
        assert e["Ex_m"] < 0.01 and np.all(vel <= 1e-4)
        assert pr["dv_total_mps"] <= 0.8 * 0.0849
    else:
        assert pr["dv_total_mps"] == pytest.approx(TABLE3_DV[PCO_PCO], abs=1e-5)
        assert len(burns) == 2 and e["Ex_m"] > 2.5  # the baseline misses (Table 3: 14.62 m)


def test_every_builtin_canx45_scenario_loads():
    names = set(builtin_scenarios())
    assert {ATO_ATO, ATO_PCO, PCO_PCO} <= names
    for name in (ATO_PCO, PCO_PCO):
        data = yaml.safe_load(builtin_scenarios()[name].read_text())
        assert data["deputies"][0]["target"]["phase_deg"] == 180
    sc = load_scenario(PCO_PCO)
    assert sc.t_final_s == pytest.approx(0.5 * sc.period_s)
    assert dv_total(np.zeros(6)) == 0.0


def test_stm_plans_from_a_later_epoch_with_burns_inside_the_manoeuvre():
    """Planning from t0 = 1000 s (the guidance node's start request): an optimum at t1 = 0
    must not round below t0 in the absolute/relative conversion."""
    from formation_guidance.impulsive_executive import plan_epoch_states

    s = load_scenario("canx45_ato1000_ato500")
    t0, x0 = plan_epoch_states(s.initial_states(), 0.0, 1000.0, s.gravity)
    plan = _plan(s, "stm", x0, t0)
    assert plan.t0_s == t0 == 1000.0
    assert plan.t_final_s == pytest.approx(t0 + s.t_final_s)
    assert t0 <= plan.burns[0].t_start_s < plan.burns[1].t_start_s
    assert plan.burns[1].t_start_s + plan.burns[1].duration_s <= plan.t_final_s + 1e-9
