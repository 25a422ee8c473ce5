"""The chief's LVLH frame and relative states (formation_guidance.frames)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_guidance.constants import R_EARTH
from formation_guidance.elements import OrbitalElements, eci_from_elements
from formation_guidance.frames import (
    dcm_lvlh_eci,
    eci_from_lvlh,
    lvlh_angular_velocity,
    lvlh_from_eci,
)
from formation_guidance.gravity import GravityModel, gravity_accel
from formation_guidance.propagator import propagate

PROPERTY = settings(max_examples=60, deadline=None)
J2_MODEL = GravityModel.with_degrees([2])


@st.composite
def chief_states(draw) -> tuple[np.ndarray, np.ndarray]:
    a = draw(st.floats(6.7e6, 4.2e7))
    e = draw(st.floats(0.0, min(0.8, 1.0 - (R_EARTH + 200e3) / a)))
    i = draw(st.floats(0.01, np.pi - 0.01))
    ang = st.floats(0.0, 2 * np.pi)
    return eci_from_elements(OrbitalElements(a, e, i, draw(ang), draw(ang), draw(ang)))


vec_m = st.lists(st.floats(-5e3, 5e3), min_size=3, max_size=3).map(np.array)
vec_mps = st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3).map(np.array)
with_accel = st.booleans()


@PROPERTY
@given(chief=chief_states())
def test_dcm_is_rotation_with_x_radial_z_normal(chief):
    r, v = chief
    C = dcm_lvlh_eci(r, v)
    np.testing.assert_allclose(C @ C.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(C) == pytest.approx(1.0, abs=1e-14)
    h = np.cross(r, v)
    np.testing.assert_allclose(C[0], r / np.linalg.norm(r), atol=1e-15)
    np.testing.assert_allclose(C[2], h / np.linalg.norm(h), atol=1e-15)
    # y along-track: positive component of the velocity.
    assert C[1] @ v > 0
    # In LVLH the chief sits on +x and its velocity has no normal component.
    np.testing.assert_allclose(C @ r, [np.linalg.norm(r), 0, 0], atol=1e-8)
    assert abs((C @ v)[2]) < 1e-12 * np.linalg.norm(v)


@PROPERTY
@given(chief=chief_states(), rho=vec_m, rho_dot=vec_mps, use_a=with_accel)
def test_lvlh_eci_exact_inverse_both_ways(chief, rho, rho_dot, use_a):
    r_c, v_c = chief
    a_c = gravity_accel(r_c, GravityModel()) if use_a else None
    r_d, v_d = eci_from_lvlh(r_c, v_c, rho, rho_dot, a_c)
    rho2, rho_dot2 = lvlh_from_eci(r_c, v_c, r_d, v_d, a_c)
    # Positions ~ |r_c| (up to 4e7 m) are rounded at ~eps |r_c| ~ 1e-8 m before the
    # difference is taken, so 1e-7 m and 1e-10 m/s are the rounding floor with margin.
    np.testing.assert_allclose(rho2, rho, atol=1e-7)
    np.testing.assert_allclose(rho_dot2, rho_dot, atol=1e-10)
    # ... and ECI -> LVLH -> ECI.
    r_d3, v_d3 = eci_from_lvlh(r_c, v_c, rho2, rho_dot2, a_c)
    np.testing.assert_allclose(r_d3, r_d, atol=1e-7)
    np.testing.assert_allclose(v_d3, v_d, atol=1e-10)


@PROPERTY
@given(chief=chief_states(), rho=vec_m, use_a=with_accel)
def test_rigidly_co_rotating_deputy_has_zero_relative_velocity(chief, rho, use_a):
    r_c, v_c = chief
    a_c = gravity_accel(r_c, GravityModel()) if use_a else None
    C = dcm_lvlh_eci(r_c, v_c)
    # Independent omega: Sengupta 2003 Eq 3.4, omega = (r a_n / h) x_hat + (h / r^2) z_hat.
    h_vec = np.cross(r_c, v_c)
    h, rn = np.linalg.norm(h_vec), np.linalg.norm(r_c)
    a_n = 0.0 if a_c is None else a_c @ (h_vec / h)
    omega = np.array([rn * a_n / h, 0.0, h / rn**2])
    # a_n = a_c . h_hat cancels ~8 m/s^2 down to <~1e-2 m/s^2: its rounding (~eps |a_c|)
    # gives an absolute error ~ r eps |a_c| / h ~ 1e-18 rad/s in omega_x, 1e-14 |omega| here.
    np.testing.assert_allclose(
        lvlh_angular_velocity(r_c, v_c, a_c), omega, rtol=1e-13, atol=1e-14 * omega[2]
    )
    r_d = r_c + C.T @ rho
    v_d = v_c + C.T @ np.cross(omega, rho)
    rho2, rho_dot = lvlh_from_eci(r_c, v_c, r_d, v_d, a_c)
    np.testing.assert_allclose(rho2, rho, atol=1e-7)
    # |omega x rho| ~ 1e-3 * 5e3 = 5 m/s; rounding of v_c (~1e4 m/s) gives ~2e-12 m/s.
    np.testing.assert_allclose(rho_dot, 0.0, atol=1e-10)


@PROPERTY
@given(chief=chief_states(), data=st.data(), use_a=with_accel)
def test_vectorised_form_matches_rows(chief, data, use_a):
    r_c, v_c = chief
    a_c = gravity_accel(r_c, GravityModel()) if use_a else None
    n = data.draw(st.integers(1, 5))
    rho = np.array([data.draw(vec_m) for _ in range(n)])
    rho_dot = np.array([data.draw(vec_mps) for _ in range(n)])
    r_d, v_d = eci_from_lvlh(r_c, v_c, rho, rho_dot, a_c)
    assert r_d.shape == v_d.shape == (n, 3)
    rho2, rho_dot2 = lvlh_from_eci(r_c, v_c, r_d, v_d, a_c)
    assert rho2.shape == rho_dot2.shape == (n, 3)
    for k in range(n):
        rk, vk = eci_from_lvlh(r_c, v_c, rho[k], rho_dot[k], a_c)
        np.testing.assert_array_equal(r_d[k], rk)
        np.testing.assert_array_equal(v_d[k], vk)
        pk, pdk = lvlh_from_eci(r_c, v_c, r_d[k], v_d[k], a_c)
        np.testing.assert_allclose(rho2[k], pk, rtol=0, atol=1e-12 * np.linalg.norm(r_c))
        np.testing.assert_allclose(rho_dot2[k], pdk, rtol=0, atol=1e-13)


def _relative_samples(a_c_model: GravityModel | None, t: float, h: float) -> list:
    """(rho, rho_dot) at t - 2h, t - h, t, t + h, t + 2h along a two-body + J2 trajectory."""
    chief = np.concatenate(
        eci_from_elements(OrbitalElements(R_EARTH + 550e3, 0.025, np.radians(97.6), 1.7, 0.3, 0.4))
    )
    r_d, v_d = eci_from_lvlh(chief[:3], chief[3:], [300.0, 1000.0, -800.0], [0.2, -0.5, 0.3])
    traj = propagate(
        np.array([chief, np.concatenate([r_d, v_d])]),
        0.0,
        t + 2 * h,
        J2_MODEL,
        t_eval=t + h * np.arange(-2.0, 3.0),
    )
    rel = []
    for s in traj.states:
        a_c = None if a_c_model is None else gravity_accel(s[0, :3], a_c_model)
        rel.append(lvlh_from_eci(s[0, :3], s[0, 3:], s[1, :3], s[1, 3:], a_c))
    return rel


def test_rho_dot_is_the_time_derivative_of_rho_under_j2():
    """Sengupta 2003 Eq 3.4 with a_c = the chief's J2 gravity: rho_dot = d rho / dt."""
    h = 1.0
    rel = _relative_samples(J2_MODEL, 1500.0, h)
    rho_dot = rel[2][1]
    d1 = (rel[3][0] - rel[1][0]) / (2 * h)  # central difference, error ~ h^2 |d3 rho| / 6
    d2 = (rel[4][0] - rel[0][0]) / (4 * h)  # same with 2h: error four times larger
    # Observed: |d1 - rho_dot| ~ 1.6e-7 m/s and the error scales as h^2 (4x from h to 2h):
    # pure truncation. Richardson (4 d1 - d2) / 3 removes it to O(h^4) ~ 1e-13 m/s; what
    # remains is rounding of the ~7e6 m positions, eps 7e6 / (2h) ~ 1e-9 m/s, times the
    # stencil weights (~5/3) plus the integrator's noise: 1e-8 m/s bounds it with margin.
    richardson = (4 * d1 - d2) / 3
    np.testing.assert_allclose(richardson, rho_dot, rtol=0, atol=1e-8)
    assert np.max(np.abs(d1 - rho_dot)) < 1e-6  # the plain difference, h^2 |d3 rho| / 6
    # Without the chief's acceleration the frame's x rotation (r a_n / h ~ 1e-7 rad/s under
    # J2, times |rho| ~ 1 km) is missed by ~1e-4 m/s: the check is 1e4 times sharper.
    rel_no_a = _relative_samples(None, 1500.0, h)
    assert np.max(np.abs(rel_no_a[2][1] - rho_dot)) > 1e-5
