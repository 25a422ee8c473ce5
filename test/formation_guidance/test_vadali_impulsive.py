"""Vadali 1999 multi-impulse establishment (vadali_impulsive.py): the rate-matched
differences, constraints met by returned solutions and plans, Table 1, plan round trip."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_guidance.elements import OrbitalElements
from formation_guidance.vadali_impulsive import (
    MultiImpulseProblem,
    rate_matched_differences,
    solve_multi_impulse,
    table1_problem,
)


def test_rate_matched_differences_match_the_papers_da_and_de():
    # Vadali 1999, Fuel-Optimal Multi-Impulse Control example: da = -0.00193 km, de = .0005767.
    chief = OrbitalElements(7555e3, 0.05, math.radians(48), 0.0, math.radians(10), 0.0)
    da, de = rate_matched_differences(chief, math.radians(0.006))
    assert da == pytest.approx(-1.93, rel=0.01)
    assert de == pytest.approx(0.0005767, rel=0.01)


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
    p = table1_problem()
    sol = solve_multi_impulse(p, starts=2)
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
