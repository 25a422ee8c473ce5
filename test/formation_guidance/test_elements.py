"""Classical elements <-> ECI (formation_guidance.elements)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_guidance.constants import MU_EARTH, R_EARTH
from formation_guidance.elements import (
    OrbitalElements,
    dcm_eci_from_perifocal,
    eci_from_elements,
    elements_from_eci,
)

PROPERTY = settings(max_examples=100, deadline=None)
TWO_PI = 2.0 * np.pi
MIN_PERIGEE_M = R_EARTH + 100e3


def wrap_diff(a: float, b: float) -> float:
    """Smallest signed difference a - b of two angles (rad), in [-pi, pi)."""
    return (a - b + np.pi) % TWO_PI - np.pi


@st.composite
def orbits(draw) -> OrbitalElements:
    a = draw(st.floats(6.6e6, 5e7))
    e_max = min(0.95, 1.0 - MIN_PERIGEE_M / a)  # perigee at least 100 km above Re
    e = draw(st.floats(1e-4, e_max)) if e_max > 1e-4 else 1e-4
    i = draw(st.floats(0.01, np.pi - 0.01))
    angle = st.floats(0.0, TWO_PI, exclude_max=True)
    return OrbitalElements(a, e, i, draw(angle), draw(angle), draw(angle))


@st.composite
def eci_states(draw) -> tuple[np.ndarray, np.ndarray]:
    return eci_from_elements(draw(orbits()))


@PROPERTY
@given(el=orbits())
def test_elements_eci_elements_round_trip(el):
    r, v = eci_from_elements(el)
    back = elements_from_eci(r, v)
    # Observed over 3000 random orbits: a to 4e-15 relative, e to 1e-15, RAAN, i and the
    # argument of latitude to 6e-15 rad; bounds sit ~100x above that.
    assert back.a_m == pytest.approx(el.a_m, rel=1e-12)
    assert back.e == pytest.approx(el.e, abs=1e-13)
    assert back.i_rad == pytest.approx(el.i_rad, abs=1e-12)
    for name in ("raan_rad", "argp_rad", "M_rad"):
        value = getattr(back, name)
        assert 0.0 <= value < TWO_PI, name
    assert abs(wrap_diff(back.raan_rad, el.raan_rad)) < 1e-12
    # argp and M are individually ill-conditioned as e -> 0 (rounding of ~1e-16 in the
    # eccentricity vector turns its direction by ~1e-16 / e), but their sum is not.
    angle_tol = 1e-12 + 1e-14 / el.e
    assert abs(wrap_diff(back.argp_rad, el.argp_rad)) < angle_tol
    assert abs(wrap_diff(back.M_rad, el.M_rad)) < angle_tol
    assert abs(wrap_diff(back.argp_rad + back.nu_rad, el.argp_rad + el.nu_rad)) < 1e-12


@PROPERTY
@given(state=eci_states())
def test_eci_elements_eci_round_trip(state):
    r, v = state
    r2, v2 = eci_from_elements(elements_from_eci(r, v))
    np.testing.assert_allclose(r2, r, rtol=0, atol=1e-6 * np.linalg.norm(r))
    np.testing.assert_allclose(v2, v, rtol=0, atol=1e-6 * np.linalg.norm(v))
    # The achieved accuracy is ~1e-12 relative; 1e-6 is the brief's contract, and a wrong
    # angle convention would miss it by orders of magnitude.
    assert np.linalg.norm(r2 - r) < 1e-10 * np.linalg.norm(r)


@PROPERTY
@given(el=orbits())
def test_energy_and_angular_momentum(el):
    r, v = eci_from_elements(el)
    rn = np.linalg.norm(r)
    energy = 0.5 * v @ v - MU_EARTH / rn
    assert energy == pytest.approx(-MU_EARTH / (2 * el.a_m), rel=1e-12)
    h = np.linalg.norm(np.cross(r, v))
    assert h == pytest.approx(np.sqrt(MU_EARTH * el.a_m * (1 - el.e**2)), rel=1e-12)
    # Orbit normal from i and RAAN: h_hat = (sin i sin O, -sin i cos O, cos i).
    h_hat = np.cross(r, v) / h
    expect = [
        np.sin(el.i_rad) * np.sin(el.raan_rad),
        -np.sin(el.i_rad) * np.cos(el.raan_rad),
        np.cos(el.i_rad),
    ]
    np.testing.assert_allclose(h_hat, expect, atol=1e-12)
    # Radius from the conic equation r = p / (1 + e cos nu).
    p = el.a_m * (1 - el.e**2)
    assert rn == pytest.approx(p / (1 + el.e * np.cos(el.nu_rad)), rel=1e-12)


@PROPERTY
@given(i=st.floats(0.0, np.pi), raan=st.floats(0.0, TWO_PI), argp=st.floats(0.0, TWO_PI))
def test_perifocal_dcm_is_a_rotation(i, raan, argp):
    R = dcm_eci_from_perifocal(i, raan, argp)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)


def test_periapsis_of_known_orbit():
    """At M = 0, argp = 0, RAAN = 0 the deputy is at perigee on the ECI x axis."""
    el = OrbitalElements(7e6, 0.1, 0.3, 0.0, 0.0, 0.0)
    r, v = eci_from_elements(el)
    np.testing.assert_allclose(r, [7e6 * 0.9, 0.0, 0.0], atol=1e-6)
    vp = np.sqrt(MU_EARTH / (7e6 * (1 - 0.01))) * 1.1
    np.testing.assert_allclose(v, [0.0, vp * np.cos(0.3), vp * np.sin(0.3)], atol=1e-9)


@pytest.mark.parametrize("argp", [0.0, 0.7, 4.0])
@pytest.mark.parametrize("M", [0.0, 1.0, 5.5])
def test_circular_convention(argp, M):
    """e = 0: argp = 0 and M is the argument of latitude argp + nu."""
    el = OrbitalElements(7.2e6, 0.0, 1.2, 2.0, argp, M)
    back = elements_from_eci(*eci_from_elements(el))
    assert back.e < 1e-11
    assert back.argp_rad == 0.0
    assert back.raan_rad == pytest.approx(2.0, abs=1e-12)
    assert abs(wrap_diff(back.M_rad, argp + M)) < 1e-12
    assert 0.0 <= back.M_rad < TWO_PI


@pytest.mark.parametrize("raan, argp", [(0.0, 0.0), (1.0, 2.0), (5.0, 3.0)])
def test_equatorial_convention(raan, argp):
    """i = 0: RAAN = 0 and argp is the longitude of periapsis, measured from the x axis."""
    el = OrbitalElements(8e6, 0.2, 0.0, raan, argp, 0.8)
    back = elements_from_eci(*eci_from_elements(el))
    assert back.i_rad == 0.0
    assert back.raan_rad == 0.0
    assert abs(wrap_diff(back.argp_rad, raan + argp)) < 1e-12
    assert back.M_rad == pytest.approx(0.8, abs=1e-12)
    # Periapsis direction really is at angle argp from the x axis.
    rp, _ = eci_from_elements(OrbitalElements(8e6, 0.2, 0.0, 0.0, back.argp_rad, 0.0))
    assert np.arctan2(rp[1], rp[0]) % TWO_PI == pytest.approx(back.argp_rad, abs=1e-12)


def test_circular_equatorial_convention():
    """Both: RAAN = argp = 0 and M is the true longitude from the x axis."""
    el = OrbitalElements(7e6, 0.0, 0.0, 1.0, 2.0, 0.5)
    r, v = eci_from_elements(el)
    back = elements_from_eci(r, v)
    assert (back.raan_rad, back.argp_rad) == (0.0, 0.0)
    assert back.M_rad == pytest.approx(3.5, abs=1e-12)
    assert np.arctan2(r[1], r[0]) % TWO_PI == pytest.approx(3.5, abs=1e-12)


def test_retrograde_equatorial_round_trips_state():
    """i = pi is degenerate too; whatever angles it reports must rebuild the same state."""
    r, v = eci_from_elements(OrbitalElements(8e6, 0.2, np.pi, 1.0, 2.0, 0.8))
    back = elements_from_eci(r, v)
    assert back.i_rad == pytest.approx(np.pi, abs=1e-12)
    assert back.raan_rad == 0.0
    r2, v2 = eci_from_elements(back)
    np.testing.assert_allclose(r2, r, atol=1e-6)
    np.testing.assert_allclose(v2, v, atol=1e-9)


def test_orbital_element_helpers():
    el = OrbitalElements(7e6, 0.1, 0.3, 0.2, 0.1, 1.0)
    n = np.sqrt(MU_EARTH / 7e6**3)
    assert el.mean_motion() == pytest.approx(n, rel=1e-15)
    assert el.period_s() == pytest.approx(TWO_PI / n, rel=1e-15)
    np.testing.assert_array_equal(el.as_array(), [7e6, 0.1, 0.3, 0.2, 0.1, 1.0])
