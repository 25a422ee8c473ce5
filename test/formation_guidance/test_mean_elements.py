"""Brouwer mean elements: the exact inverse of the first-order map."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from formation_guidance.elements import OrbitalElements, eci_from_elements, elements_from_eci
from formation_guidance.mean_elements import (
    CRITICAL_MARGIN,
    J2_EARTH,
    MeanElementsError,
    _brouwer_map,
    eci_from_mean_elements,
    mean_elements_from_eci,
    mean_from_osculating,
    osculating_from_mean,
)

TWO_PI = 2 * math.pi
RE = 6378137.0


def wrap(x: float) -> float:
    return (x + math.pi) % TWO_PI - math.pi


def nonsingular(el: OrbitalElements) -> np.ndarray:
    """(a, e-vector, node vector scaled by tan(i/2), mean longitude): compares at e, i -> 0."""
    lp = el.argp_rad + el.raan_rad
    t = math.tan(el.i_rad / 2)
    return np.array(
        [
            el.e * math.cos(lp),
            el.e * math.sin(lp),
            t * math.cos(el.raan_rad),
            t * math.sin(el.raan_rad),
        ]
    )


def test_vadali_example_2_mean_elements_to_the_printed_digits():
    # Vadali 1999 Example 2: a0 = 8876.786 km, e0 = 0.1781, i0 = 1.49589 (exact inputs).
    r, v = np.array([7300e3, 0.0, 0.0]), np.array([0.0, 600.0, 8000.0])
    m = mean_elements_from_eci(r, v)
    assert abs(m.a_m - 8876786.0) < 1.0
    assert abs(m.e - 0.1781) < 1e-4
    assert abs(m.i_rad - 1.49589) < 1e-5
    # The one-shot inverse (sign of J2 flipped) is 3.4 m off: the iteration is what gets there.
    one_shot = _brouwer_map(elements_from_eci(r, v), J2_EARTH, RE, -1.0)
    assert abs(one_shot.a_m - 8876786.0) > 3.0


def test_inverse_reproduces_the_osculating_state():
    r, v = np.array([5883739.7, 2274250.9, 2524067.2]), np.array([-3927.3, 4546.9, 5053.3])
    mean = mean_elements_from_eci(r, v)
    r2, v2 = eci_from_mean_elements(mean)
    assert np.max(np.abs(r2 - r)) < 1e-4
    assert np.max(np.abs(v2 - v)) < 1e-7
    # Vadali 1999 Example 1 prints a = 7152.9917 km, e = .0499, i = 0.8377, w = 0.5237; its
    # velocity has 0.1 m/s digits, which move a by up to ~170 m, so a is checked to 200 m.
    assert abs(mean.a_m - 7152991.7) < 200.0
    assert abs(mean.e - 0.0499) < 2e-4
    assert abs(mean.i_rad - 0.8377) < 1e-4
    assert abs(mean.argp_rad - 0.5237) < 2e-3


@st.composite
def mean_orbits(draw) -> OrbitalElements:
    a = draw(st.floats(6.7e6, 4.5e7))
    e_max = min(0.85, 1.0 - 6.6e6 / a)
    e = draw(st.one_of(st.just(0.0), st.floats(0.0, e_max)))
    i = draw(st.one_of(st.just(0.0), st.floats(0.0, math.radians(175))))
    assume(abs(1 - 5 * math.cos(i) ** 2) >= CRITICAL_MARGIN)
    angle = st.floats(0.0, TWO_PI, exclude_max=True)
    return OrbitalElements(a, e, i, draw(angle), draw(angle), draw(angle))


@settings(max_examples=150, deadline=None)
@given(m=mean_orbits())
def test_round_trip_mean_osculating_mean_to_a_millimetre(m):
    back = mean_from_osculating(osculating_from_mean(m))
    assert abs(back.a_m - m.a_m) < 1e-3
    np.testing.assert_allclose(nonsingular(back), nonsingular(m), atol=1e-10)
    lam = m.M_rad + m.argp_rad + m.raan_rad
    assert abs(wrap(back.M_rad + back.argp_rad + back.raan_rad - lam)) < 1e-10


@pytest.mark.parametrize("e, i", [(0.0, 1.2), (1e-9, 1.2), (0.01, 0.0), (0.0, 0.0), (0.3, 1e-8)])
def test_circular_and_equatorial_orbits_converge(e, i):
    m = OrbitalElements(7000e3, e, i, 0.3, 1.0, 2.0)
    osc = osculating_from_mean(m)
    back = mean_from_osculating(osc)
    assert np.all(np.isfinite(back.as_array()))
    assert abs(back.a_m - m.a_m) < 1e-3
    np.testing.assert_allclose(nonsingular(back), nonsingular(m), atol=1e-10)


def test_state_is_continuous_as_e_and_i_go_to_zero():
    # Same mean argument of latitude, different perigee: at e -> 0 the state may not depend
    # on how u is split between w and M (likewise W and w at i -> 0).
    for w in (0.0, 1.0, 2.5):
        x = np.concatenate(
            eci_from_mean_elements(OrbitalElements(7e6, 1e-10, 1.0, 0.3, w, 0.7 - w))
        )
        x0 = np.concatenate(eci_from_mean_elements(OrbitalElements(7e6, 0.0, 1.0, 0.3, 0.0, 0.7)))
        assert np.max(np.abs(x[:3] - x0[:3])) < 1e-2
        y = np.concatenate(
            eci_from_mean_elements(OrbitalElements(7e6, 0.01, 1e-10, w, 0.5 - w, 0.7))
        )
        y0 = np.concatenate(eci_from_mean_elements(OrbitalElements(7e6, 0.01, 0.0, 0.0, 0.5, 0.7)))
        assert np.max(np.abs(y[:3] - y0[:3])) < 1e-2


def test_critical_inclination_is_refused_with_a_fallback():
    i_crit = math.acos(math.sqrt(0.2))
    m = OrbitalElements(7500e3, 0.01, i_crit + 1e-3, 0.1, 0.2, 0.3)
    with pytest.raises(MeanElementsError, match="critical inclination"):
        osculating_from_mean(m)
    r, v = eci_from_elements(m)
    with pytest.raises(MeanElementsError, match=r"63\.4"):
        mean_elements_from_eci(r, v)
    # The documented fallback: short-period terms only, regular there, still exact inverses.
    back = mean_from_osculating(osculating_from_mean(m, long_period=False), long_period=False)
    assert abs(back.a_m - m.a_m) < 1e-3
    # Just outside the margin the long-period map works and inverts.
    i_out = math.acos(math.sqrt((1 - 1.01 * CRITICAL_MARGIN) / 5))
    m2 = OrbitalElements(7500e3, 0.01, i_out, 0.1, 0.2, 0.3)
    assert abs(mean_from_osculating(osculating_from_mean(m2)).a_m - m2.a_m) < 1e-3


@pytest.mark.parametrize(
    "el",
    [
        OrbitalElements(7e6, 1.2, 1.0, 0, 0, 0),
        OrbitalElements(-7e6, 0.1, 1.0, 0, 0, 0),
        OrbitalElements(7e6, 0.1, float("nan"), 0, 0, 0),
        OrbitalElements(7e6, 0.1, math.radians(179.95), 0, 0, 0),
    ],
)
def test_bad_elements_raise_not_nan(el):
    with pytest.raises(MeanElementsError):
        mean_from_osculating(el)
    with pytest.raises(MeanElementsError):
        osculating_from_mean(el)


def test_bounded_iterations_raise_when_not_converged():
    osc = elements_from_eci(np.array([7300e3, 0.0, 0.0]), np.array([0.0, 600.0, 8000.0]))
    with pytest.raises(MeanElementsError, match="did not converge in 1 steps"):
        mean_from_osculating(osc, max_iter=1)
    assert mean_from_osculating(osc, max_iter=8).a_m == pytest.approx(8876786.08, abs=0.01)


def test_no_j2_is_the_identity():
    osc = OrbitalElements(7e6, 0.01, 1.0, 0.1, 0.2, 0.3)
    assert mean_from_osculating(osc, j2=0.0) == osc


def test_j3_long_period_terms_keep_the_mean_eccentricity_vector_on_the_j2_motion():
    """Under J2 + J3 the mean e-vector has a J3 long-period drift (~5e-5 per day here); the
    J3 terms take it out. Reference: the same mean elements flown under J2 alone, so the
    J2-squared secular errors of both cancel."""
    from formation_guidance.constants import J_ZONAL
    from formation_guidance.gravity import GravityModel
    from formation_guidance.propagator import propagate

    j3 = J_ZONAL[3]
    m0 = OrbitalElements(7000e3, 0.01, math.radians(50), 0.3, 0.0, 0.0)
    t = np.linspace(0.0, 15 * m0.period_s(), 61)

    def evec(x: np.ndarray, j3_map: float) -> np.ndarray:
        m = mean_elements_from_eci(x[:3], x[3:], j3=j3_map)
        return m.e * np.array([math.cos(m.argp_rad), math.sin(m.argp_rad)])

    def track(zonals: dict, j3_map: float) -> np.ndarray:
        x0 = np.concatenate(eci_from_mean_elements(m0, j3=j3_map))
        tr = propagate(x0, 0.0, t[-1], GravityModel(zonals=zonals), t_eval=t)
        return np.array([evec(s[0], j3_map) for s in tr.states])

    ref = track({2: J2_EARTH}, 0.0)
    err_j2 = np.abs(track({2: J2_EARTH, 3: j3}, 0.0) - ref).max()
    err_j3 = np.abs(track({2: J2_EARTH, 3: j3}, j3) - ref).max()
    assert err_j2 > 2e-5
    assert err_j3 < err_j2 / 10


@pytest.mark.parametrize("e, i", [(0.0, 1.0), (0.01, 0.0), (0.2, 2.5)])
def test_j3_map_round_trips_and_is_regular_at_e_and_i_zero(e, i):
    from formation_guidance.constants import J_ZONAL

    m = OrbitalElements(7200e3, e, i, 0.4, 1.1, 2.2)
    osc = osculating_from_mean(m, j3=J_ZONAL[3])
    assert np.all(np.isfinite(osc.as_array()))
    back = mean_from_osculating(osc, j3=J_ZONAL[3])
    assert abs(back.a_m - m.a_m) < 1e-3
    np.testing.assert_allclose(nonsingular(back), nonsingular(m), atol=1e-10)
