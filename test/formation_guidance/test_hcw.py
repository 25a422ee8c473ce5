"""HCW system matrix, STM and two-impulse solve (formation_guidance.hcw)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from formation_guidance.errors import PlanningError
from formation_guidance.hcw import hcw_stm, hcw_system_matrix, solve_two_impulse

PROPERTY = settings(max_examples=100, deadline=None)
N = 1.0794e-3  # rad/s, CanX-4&5 chief (a ~ 7.1e6 m)
PERIOD = 2 * np.pi / N


def scaled(phi: np.ndarray, n: float) -> np.ndarray:
    """Phi in units of (m, m/n): all entries O(1 + n |dt|), so one tolerance fits all."""
    D = np.diag([1, 1, 1, n, n, n])
    return np.linalg.solve(D, phi @ D)


def test_system_matrix_is_hcw():
    """Eyer & Damaren 2009 Eq. 1: xdd = 3n^2 x + 2n yd, ydd = -2n xd, zdd = -n^2 z."""
    A = hcw_system_matrix(N)
    x = np.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    xd = A @ x
    np.testing.assert_array_equal(xd[:3], x[3:])
    assert xd[3] == pytest.approx(3 * N**2 * 1.0 + 2 * N * 0.2, rel=1e-15)
    assert xd[4] == pytest.approx(-2 * N * 0.1, rel=1e-15)
    assert xd[5] == pytest.approx(-(N**2) * 3.0, rel=1e-15)


@pytest.mark.parametrize(
    "dt",
    [
        0.0,
        1.0,
        -1.0,
        10.0,
        300.0,
        -777.7,
        0.25 * PERIOD,
        0.5 * PERIOD,
        PERIOD,
        -PERIOD,
        3 * PERIOD,
        7.3 * PERIOD,
        -4.6 * PERIOD,
    ],
)
@pytest.mark.parametrize("n", [N, 6.3e-4, 1.2e-3])
def test_stm_equals_matrix_exponential(n, dt):
    expected = scipy.linalg.expm(hcw_system_matrix(n) * dt)
    # Scaled entries grow like 6 n dt (the along-track drift); expm and the closed form
    # each round at ~1e-15 of that, so 1e-11 of (1 + n |dt|) leaves room for expm's
    # scaling-and-squaring error at many periods and still catches any wrong term.
    tol = 1e-11 * (1 + n * abs(dt))
    np.testing.assert_allclose(scaled(hcw_stm(n, dt), n), scaled(expected, n), rtol=0, atol=tol)


def test_stm_identity_and_ode():
    np.testing.assert_array_equal(hcw_stm(N, 0.0), np.eye(6))
    # d Phi / dt = A Phi by central difference with h = 0.01 s: truncation h^2 n^3 ~ 1e-13,
    # rounding eps (1 + 6 n |t|) / (2 h) ~ 1e-14 (1 + n |t|); entries are ~n ~ 1e-3 /s.
    A = hcw_system_matrix(N)
    h = 0.01
    for t in (0.0, 1234.0, -3000.0):
        d = (hcw_stm(N, t + h) - hcw_stm(N, t - h)) / (2 * h)
        np.testing.assert_allclose(
            scaled(d, N), scaled(A @ hcw_stm(N, t), N), rtol=0, atol=1e-11 * (1 + N * abs(t))
        )


times = st.floats(-3 * PERIOD, 3 * PERIOD, allow_nan=False)


@PROPERTY
@given(a=times, b=times)
def test_stm_semigroup(a, b):
    tol = 1e-12 * (1 + N * (abs(a) + abs(b))) ** 2
    np.testing.assert_allclose(
        scaled(hcw_stm(N, a + b), N),
        scaled(hcw_stm(N, a) @ hcw_stm(N, b), N),
        rtol=0,
        atol=tol,
    )


@PROPERTY
@given(dt=times)
def test_stm_inverse_is_backwards_stm(dt):
    inv = np.linalg.inv(hcw_stm(N, dt))
    tol = 1e-12 * (1 + N * abs(dt)) ** 2
    np.testing.assert_allclose(scaled(hcw_stm(N, -dt), N), scaled(inv, N), rtol=0, atol=tol)
    # det Phi = exp(trace(A) dt) = 1.
    assert np.linalg.det(hcw_stm(N, dt)) == pytest.approx(1.0, abs=1e-12 * (1 + N * abs(dt)))


pos = st.floats(-2e3 / np.sqrt(3), 2e3 / np.sqrt(3))
vel = st.floats(-2.0 / np.sqrt(3), 2.0 / np.sqrt(3))
rel_state = st.tuples(pos, pos, pos, vel, vel, vel).map(np.array)


@PROPERTY
@given(
    x0=rel_state,
    x_target=rel_state,
    t1=st.floats(0.0, PERIOD),
    t2=st.floats(0.0, PERIOD),
    extra=st.floats(0.0, 0.5 * PERIOD),
)
def test_two_impulse_reaches_target(x0, x_target, t1, t2, extra):
    t1, t2 = min(t1, t2), max(t1, t2)
    # [B1 B2] is singular when sin(n (t2 - t1)) = 0 (out-of-plane) or n (t2 - t1) = 2 pi k
    # (in-plane); keep away from those ridges so the solve is well conditioned.
    assume(abs(np.sin(N * (t2 - t1))) > 0.05)
    t0, tf = 0.0, t2 + extra
    dv1, dv2 = solve_two_impulse(N, x0, x_target, t0, t1, t2, tf)
    x = hcw_stm(N, t1 - t0) @ x0
    x[3:] += dv1
    x = hcw_stm(N, t2 - t1) @ x
    x[3:] += dv2
    x = hcw_stm(N, tf - t2) @ x
    # Compare in (m, m/n) units; 1e-9 relative to the size of the states involved (the
    # solve's condition number stays below ~1e4 here, times eps ~ 1e-12).
    D = np.array([1, 1, 1, 1 / N, 1 / N, 1 / N])
    scale = max(np.max(np.abs(x0 * D)), np.max(np.abs(x_target * D)), 1.0)
    np.testing.assert_allclose(x * D, x_target * D, rtol=0, atol=1e-9 * scale)


def test_two_impulse_known_case_in_plane_only():
    """ATO 1000 m -> 500 m (Eyer & Damaren 2009 Table 1 geometry): no out-of-plane dv."""
    x0 = np.array([0.0, 1000.0, 0.0, 0.0, 0.0, 0.0])
    xt = np.array([0.0, 500.0, 0.0, 0.0, 0.0, 0.0])
    dv1, dv2 = solve_two_impulse(N, x0, xt, 0.0, 4.35, 4768.73, PERIOD)
    assert dv1[2] == 0.0 and dv2[2] == 0.0
    # Total dv of the order of Eyer & Damaren's ~0.09 m/s for this transfer.
    assert 0.01 < np.linalg.norm(dv1) + np.linalg.norm(dv2) < 0.5


@pytest.mark.parametrize("t", [0.0, 100.0, 0.5 * PERIOD])
def test_two_impulse_rejects_equal_times(t):
    x0 = np.array([0.0, 1000.0, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(PlanningError, match="singular"):
        solve_two_impulse(N, x0, np.zeros(6), 0.0, t, t, PERIOD)


def test_two_impulse_rejects_whole_period_apart():
    x0 = np.array([0.0, 1000.0, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(PlanningError):
        solve_two_impulse(N, x0, np.zeros(6), 0.0, 10.0, 10.0 + PERIOD, 2 * PERIOD)
