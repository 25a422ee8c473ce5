"""Gauss's equations for impulses (Sengupta 2003 Eq. 2.21) against finite differences of the
osculating elements of ECI states under a small dv (``elements_from_eci``)."""

from __future__ import annotations

import numpy as np
import pytest

from formation_guidance.constants import MU_EARTH
from formation_guidance.elements import OrbitalElements, eci_from_elements, elements_from_eci
from formation_guidance.gauss import apply_impulse_mean, dcm_rtn_eci, gauss_matrix_classical

CASES = [
    OrbitalElements(7.1e6, 0.005, np.radians(70.0), 0.3, 0.4, 0.0),
    OrbitalElements(7.1e6, 0.05, np.radians(50.0), 1.0, 2.0, 2.5),
    OrbitalElements(4.20957e7, 0.8182, np.radians(50.0), 0.0, 0.0, np.radians(11.76)),
    OrbitalElements(2.6e7, 0.6, np.radians(63.0), 4.0, 5.0, 4.0),
]


def _diff(a: OrbitalElements, b: OrbitalElements) -> np.ndarray:
    d = a.as_array() - b.as_array()
    d[2:] = (d[2:] + np.pi) % (2 * np.pi) - np.pi
    return d


@pytest.mark.parametrize("el", CASES)
def test_gauss_matrix_matches_finite_differences_of_eci_elements(el):
    """Central differences over +-h m/s along each RTN axis: the columns of G to O(h^2)."""
    r, v = eci_from_elements(el, MU_EARTH)
    C = dcm_rtn_eci(r, v)
    G = gauss_matrix_classical(el)
    h = 1e-3
    fd = np.empty((6, 3))
    for k in range(3):
        dv = h * C[k]
        plus = elements_from_eci(r, v + dv, MU_EARTH)
        minus = elements_from_eci(r, v - dv, MU_EARTH)
        fd[:, k] = _diff(plus, minus) / (2 * h)
    scale = np.max(np.abs(G), axis=1, keepdims=True)
    np.testing.assert_allclose(G / scale, fd / scale, atol=1e-6)


def test_apply_impulse_mean_is_first_order_in_dv():
    """el + G dv against the exact elements after the impulse: the error falls as |dv|^2."""
    el = CASES[1]
    r, v = eci_from_elements(el, MU_EARTH)
    C = dcm_rtn_eci(r, v)
    d_rtn = np.array([0.3, -0.5, 0.8])
    errs = []
    for s in (1e-1, 1e-2):
        exact = elements_from_eci(r, v + C.T @ (s * d_rtn), MU_EARTH)
        errs.append(np.max(np.abs(_diff(apply_impulse_mean(el, s * d_rtn), exact))[1:]))
    assert errs[1] < errs[0] / 50


@pytest.mark.parametrize("el", CASES)
def test_apply_impulse_kepler_is_the_exact_jump_and_agrees_with_gauss_to_first_order(el):
    from formation_guidance.gauss import apply_impulse_kepler

    r, v = eci_from_elements(el, MU_EARTH)
    d_rtn = np.array([0.3, -0.5, 0.8])
    exact = elements_from_eci(r, v + dcm_rtn_eci(r, v).T @ d_rtn, MU_EARTH)
    got = apply_impulse_kepler(el, d_rtn)
    np.testing.assert_allclose(_diff(got, exact), 0.0, atol=1e-9)
    assert abs(got.M_rad - el.M_rad) < np.pi  # the revolution of el is kept
    small = 1e-3 * d_rtn
    lin = _diff(apply_impulse_mean(el, small), el)
    np.testing.assert_allclose(
        _diff(apply_impulse_kepler(el, small), el), lin, rtol=1e-3, atol=1e-12
    )


def test_apply_impulse_osculating_differs_from_the_mean_state_jump_by_order_j2():
    """The physical jump (dv on the Brouwer osculating state) against the mean-state jump:
    the same to ~J2 of the jump, not identical (the thesis's model is an approximation)."""
    from formation_guidance.gauss import apply_impulse_kepler, apply_impulse_osculating

    el = CASES[1]
    dv = np.array([0.3, -0.5, 0.8])
    jump = _diff(apply_impulse_kepler(el, dv), el)
    gap = _diff(apply_impulse_osculating(el, dv), el) - jump
    rel = np.abs(gap[:4]) / np.abs(jump[:4]).clip(1e-12)
    assert np.all(rel < 2e-2) and np.max(rel) > 1e-5
