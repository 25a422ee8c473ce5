"""Collocation (Lim & Bang 2008): defects, fuel quadrature, constraints, scenario keys."""

from __future__ import annotations

import copy
import itertools
import math

import numpy as np
import pytest
import scipy.sparse as sp

from formation_guidance import collocation as col
from formation_guidance.collocation_plan import CollocationExecutive, problem_from_scenario
from formation_guidance.errors import ScenarioError
from formation_guidance.hcw import hcw_stm
from formation_guidance.scenario import load_scenario

OMEGA = 1.0948e-3  # 550 km


def _problem(S: int = 3, N: int = 8, **kw) -> col.CollocationProblem:
    x0 = np.array([col.pco_final_state(400.0, 2 * math.pi * k / S + 0.3) for k in range(S)])
    return col.CollocationProblem(x0, OMEGA, n_intervals=N, **kw)


def _coast(prob: col.CollocationProblem) -> np.ndarray:
    """z of the exact unforced Hill's trajectory from x0 (HCW STM with n = 1 in tau)."""
    X = np.array([[hcw_stm(1.0, t) @ x for t in prob.tau[1:]] for x in prob.x0])
    U = np.zeros((prob.n_sat, prob.n_intervals + 1, 3))
    return prob.layout().join(X, U)


@pytest.mark.parametrize("N", [8, 16])
def test_defects_vanish_on_an_exact_hill_trajectory(N):
    # Hermite-Simpson is 4th order: the defects of an exact trajectory shrink as h^4 (a
    # factor 16 per halving of h) and are far below the state's size.
    x0 = np.array([[100.0, -300.0, 50.0, 20.0, -200.0, 80.0]])
    prob = col.CollocationProblem(np.vstack([x0, -x0]), OMEGA, n_intervals=N)
    d = np.abs(col.defects(prob, _coast(prob))).max()
    prob2 = col.CollocationProblem(prob.x0, OMEGA, n_intervals=2 * N)
    d2 = np.abs(col.defects(prob2, _coast(prob2))).max()
    assert d < 1e-3 * 300 * (8 / N) ** 4
    assert 12 < d / d2 < 20


def test_printed_eqs_11_and_13_do_not_vanish_on_an_exact_trajectory():
    x0 = np.array([[100.0, -300.0, 50.0, 20.0, -200.0, 80.0]])
    good = col.CollocationProblem(np.vstack([x0, -x0]), OMEGA, n_intervals=16)
    bad = col.CollocationProblem(good.x0, OMEGA, n_intervals=16, transcription="printed")
    z = _coast(good)
    assert np.abs(col.defects(bad, z)).max() > 1e3 * np.abs(col.defects(good, z)).max()


def test_defect_jacobian_is_the_linear_map():
    prob = _problem(3, 5)
    rng = np.random.default_rng(1)
    z = rng.normal(size=prob.layout().n_z) * 100
    J = col.defect_jacobian(prob)
    assert sp.issparse(J)
    lin = col.defects(prob, z).ravel() - col.defects(prob, np.zeros_like(z)).ravel()
    np.testing.assert_allclose(J @ z, lin, rtol=1e-10, atol=1e-8)


def test_reduced_map_solves_the_defects():
    prob = _problem(2, 6)
    G, H = col.reduced_map(prob)
    rng = np.random.default_rng(2)
    U = rng.normal(size=(2, 7, 3)) * 50
    X = np.array([(G @ U[p].ravel() + H @ prob.x0[p]).reshape(6, 6) for p in range(2)])
    assert np.abs(col.defects(prob, prob.layout().join(X, U))).max() < 1e-9


def test_fuel_quadrature_is_the_integral_of_the_interpolated_control():
    prob = _problem(2, 6)
    rng = np.random.default_rng(3)
    U = rng.normal(size=(2, 7, 3))
    taus = np.linspace(0, prob.tau_f, 60001)
    sq = np.array([[np.interp(taus, prob.tau, U[p, :, k]) ** 2 for k in range(3)]
                   for p in range(2)]).sum(axis=1)  # fmt: skip
    numeric = np.trapezoid(sq, taus, axis=1)
    np.testing.assert_allclose(col.fuel(prob, U), numeric, rtol=1e-6)
    Q = col.fuel_matrix(prob.n_intervals, prob.h)
    np.testing.assert_allclose([u.ravel() @ Q @ u.ravel() for u in U], col.fuel(prob, U))


def test_constraint_jacobians_match_finite_differences():
    for S, final in ((3, "equality"), (4, "equality"), (4, "inequality")):
        prob = _problem(S, 4, final=final)
        cons = col.Constraints(prob)
        rng = np.random.default_rng(S)
        z = rng.normal(size=prob.layout().n_z) * 500
        for f, jac in ((cons.equality, cons.equality_jac), (cons.inequality, cons.inequality_jac)):
            J = jac(z).toarray()
            eps = 1e-4
            fd = np.array([(f(z + eps * e) - f(z - eps * e)) / (2 * eps)
                           for e in np.eye(len(z))]).T  # fmt: skip
            np.testing.assert_allclose(J, fd, atol=1e-7)


def _check_plan(sol: col.CollocationSolution) -> None:
    prob = sol.prob
    assert sol.success, sol.message
    assert sol.max_violation < 1e-6, sol.residuals
    # Eq. 15 at every node, every pair
    for p, q in itertools.combinations(range(prob.n_sat), 2):
        d = np.linalg.norm(sol.X[p, 1:, :3] - sol.X[q, 1:, :3], axis=1)
        assert d.min() >= prob.keep_out_m * (1 - 1e-6)
    # the final formation: every deputy on the PCO (Eq. 19 states), a regular polygon
    xf = sol.X[:, -1]
    phases = np.arctan2(xf[:, 2] * prob.sign, xf[:, 1])
    for p in range(prob.n_sat):
        np.testing.assert_allclose(
            xf[p], col.pco_final_state(prob.radius_m, phases[p], prob.sign), atol=1e-3
        )
    gaps = np.diff(np.sort(np.mod(phases, 2 * np.pi)))
    gaps = np.append(gaps, 2 * np.pi - gaps.sum())
    np.testing.assert_allclose(gaps, 2 * np.pi / prob.n_sat, atol=1e-6)


@pytest.mark.parametrize("S,final", [(3, "equality"), (4, "equality"), (3, "inequality")])
def test_small_cases_satisfy_collision_and_final_configuration(S, final):
    sol = col.solve(_problem(S, 6, final=final))
    _check_plan(sol)


def test_collision_constraint_binds_when_it_must():
    # Case I's geometry: without Eq. 15 two satellites pass 355 m apart; a keep-out of 380 m
    # must bind, hold at every node and cost fuel.
    x0 = np.array([col.pco_final_state(400.0, math.radians(45)), np.zeros(6),
                   col.pco_final_state(400.0, math.radians(225))])  # fmt: skip
    free = col.solve(col.CollocationProblem(x0, OMEGA, n_intervals=8, keep_out_m=0.0))
    sol = col.solve(col.CollocationProblem(x0, OMEGA, n_intervals=8, keep_out_m=380.0))
    assert free.min_node_separation_m < 370.0
    _check_plan(sol)
    assert sol.min_node_separation_m == pytest.approx(380.0, rel=1e-6)
    assert sol.fuel_scaled.sum() > free.fuel_scaled.sum() * (1 + 1e-4)


def test_fuel_assignment_ratios_are_met():
    prob = _problem(3, 6)
    base = col.solve(prob)
    lam = (1.0, 1.2, 0.9)
    sol = col.solve(col.with_weights(prob, 2.0, lam), warm=base)
    _check_plan(sol)
    np.testing.assert_allclose(sol.fuel_scaled / sol.fuel_scaled[0], np.array(lam), rtol=1e-4)
    assert sol.fuel_scaled.sum() >= base.fuel_scaled.sum() * (1 - 1e-9)


def test_hermite_interpolant_passes_through_the_nodes():
    sol = col.solve(_problem(3, 6))
    at = col.hermite_states(sol.prob, sol.X, sol.U, sol.prob.tau)
    np.testing.assert_allclose(at, sol.X, atol=1e-9)
    # and stays close to the exact response to the interpolated control
    taus = np.linspace(0, sol.prob.tau_f, 37)
    ex = col.exact_states(sol.prob, sol.U, taus)
    herm = col.hermite_states(sol.prob, sol.X, sol.U, taus)
    assert np.abs(ex[..., :3] - herm[..., :3]).max() < 0.01 * sol.prob.radius_m


# --- scenarios ----------------------------------------------------------------------------


@pytest.fixture
def case1():
    return copy.deepcopy(load_scenario("lim_bang_case1_triangle").source)


def test_the_paper_cases_load(case1):
    for name in ("lim_bang_case1_triangle", "lim_bang_case2_pentagon", "lim_bang_case3_square"):
        sc = load_scenario(name)
        assert sc.formation_target.radius_m == 1000.0
        assert all(d.target is None for d in sc.deputies)
        prob = problem_from_scenario(sc)
        assert prob.tau_f == pytest.approx(math.pi, rel=1e-9)
        assert prob.u_max == pytest.approx(0.003 / prob.omega**2)


@pytest.mark.parametrize(
    "edit,match",
    [
        (lambda d: d["formation_target"].update(radius_m=-1), r"^formation_target\.radius_m"),
        (lambda d: d["formation_target"].update(inclination_deg=30), r"^formation_target\.incl"),
        (lambda d: d["formation_target"].update(type="ring"), r"^formation_target\.type"),
        (lambda d: d["formation_target"].update(spin=1), r"^formation_target\.spin: unknown"),
        (lambda d: d["formation_target"].pop("radius_m"), r"^formation_target\.radius_m: miss"),
        (lambda d: d["maneuver"].update(method="stm"), r"^formation_target: needs a method"),
        (lambda d: d.pop("formation_target"), r"^formation_target: missing"),
        (lambda d: d["deputies"][0].update(fuel_ratio=0), r"^deputies\[0\]\.fuel_ratio"),
        (lambda d: d["maneuver"].update(collocation_nodes=2), r"^maneuver\.collocation_nodes"),
        (lambda d: d["maneuver"].update(fuel_weight=-1), r"^maneuver\.fuel_weight"),
        (
            lambda d: (
                d["deputies"].append(copy.deepcopy(d["deputies"][0]) | {"name": "a"})
                or d["deputies"].append(copy.deepcopy(d["deputies"][0]) | {"name": "b"})
                or d["formation_target"].update(constraints="equality")
            ),
            r"^formation_target\.constraints: equality needs 3 or 4",
        ),
    ],
)
def test_scenario_validation_names_the_key(case1, edit, match):
    edit(case1)
    with pytest.raises(ScenarioError, match=match):
        load_scenario(case1)


def test_executive_interpolates_the_plan_controls():
    from formation_guidance.planning import Plan

    t = np.array([0.0, 10.0, 20.0])
    u = np.array([[0.0, 1e-3, 0.0], [2e-3, 0.0, 0.0], [0.0, 0.0, 0.0]])
    plan = Plan.__new__(Plan)
    plan.deputy, plan.extra = "sv1", {"collocation": {"t_nodes_s": t, "u_lvlh_mps2": u}}
    ex = CollocationExecutive.from_plans([plan])
    np.testing.assert_allclose(ex.control_lvlh("sv1", 5.0), [1e-3, 5e-4, 0.0])
    np.testing.assert_allclose(ex.control_lvlh("sv1", 25.0), 0.0)
    chief = np.array([7e6, 0, 0, 0, 7.5e3, 0])  # LVLH = ECI axes here
    np.testing.assert_allclose(ex.command("sv1", 15.0, chief), [1e-3, 0.0, 0.0], atol=1e-12)


def test_plan_and_flight_of_a_small_scenario(case1):
    # Case I with 7 nodes: one plan per deputy, flown together in the J2-J6 model; the
    # result JSON has every deputy's final relative state near its planned final state.
    from formation_guidance.offline import plan_scenario, plans_json
    from formation_guidance.planning import plan_from_dict
    from formation_sim.offline import simulate_scenario

    case1["maneuver"]["collocation_nodes"] = 7
    sc = load_scenario(case1)
    plans = plan_scenario(sc)
    assert [p.deputy for p in plans] == ["sv1", "sv2", "sv3"]
    data = plans_json(plans)
    back = [plan_from_dict(d) for d in data["plans"]]
    solve = data["plans"][0]["extra"]["collocation"]["solve"]
    assert solve["success"] and max(solve["residuals_scaled"].values()) < 1e-6
    assert solve["min_node_separation_m"] >= 50.0 * (1 - 1e-6)
    # The guidance executive commands what the burns fly (at a burn's middle, same frame).
    from formation_guidance.collocation_plan import CollocationGuidanceExecutive
    from formation_guidance.propagator import propagate

    ex = CollocationGuidanceExecutive(back, "sv2")
    held = ex.step(10.0)
    assert held.holding and "no state of chief" in held.message
    b = back[1].burns[len(back[1].burns) // 2]
    t_mid = b.t_start_s + b.duration_s / 2
    states = propagate(sc.initial_states(), 0.0, t_mid, sc.gravity).final
    ex.on_state("chief", t_mid, states[0])
    ex.on_state("sv2", t_mid, states[2])
    out = ex.step(t_mid)
    assert out.status.stage == "flying"
    np.testing.assert_allclose(out.accel_eci_mps2, b.accel_eci_mps2, rtol=1e-6, atol=1e-12)
    result = simulate_scenario(sc, back)
    for p in plans:
        rel = result["relative_lvlh_final"][p.deputy]
        assert np.linalg.norm(np.array(rel["r_m"]) - p.target_lvlh_final[:3]) < 50.0
        assert result["errors_vs_target"][p.deputy]["Ex_m"] == pytest.approx(
            p.predicted.Ex_m, abs=1e-3
        )


def test_method_and_formation_target_must_go_together(case1):
    from formation_guidance.errors import PlanningError
    from formation_guidance.offline import plan_scenario

    with pytest.raises(PlanningError, match="method stm: the scenario has a formation_target"):
        plan_scenario(load_scenario(case1), "stm")
    plain = load_scenario("two_deputies_pco200_pco400")
    with pytest.raises(PlanningError, match="method collocation: the scenario has no formation"):
        plan_scenario(plain, "collocation")


def test_state_bounds_are_added_where_the_solution_breaks_them():
    # Eq. 5: without a bound the radial excursion reaches ~488 m; bounded at 450 m the plan
    # keeps within it (added lazily, as a constraint) and costs more fuel.
    prob = _problem(3, 6)
    free = col.solve(prob)
    assert np.abs(free.X[:, 1:, 0]).max() > 460.0
    lim = np.full(6, 2e4)
    lim[0] = 450.0
    sol = col.solve(col.CollocationProblem(prob.x0, OMEGA, n_intervals=6, x_max=lim))
    _check_plan(sol)
    assert np.abs(sol.X[:, 1:, 0]).max() <= 450.0 * (1 + 1e-9)
    assert sol.fuel_scaled.sum() > free.fuel_scaled.sum()


def test_formation_errors_vanish_on_the_regular_polygon():
    from formation_guidance.collocation_plan import formation_errors, si_state

    prob = _problem(5, 4, final="inequality")
    xs = np.array([col.pco_final_state(1000.0, 0.4 + 2 * math.pi * k / 5) for k in range(5)])
    e = formation_errors(prob, si_state(xs, OMEGA))
    assert max(e.values()) < 1e-9
    xs[2, 1] += 3.0  # 3 m off in y
    assert formation_errors(prob, si_state(xs, OMEGA))["radius_err_m"] > 1.0


def test_full_space_nlp_by_trust_constr_reaches_the_same_optimum():
    # The NLP as posed (Eq. 4: states and controls, the defects of Eq. 14 as sparse linear
    # constraints, the analytic sparse Jacobians of Eqs 15-21), solved by scipy's
    # trust-constr from a perturbed start, agrees with the null-space SLSQP solve.
    from scipy.optimize import LinearConstraint, NonlinearConstraint, minimize
    from threadpoolctl import threadpool_limits

    prob = _problem(3, 6)
    ref = col.solve(prob)
    lay, cons = prob.layout(), col.Constraints(prob)
    s = prob.radius_m  # variables in radii
    Qb = sp.block_diag([col.fuel_matrix(prob.n_intervals, prob.h)] * prob.n_sat).tocsr()
    H = sp.block_diag([sp.csr_matrix((lay.n_x, lay.n_x)), 2 * Qb]).tocsr() * s**2

    def cost(v):
        u = v[lay.n_x :] * s
        return u @ (Qb @ u)

    d0 = col.defects(prob, np.zeros(lay.n_z)).ravel() / s
    constraints = [
        LinearConstraint(col.defect_jacobian(prob), -d0, -d0),
        NonlinearConstraint(
            lambda v: cons.equality(v * s), 0, 0, jac=lambda v: cons.equality_jac(v * s) * s
        ),
        NonlinearConstraint(
            lambda v: cons.inequality(v * s),
            0,
            np.inf,
            jac=lambda v: cons.inequality_jac(v * s) * s,
        ),
    ]
    v0 = ref.z / s * (1 + 0.02 * np.random.default_rng(0).normal(size=lay.n_z))
    with threadpool_limits(limits=1, user_api="blas"):  # as collocation.solve does
        res = minimize(
            cost, v0, jac=lambda v: H @ v, hess=lambda v: H, method="trust-constr",
            constraints=constraints, options={"maxiter": 3000, "gtol": 1e-10, "xtol": 1e-12},
        )  # fmt: skip
    z = res.x * s
    assert np.abs(col.defects(prob, z)).max() < 1e-6 * s
    assert np.abs(cons.equality(z)).max() < 1e-6
    np.testing.assert_allclose(cost(res.x), ref.fuel_scaled.sum(), rtol=1e-7)
