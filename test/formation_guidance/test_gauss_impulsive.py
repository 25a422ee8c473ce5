"""Optimal N-impulse reconfiguration in mean elements (Sengupta 2003 Secs 5.2.2-5.2.3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_guidance.elements import OrbitalElements
from formation_guidance.formation_design import (
    add_differences,
    desired_deputy_mean_elements,
    pco_element_differences,
)
from formation_guidance.gauss_impulsive import FEASIBLE_M, ReconfigurationProblem, metres
from formation_guidance.mean_elements import propagate_mean
from formation_guidance.mean_oe_feedback import element_error

D = math.radians
LOW_E = OrbitalElements(7.1e6, 0.005, D(70.0), 0.0, 0.0, 0.0)  # Sengupta Sec. 5.4.1
HIGH_E = OrbitalElements(42095.7e3, 0.8182, D(50.0), 0.0, 0.0, D(11.76))


def _problem(chief, rho_i, a0i_deg, rho_f, a0f_deg, **kw) -> ReconfigurationProblem:
    dep0 = desired_deputy_mean_elements(chief, rho_i, D(a0i_deg))
    return ReconfigurationProblem(chief, dep0, rho_f, D(a0f_deg), **kw)


def _check_constraints(p: ReconfigurationProblem, s) -> None:
    """The solution meets Eq. 5.2 and the anomaly ordering and bounds."""
    assert s.feasible
    assert np.max(np.abs(s.residual_m)) <= FEASIBLE_M
    phis = np.r_[s.phi_rad, s.phi_final_rad]
    assert np.all(np.diff(phis) >= -1e-9)
    assert phis[0] >= -1e-9 and phis[-1] <= p.span_rad + 1e-9
    assert s.dv_total_mps == pytest.approx(np.linalg.norm(s.dv_rtn_mps, axis=1).sum())


def _independent_residual(p: ReconfigurationProblem, s) -> np.ndarray:
    """Eq. 5.2 re-flown from the solution's times (not anomalies): coast, jump by G dv."""
    from formation_guidance.gauss import gauss_matrix_classical

    dep, t_prev = p.deputy0, 0.0
    for t, dv in zip(s.t_s, s.dv_rtn_mps, strict=True):
        dep = propagate_mean(dep, t - t_prev, p.mu, p.j2, p.re_m)
        dep = add_differences(dep, gauss_matrix_classical(dep, p.mu) @ dv)
        t_prev = t
    dep = propagate_mean(dep, s.t_final_s - t_prev, p.mu, p.j2, p.re_m)
    chief = propagate_mean(p.chief0, s.t_final_s, p.mu, p.j2, p.re_m)
    d = element_error(dep, chief) - pco_element_differences(chief, p.radius_m, p.phase_rad)
    return metres(chief, d)


def test_table_5_1_first_row_total_and_geometry():
    """alpha0 0 -> 0: 1.180 m/s (Table 5.1), two impulses ~180 deg apart at the equator
    crossings, radial and normal with a negligible along-track part."""
    p = _problem(LOW_E, 1000.0, 0.0, 2000.0, 0.0)
    s = p.solve()
    _check_constraints(p, s)
    assert s.dv_total_mps == pytest.approx(1.180, rel=0.05)
    sep = np.degrees(np.diff(s.phi_rad))[0]
    assert 175.0 < sep < 185.0
    f = np.degrees(s.f_chief_rad)
    assert all(min(abs(x), abs(x - 180.0), abs(x - 360.0)) < 2.0 for x in f)
    dv = np.abs(s.dv_rtn_mps)
    assert np.all(dv[:, 1] < 0.01) and np.all(dv[:, 2] > 0.4) and np.all(dv[:, 0] > 0.2)
    np.testing.assert_allclose(_independent_residual(p, s), 0.0, atol=1e-2)


@pytest.mark.parametrize(
    ("chief", "rho_i", "a0i", "rho_f", "a0f", "n_impulses"),
    [
        (LOW_E, 1000.0, 0.0, 2000.0, 60.0, 2),
        (HIGH_E, 1e4, 90.0, 2e4, 90.0, 2),
        (LOW_E, 1000.0, 0.0, 1500.0, 30.0, 3),
    ],
)
def test_every_solution_meets_its_constraints(chief, rho_i, a0i, rho_f, a0f, n_impulses):
    p = _problem(chief, rho_i, a0i, rho_f, a0f, n_impulses=n_impulses)
    s = p.solve()
    _check_constraints(p, s)
    assert s.dv_rtn_mps.shape == (n_impulses, 3)
    np.testing.assert_allclose(_independent_residual(p, s), 0.0, atol=1e-2)


def test_no_reconfiguration_costs_next_to_nothing():
    """Target = the initial PCO: the deputy is already there (Table 3.2 is rate matched, its
    de moves only with e_C sin M_C), so the optimum is ~mm/s against ~1 m/s for 1 -> 2 km."""
    p = _problem(LOW_E, 1000.0, 30.0, 1000.0, 30.0)
    s = p.solve()
    _check_constraints(p, s)
    assert s.dv_total_mps < 0.01


def test_weights_move_the_cost_to_the_cheaper_impulse():
    """W_k of Eq. 5.1: weighting impulse 1 ten times makes the solver take less from it."""
    plain = _problem(LOW_E, 1000.0, 0.0, 2000.0, 40.0).solve()
    p = _problem(LOW_E, 1000.0, 0.0, 2000.0, 40.0, weights=(10.0, 1.0))
    s = p.solve()
    _check_constraints(p, s)
    n_plain = np.linalg.norm(plain.dv_rtn_mps, axis=1)
    n_w = np.linalg.norm(s.dv_rtn_mps, axis=1)
    assert n_w[0] / n_w.sum() < n_plain[0] / n_plain.sum()
    assert s.cost <= 10.0 * n_plain[0] + n_plain[1] + 1e-6


def test_time_and_anomaly_are_inverse():
    p = _problem(HIGH_E, 1e4, 0.0, 2e4, 0.0)
    for phi in (0.0, 0.7, 2.0, 4.5, 6.2):
        assert p.phi_of(p.time_of(phi)) == pytest.approx(phi, abs=1e-9)
    assert p.time_of(2 * math.pi) == pytest.approx(2 * math.pi / p._M_dot, rel=1e-12)


def test_exact_impulse_model_costs_the_same_and_meets_its_constraints():
    """impulse="kepler" (exact two-body jumps, the planner's model): same optimum to 0.1%
    at 1 -> 2 km, constraints met in its own model."""
    gauss = _problem(LOW_E, 1000.0, 0.0, 2000.0, 90.0).solve()
    p = _problem(LOW_E, 1000.0, 0.0, 2000.0, 90.0, impulse="kepler")
    s = p.solve()
    _check_constraints(p, s)
    assert s.dv_total_mps == pytest.approx(gauss.dv_total_mps, rel=1e-3)
    assert np.max(np.abs(p.residual(p.pack(s.phi_rad, s.dv_rtn_mps, s.phi_final_rad)))) < 1e-3


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match="coast"):
        _problem(LOW_E, 1000.0, 0.0, 2000.0, 0.0, coast="sometimes")
    with pytest.raises(ValueError, match="impulse"):
        _problem(LOW_E, 1000.0, 0.0, 2000.0, 0.0, impulse="magic")
    with pytest.raises(ValueError, match="weights"):
        _problem(LOW_E, 1000.0, 0.0, 2000.0, 0.0, weights=(1.0,))


def test_a_third_impulse_never_costs_more_than_two():
    """The 2-impulse optimum is a point of the 3-impulse problem (one impulse zero), so N = 3
    is at most as costly; for 1 -> 1.5 km the thesis's two impulses are already optimal."""
    two = _problem(LOW_E, 1000.0, 0.0, 1500.0, 30.0).solve()
    three = _problem(LOW_E, 1000.0, 0.0, 1500.0, 30.0, n_impulses=3).solve()
    assert three.feasible
    assert three.dv_total_mps <= two.dv_total_mps * (1 + 1e-6)
    assert three.dv_total_mps == pytest.approx(two.dv_total_mps, rel=1e-3)
