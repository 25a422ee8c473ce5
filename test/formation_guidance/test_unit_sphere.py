"""Sengupta 2003 unit-sphere model (Eqs 3.31-3.43), its true-anomaly form (Ch. 4) and the
geometric model (Eq. 3.17): printed equations against each other and against Eq. 3.31's
matrix product, exactness against two-body motion, accuracy against the propagator."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_guidance.constants import J_ZONAL, MU_EARTH, R_EARTH
from formation_guidance.elements import OrbitalElements, eci_from_elements
from formation_guidance.formation_design import add_differences, pco_element_differences
from formation_guidance.frames import (
    dcm_from_euler_parameters,
    dcm_lvlh_eci,
    euler_parameters_313,
    lvlh_from_eci,
    relative_state,
)
from formation_guidance.gravity import GravityModel
from formation_guidance.mean_elements import eci_from_mean_elements, mean_rates
from formation_guidance.propagator import propagate
from formation_guidance.unit_sphere import (
    chief_time_from_true_anomaly,
    geometric_motion,
    mean_angle_history,
    relative_angular_velocity,
    relative_euler_parameter_rates,
    relative_euler_parameters,
    relative_euler_parameters_from_angles,
    unit_sphere_motion,
    unit_sphere_motion_true_anomaly,
    unit_sphere_position,
    unit_sphere_position_from_angles,
)

LOW_E = OrbitalElements(7100e3, 0.005, math.radians(70), 0.0, 0.0, 0.0)
HIGH_E = OrbitalElements(42095.7e3, 0.8182, math.radians(50), 0.0, 0.0, math.pi)
MID_E = OrbitalElements(12000e3, 0.4, math.radians(50), 0.0, 0.0, math.pi)
E1 = np.array([1.0, 0.0, 0.0])
EPS_J2 = J_ZONAL[2] * (R_EARTH / LOW_E.a_m) ** 2  # the model's small parameter at 7100 km


def deputy_of(chief: OrbitalElements, rho_m: float, alpha0_deg: float, j2: float):
    return add_differences(
        chief, pco_element_differences(chief, rho_m, math.radians(alpha0_deg), j2)
    )


def kepler_truth(chief, deputy, t):
    """Exact two-body relative motion: each orbit's own elements at M0 + n t (elements.py),
    relative state by frames.lvlh_from_eci."""
    out_r, out_v = [], []
    for tk in t:
        x = []
        for el in (chief, deputy):
            M = el.M_rad + el.mean_motion() * tk
            x.append(eci_from_elements(OrbitalElements(*el.as_array()[:5], M)))
        r, v = lvlh_from_eci(x[0][0], x[0][1], x[1][0], x[1][1])
        out_r.append(r)
        out_v.append(v)
    return np.array(out_r), np.array(out_v)


ANGLE = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)
INC = st.floats(0.01, math.pi - 0.01, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(INC, INC, ANGLE, ANGLE, ANGLE, ANGLE)
def test_eqs_3_36_3_38_3_39_are_the_dcm_product_of_eq_3_31(i_c, i_d, raan_c, th_c, dth, dO):
    """C_C C_D^T from Eq. 2.4 (frames.dcm_lvlh_eci of elements' states, an independent
    construction): its first column minus e1 is Eq. 3.36 and Eq. 3.38 of Eq. 3.39; Eq. 3.39
    is Eq. 3.37 of the two frames' Euler parameters up to the sign of the set."""
    frames = []
    for raan, inc, th in ((raan_c, i_c, th_c), (raan_c + dO, i_d, th_c + dth)):
        r, v = eci_from_elements(OrbitalElements(7e6, 0.0, inc, raan, 0.0, th))
        frames.append(dcm_lvlh_eci(r, v))
    c_rel = frames[0] @ frames[1].T
    u_dcm = c_rel[:, 0] - E1
    db = relative_euler_parameters_from_angles(i_c, i_d, th_c, dth, dO)
    np.testing.assert_allclose(unit_sphere_position(db), u_dcm, atol=1e-12)
    np.testing.assert_allclose(
        unit_sphere_position_from_angles(i_c, i_d, th_c, dth, dO), u_dcm, atol=1e-12
    )
    np.testing.assert_allclose(dcm_from_euler_parameters(db), c_rel, atol=1e-12)
    db37 = np.array(
        relative_euler_parameters(
            euler_parameters_313(raan_c, i_c, th_c),
            euler_parameters_313(raan_c + dO, i_d, th_c + dth),
        )
    )
    sign = 1.0 if db37 @ db >= 0 else -1.0
    np.testing.assert_allclose(sign * db37, db, atol=1e-12)
    # Eq. 3.34: the deputy stays on the unit sphere.
    assert abs(np.sum((u_dcm + E1) ** 2) - 1) < 1e-12


def test_eq_3_40_is_the_rate_of_the_relative_euler_parameters():
    """Central differences of Eq. 3.39 along the mean-element motion against Eq. 3.40 with
    Delta omega of Eq. 3.41 (omegas of Eq. 2.5b)."""
    chief, deputy = LOW_E, deputy_of(LOW_E, 20e3, 45.0, J_ZONAL[2])
    h = 0.5
    t = np.linspace(0.0, 6000.0, 13)

    def dbeta(tt):
        hc, hd = mean_angle_history(chief, tt), mean_angle_history(deputy, tt)
        db = relative_euler_parameters_from_angles(
            hc.i_rad,
            hd.i_rad,
            hc.theta_rad,
            hd.theta_rad - hc.theta_rad,
            hd.raan_rad - hc.raan_rad,
        )
        return db, hc, hd

    db, hc, hd = dbeta(t)
    rate_fd = (dbeta(t + h)[0] - dbeta(t - h)[0]) / (2 * h)
    dw = relative_angular_velocity(dcm_from_euler_parameters(db), hc.omega_lvlh, hd.omega_lvlh)
    rate = relative_euler_parameter_rates(db, dw)
    scale = np.abs(rate).max()
    assert scale > 1e-7  # the rates are not trivially zero
    np.testing.assert_allclose(rate, rate_fd, atol=1e-6 * scale)


@pytest.mark.parametrize("chief,rho", [(LOW_E, 20e3), (HIGH_E, 20e3)])
def test_mean_model_velocity_is_the_rate_of_its_positions(chief, rho):
    """Under J2 (RAAN and argp moving): the returned rotating-frame velocity is the time
    derivative of the returned positions (central differences), for both models."""
    deputy = deputy_of(chief, rho, 45.0, J_ZONAL[2])
    t = np.linspace(100.0, 2 * chief.period_s(), 23)
    h = 0.5  # s: the truncation error h^2 |v_ddd| / 6 stays far below 1e-6 |v|
    for fn in (unit_sphere_motion, geometric_motion):
        m = fn(chief, deputy, t)
        fd = (fn(chief, deputy, t + h).r_lvlh_m - fn(chief, deputy, t - h).r_lvlh_m) / (2 * h)
        scale = np.abs(m.v_lvlh_mps).max()
        np.testing.assert_allclose(m.v_lvlh_mps, fd, atol=1e-6 * scale, rtol=0)


CASES = [(LOW_E, 1e3, 0.0), (LOW_E, 20e3, 90.0), (MID_E, 100e3, 90.0), (HIGH_E, 20e3, 0.0)]


@pytest.mark.parametrize("chief,rho,alpha0", CASES)
def test_keplerian_exactness_time_and_true_anomaly_forms(chief, rho, alpha0):
    """With J2 = 0 mean = osculating elements, and the model (Eqs 3.31-3.32 and the
    derivative of 3.32) is the exact two-body relative motion to round-off."""
    deputy = deputy_of(chief, rho, alpha0, 0.0)
    t = np.linspace(0.0, 3 * chief.period_s(), 97)
    r_ref, v_ref = kepler_truth(chief, deputy, t)
    tol_r = 2e-14 * chief.a_m  # round-off of positions ~ a
    v_peri = math.sqrt(MU_EARTH / chief.a_m * (1 + chief.e) / (1 - chief.e))
    for kind in ("mean", "osculating"):
        m = unit_sphere_motion(chief, deputy, t, elements=kind, j2=0.0)
        np.testing.assert_allclose(m.r_lvlh_m, r_ref, atol=tol_r, rtol=0)
        np.testing.assert_allclose(m.v_lvlh_mps, v_ref, atol=1e-13 * v_peri, rtol=0)
    # True-anomaly form on a grid of chief true anomaly, 3 orbits from the start.
    f = chief.nu_rad + np.linspace(0.0, 6 * math.pi, 97)
    mt = unit_sphere_motion_true_anomaly(chief, deputy, f, j2=0.0)
    r_ref, v_ref = kepler_truth(chief, deputy, mt.t_s)
    np.testing.assert_allclose(mt.r_lvlh_m, r_ref, atol=tol_r, rtol=0)
    np.testing.assert_allclose(mt.v_lvlh_mps, v_ref, atol=1e-13 * v_peri, rtol=0)


@settings(max_examples=40, deadline=None)
@given(
    a=st.floats(6.8e6, 4.5e7),
    e=st.floats(0.0, 0.9),
    i=st.floats(0.0, math.pi),
    angles=st.tuples(ANGLE, ANGLE, ANGLE),
    d=st.tuples(*[st.floats(-1e-2, 1e-2)] * 6),
)
def test_keplerian_exactness_over_random_orbits(a, e, i, angles, d):
    """Any elliptic chief (equatorial and retrograde included) and any deputy within 1% in
    a and 0.01 in e and the angles: with J2 = 0 the model is the two-body motion."""
    chief = OrbitalElements(a, e, i, *angles)
    de = np.array(d) * [a, 1, 1, 1, 1, 1]
    deputy = OrbitalElements(*(chief.as_array() + de))
    if not 0 <= deputy.e < 0.91:
        return
    t = np.linspace(0.0, 1.5 * chief.period_s(), 7)
    r_ref, v_ref = kepler_truth(chief, deputy, t)
    m = unit_sphere_motion(chief, deputy, t, j2=0.0)
    v_peri = math.sqrt(MU_EARTH / a * (1 + e) / (1 - e))
    np.testing.assert_allclose(m.r_lvlh_m, r_ref, atol=2e-13 * a, rtol=0)
    np.testing.assert_allclose(m.v_lvlh_mps, v_ref, atol=1e-12 * v_peri, rtol=0)


def test_keplerian_model_matches_the_propagator_point_mass():
    """Independent of elements.py: the propagator's two-body solution (~1e-6 m accurate)."""
    chief, deputy = LOW_E, deputy_of(LOW_E, 1e3, 0.0, 0.0)
    t = np.linspace(0.0, 2 * chief.period_s(), 41)
    x0 = np.array([np.concatenate(eci_from_elements(el)) for el in (chief, deputy)])
    traj = propagate(x0, 0.0, t[-1], GravityModel(zonals={}), t_eval=t)
    ref = np.array([lvlh_from_eci(s[0, :3], s[0, 3:], s[1, :3], s[1, 3:]) for s in traj.states])
    m = unit_sphere_motion(chief, deputy, t, j2=0.0)
    np.testing.assert_allclose(m.r_lvlh_m, ref[:, 0], atol=1e-5, rtol=0)
    np.testing.assert_allclose(m.v_lvlh_mps, ref[:, 1], atol=1e-8, rtol=0)


def test_agrees_with_the_j2_propagator_to_the_models_order():
    """1 km PCO (Table 3.2, alpha0 = 0), 2 orbits of J2 truth started from the Brouwer
    osculating states of the same mean elements.

    Bound, mean elements: the model drops each orbit's short-period J2 terms; their
    difference between deputy and chief is (3/2) eps rho per harmonic, eps = J2 (Re/a)^2,
    for the once- and twice-per-orbit harmonics: |error| <= 3 eps rho (2.6 m here) per axis.
    Osculating elements: the short-period terms are kept to first order; what is left is the
    first-order theory's own differential error (periodic, mostly along-track; the report
    prints it), below eps rho (0.87 m) over 2 orbits, and the radial and normal errors are
    at least 3x below the mean model's (Sec. 3.6).
    """
    chief, deputy = LOW_E, deputy_of(LOW_E, 1e3, 0.0, J_ZONAL[2])
    t = np.linspace(0.0, 2 * chief.period_s(), 201)
    x0 = np.array([np.concatenate(eci_from_mean_elements(el)) for el in (chief, deputy)])
    traj = propagate(x0, 0.0, t[-1], GravityModel.with_degrees([2]), t_eval=t)
    model = GravityModel.with_degrees([2])
    ref = np.array([relative_state(s[0], s[1], model) for s in traj.states])
    rho, n = 1e3, chief.mean_motion()
    mean = unit_sphere_motion(chief, deputy, t)
    osc = unit_sphere_motion(chief, deputy, t, elements="osculating")
    err_mean = np.abs(mean.r_lvlh_m - ref[:, :3]).max(axis=0)
    err_osc = np.abs(osc.r_lvlh_m - ref[:, :3]).max(axis=0)
    assert np.all(err_mean <= 3 * EPS_J2 * rho), err_mean
    assert np.all(err_osc <= EPS_J2 * rho), err_osc
    assert err_osc[0] < err_mean[0] / 3 and err_osc[2] < err_mean[2] / 3, (err_osc, err_mean)
    # Velocities (rotating frame, the LVLH rate including r a_h / h, frames.relative_state):
    # the same orders times n; the osculating model's angular velocity is exact.
    errv_mean = np.abs(mean.v_lvlh_mps - ref[:, 3:]).max(axis=0)
    errv_osc = np.abs(osc.v_lvlh_mps - ref[:, 3:]).max(axis=0)
    assert np.all(errv_mean <= 3 * EPS_J2 * rho * n), errv_mean
    assert np.all(errv_osc <= EPS_J2 * rho * n), errv_osc
    assert errv_osc.max() < errv_mean.max() / 10, (errv_osc, errv_mean)


def test_true_anomaly_form_agrees_with_the_j2_propagator_at_high_eccentricity():
    """e = 0.8182, 20 km PCO at apogee (Sec. 4.5.1), 1 orbit of J2 truth on a grid of the
    chief's true anomaly. The short-period terms scale with J2 (Re/r)^2, largest at perigee:
    eps_p = J2 (Re / r_p)^2 and the same bounds as at low e, 3 eps_p rho (mean elements) and
    eps_p rho (osculating), per axis."""
    chief, deputy = HIGH_E, deputy_of(HIGH_E, 20e3, 90.0, J_ZONAL[2])
    f = chief.nu_rad + np.linspace(0.0, 2 * math.pi, 241)
    mean = unit_sphere_motion_true_anomaly(chief, deputy, f)
    t = np.maximum(mean.t_s, 0.0)
    x0 = np.array([np.concatenate(eci_from_mean_elements(el)) for el in (chief, deputy)])
    traj = propagate(x0, 0.0, t[-1], GravityModel.with_degrees([2]), t_eval=t)
    ref = np.array([lvlh_from_eci(s[0, :3], s[0, 3:], s[1, :3], s[1, 3:])[0] for s in traj.states])
    rho = 20e3
    eps_p = J_ZONAL[2] * (R_EARTH / (chief.a_m * (1 - chief.e))) ** 2
    err_mean = np.abs(mean.r_lvlh_m - ref).max(axis=0)
    osc = unit_sphere_motion_true_anomaly(chief, deputy, f, elements="osculating")
    err_osc = np.abs(osc.r_lvlh_m - ref).max(axis=0)
    assert np.all(err_mean <= 3 * eps_p * rho), err_mean
    assert np.all(err_osc <= eps_p * rho), err_osc
    assert err_osc.max() < err_mean.max() / 3, (err_osc, err_mean)


def test_geometric_model_is_the_first_order_unit_sphere_model():
    """Eq. 3.17 linearises Eq. 3.31 in the angle differences: the two differ by O(rho^2 / a),
    so doubling rho quadruples the difference, and at 100 m it is below 10 rho^2 / a."""
    t = np.linspace(0.0, 2 * LOW_E.period_s(), 201)
    diff = []
    for rho in (100.0, 200.0):
        deputy = deputy_of(LOW_E, rho, 30.0, J_ZONAL[2])
        us = unit_sphere_motion(LOW_E, deputy, t)
        geo = geometric_motion(LOW_E, deputy, t)
        diff.append(np.abs(us.r_lvlh_m - geo.r_lvlh_m).max())
        # Velocities too: the geometric velocity is the derivative of Eq. 3.17.
        assert np.abs(us.v_lvlh_mps - geo.v_lvlh_mps).max() < 10 * rho**2 / LOW_E.a_m * 2e-3
    assert diff[0] < 10 * 100.0**2 / LOW_E.a_m
    assert 3.5 < diff[1] / diff[0] < 4.5, diff


def test_series_kepler_eqs_3_42_3_43_agree_at_low_eccentricity():
    """Eqs 3.42-3.43 truncate at e^2: at e = 0.005 the relative motion differs from the exact
    Kepler solution by O(e^3 a) in each orbit's radius, common to both spacecraft to
    O(rho / a): far below a metre; the velocity (Eq. 3.43a with its erratum corrected) too."""
    deputy = deputy_of(LOW_E, 1e3, 0.0, J_ZONAL[2])
    t = np.linspace(0.0, 2 * LOW_E.period_s(), 201)
    ex = unit_sphere_motion(LOW_E, deputy, t)
    se = unit_sphere_motion(LOW_E, deputy, t, kepler="series")
    assert np.abs(ex.r_lvlh_m - se.r_lvlh_m).max() < 10 * LOW_E.e**2 * 1e3
    assert np.abs(ex.v_lvlh_mps - se.v_lvlh_mps).max() < 10 * LOW_E.e**2 * 1e3 * 1.1e-3


@pytest.mark.parametrize("kind", ["mean", "osculating"])
def test_vectorised_equals_scalar_evaluation(kind):
    chief, deputy = MID_E, deputy_of(MID_E, 100e3, 90.0, J_ZONAL[2])
    t = np.linspace(0.0, 2 * chief.period_s(), 17)
    whole = unit_sphere_motion(chief, deputy, t, elements=kind)
    geo = geometric_motion(chief, deputy, t, elements=kind)
    for k, tk in enumerate(t):
        one = unit_sphere_motion(chief, deputy, tk, elements=kind)
        np.testing.assert_allclose(one.r_lvlh_m[0], whole.r_lvlh_m[k], rtol=1e-12, atol=1e-8)
        np.testing.assert_allclose(one.v_lvlh_mps[0], whole.v_lvlh_mps[k], rtol=1e-12, atol=1e-11)
        g1 = geometric_motion(chief, deputy, [tk], elements=kind)
        np.testing.assert_allclose(g1.r_lvlh_m[0], geo.r_lvlh_m[k], rtol=1e-12, atol=1e-8)
    f = chief.nu_rad + np.linspace(0.0, 4 * math.pi, 9)
    ta = unit_sphere_motion_true_anomaly(chief, deputy, f)
    for k, fk in enumerate(f):
        one = unit_sphere_motion_true_anomaly(chief, deputy, fk)
        np.testing.assert_allclose(one.r_lvlh_m[0], ta.r_lvlh_m[k], rtol=1e-12, atol=1e-8)


@settings(max_examples=40, deadline=None)
@given(
    a=st.floats(6.8e6, 4.5e7),
    e=st.floats(0.0005, 0.85),
    i=st.floats(0.05, math.pi - 0.05),
    raan=ANGLE,
    argp=ANGLE,
    M=ANGLE,
    rho=st.floats(50.0, 5e4),
    alpha0=st.floats(0.0, 360.0),
    turns=st.floats(0.0, 3.0),
)
def test_true_anomaly_form_round_trips_the_time_form(a, e, i, raan, argp, M, rho, alpha0, turns):
    """Over random orbits under J2: Eq. 4.3 inverts the chief's mean anomaly propagation
    (its mean true anomaly at t(f) is f), the true-anomaly form equals the time form at
    those times, and the deputy stays on the sphere of radius r_D (Eq. 3.34)."""
    chief = OrbitalElements(a, e, i, raan, argp, M)
    deputy = deputy_of(chief, rho, alpha0, J_ZONAL[2])
    f = chief.nu_rad + np.linspace(0.0, 2 * math.pi * turns, 7)
    t = chief_time_from_true_anomaly(chief, f)
    h = mean_angle_history(chief, t)
    argp_t = chief.argp_rad + mean_rates(chief)[1] * t
    np.testing.assert_allclose(h.theta_rad - argp_t, f, atol=1e-9)
    ta = unit_sphere_motion_true_anomaly(chief, deputy, f)
    tm = unit_sphere_motion(chief, deputy, t)
    np.testing.assert_allclose(ta.r_lvlh_m, tm.r_lvlh_m, atol=1e-12 * a, rtol=0)
    hd = mean_angle_history(deputy, t)
    r_d = np.linalg.norm(tm.r_lvlh_m + np.column_stack([h.r_m, 0 * t, 0 * t]), axis=1)
    np.testing.assert_allclose(r_d, hd.r_m, rtol=1e-13)


def test_bad_kind_names_the_argument():
    with pytest.raises(ValueError, match="elements"):
        unit_sphere_motion(LOW_E, LOW_E, [0.0], elements="brouwer")
    with pytest.raises(ValueError, match="kepler"):
        geometric_motion(LOW_E, LOW_E, [0.0], kepler="fourier")
