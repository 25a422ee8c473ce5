"""Kepler's equation and anomaly conversions (formation_guidance.kepler)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_guidance.kepler import (
    eccentric_from_mean,
    eccentric_from_true,
    mean_from_eccentric,
    mean_from_true,
    true_from_eccentric,
    true_from_mean,
)

PROPERTY = settings(max_examples=100, deadline=None)

mean_anomaly = st.floats(-50.0, 50.0, allow_nan=False)
eccentricity = st.floats(0.0, 0.99, exclude_max=True, allow_nan=False)
EPS = np.finfo(float).eps


def kepler_residual(E: float, e: float, M: float) -> float:
    return abs(E - e * np.sin(E) - M)


def dnu_dM(nu: float, e: float) -> float:
    """Sensitivity of the true anomaly to the mean anomaly, (1 + e cos nu)^2 / (1 - e^2)^1.5."""
    return (1.0 + e * np.cos(nu)) ** 2 / (1.0 - e * e) ** 1.5


@PROPERTY
@given(M=mean_anomaly, e=eccentricity)
def test_kepler_identity(M, e):
    E = float(eccentric_from_mean(M, e))
    # Newton stops at |dE| < 1e-14; evaluating E - e sin E - M with |M| <= 50 rounds at
    # ~50 eps = 1e-14, so 1e-12 leaves two orders of margin and still catches a non-converged
    # solve (one Newton step short leaves a residual far above that).
    assert kepler_residual(E, e, M) < 1e-12
    # Same revolution: E lies within pi of M (E - M = e sin E, |e sin E| < 1).
    assert abs(E - M) < 1.0


@PROPERTY
@given(M=mean_anomaly, e=eccentricity)
def test_mean_eccentric_mean_round_trip(M, e):
    back = float(mean_from_eccentric(eccentric_from_mean(M, e), e))
    assert back == pytest.approx(M, abs=1e-12)


@PROPERTY
@given(M=mean_anomaly, e=eccentricity)
def test_mean_true_mean_round_trip(M, e):
    nu = float(true_from_mean(M, e))
    # Same revolution as M (the docstrings' contract), not just the same angle modulo 2 pi.
    assert abs(nu - M) < np.pi
    back = float(mean_from_true(nu, e))
    # dM/dnu <= 1 / dnu/dM: rounding of nu (~eps |nu|) maps to at most the same in M, plus
    # the eccentric-anomaly step, whose sensitivity sqrt((1+e)/(1-e)) <= 14.1 at e = 0.99.
    tol = 1e-12 + 64 * EPS * (1 + abs(M)) * np.sqrt((1 + e) / (1 - e))
    assert back == pytest.approx(M, abs=tol)


@PROPERTY
@given(nu=mean_anomaly, e=eccentricity)
def test_true_mean_true_round_trip(nu, e):
    M = float(mean_from_true(nu, e))
    assert abs(M - nu) < np.pi
    back = float(true_from_mean(M, e))
    # The Kepler solve leaves |dE| ~ 1e-14 and rounding ~eps |M|; they reach nu amplified by
    # dnu/dM (up to ~2800 at periapsis for e = 0.99), hence the conditioned tolerance.
    tol = (1e-13 + 16 * EPS * (1 + abs(nu))) * dnu_dM(nu, e) * 4
    assert back == pytest.approx(nu, abs=tol)


@PROPERTY
@given(E=mean_anomaly, e=eccentricity)
def test_eccentric_true_eccentric_round_trip(E, e):
    nu = float(true_from_eccentric(E, e))
    assert abs(nu - E) < np.pi
    # Both half-angle maps have sensitivity at most sqrt((1+e)/(1-e)) <= 14.1.
    tol = 64 * EPS * (1 + abs(E)) * (1 + e) / (1 - e)
    assert float(eccentric_from_true(nu, e)) == pytest.approx(E, abs=tol)


@PROPERTY
@given(M=mean_anomaly)
def test_circular_identity(M):
    """e = 0: mean, eccentric and true anomalies coincide, in every revolution."""
    assert float(eccentric_from_mean(M, 0.0)) == pytest.approx(M, abs=1e-13)
    assert float(true_from_mean(M, 0.0)) == pytest.approx(M, abs=1e-13)
    assert float(mean_from_true(M, 0.0)) == pytest.approx(M, abs=1e-13)
    assert float(true_from_eccentric(M, 0.0)) == pytest.approx(M, abs=1e-13)


def test_vectorised_matches_scalar():
    M = np.linspace(-20.0, 20.0, 41)
    e = np.linspace(0.0, 0.98, 41)
    E = eccentric_from_mean(M, e)
    assert E.shape == M.shape
    for k in range(M.size):
        assert E[k] == pytest.approx(float(eccentric_from_mean(M[k], e[k])), abs=1e-13)
    nu = true_from_mean(M, 0.3)
    assert nu.shape == M.shape
    np.testing.assert_allclose(mean_from_true(nu, 0.3), M, atol=1e-12)


@pytest.mark.parametrize(
    "M", [0.0, 1e-12, -1e-12, 1e-8, 1e-6, -1e-4, 1e-3, 0.05, -0.05, 2 * np.pi, -2 * np.pi]
)
def test_high_eccentricity_near_periapsis(M):
    e = 0.98
    E = float(eccentric_from_mean(M, e))
    assert kepler_residual(E, e, M) < 1e-12
    Mr = (M + np.pi) % (2 * np.pi) - np.pi
    if Mr == 0.0:
        assert E == pytest.approx(M, abs=1e-12)
        return
    # Near periapsis E - e sin E ~ (1 - e) E + e E^3 / 6: E has the sign of M and
    # |E - turns| <= |Mr| / (1 - e) (the cubic only makes E smaller than the linear guess).
    turns = M - Mr
    assert np.sign(E - turns) == np.sign(Mr)
    assert abs(E - turns) <= abs(Mr) / (1 - e) * (1 + 1e-9)
    if 0 < abs(Mr) <= 1e-8:
        # Cubic term (e E^3/6)/((1-e) E) ~ 1e-13 relative: linear solution to 1e-9 relative.
        assert E - turns == pytest.approx(Mr / (1 - e), rel=1e-9)


@pytest.mark.parametrize("dM", [0.0, 1e-12, 1e-8, 1e-4, 1e-2, 0.3])
@pytest.mark.parametrize("side", [1.0, -1.0])
def test_high_eccentricity_near_apoapsis(dM, side):
    e = 0.98
    M = side * (np.pi - dM)
    E = float(eccentric_from_mean(M, e))
    assert kepler_residual(E, e, M) < 1e-12
    # Near apoapsis (E = pi - d): M = pi - (1 + e) d + O(d^3), so d ~ dM / (1 + e).
    d = np.pi - abs(E)
    if dM <= 1e-4:
        assert d == pytest.approx(dM / (1 + e), rel=1e-6, abs=1e-15)
    assert np.sign(E) == side or E == pytest.approx(side * np.pi, abs=1e-15)
    nu = float(true_from_mean(M, e))
    assert float(mean_from_true(nu, e)) == pytest.approx(M, abs=1e-12)


def test_kepler_monotone_in_mean_anomaly():
    """E(M) is strictly increasing: a solver that jumps a branch breaks this."""
    for e in (0.0, 0.5, 0.8, 0.95, 0.98):
        M = np.linspace(-3 * np.pi, 3 * np.pi, 2001)
        E = eccentric_from_mean(M, e)
        assert np.all(np.diff(E) > 0)
