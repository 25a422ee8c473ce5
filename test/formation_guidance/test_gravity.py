"""Point-mass plus zonal gravity (formation_guidance.gravity)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_guidance.constants import J_ZONAL, MU_EARTH, R_EARTH
from formation_guidance.elements import OrbitalElements, eci_from_elements
from formation_guidance.gravity import GravityModel, gravity_accel, zonal_potential
from formation_guidance.propagator import propagate

PROPERTY = settings(max_examples=60, deadline=None)
SUBSETS = [[], [2], [3], [2, 4], [5, 6], [2, 3, 4, 5, 6]]


@st.composite
def positions(draw) -> np.ndarray:
    """ECI positions with |r| in [6.5e6, 4.5e7] m, every direction (incl. near the poles)."""
    radius = draw(st.floats(6.5e6, 4.5e7))
    z = draw(st.floats(-1.0, 1.0))  # uniform on the sphere: z = cos(colatitude)
    lon = draw(st.floats(0.0, 2 * np.pi))
    s = np.sqrt(1.0 - z * z)
    return radius * np.array([s * np.cos(lon), s * np.sin(lon), z])


def fd_gradient(f, r: np.ndarray, h: float) -> np.ndarray:
    """Fourth-order central difference gradient of a scalar field."""
    g = np.empty(3)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        g[k] = (-f(r + 2 * e) + 8 * f(r + e) - 8 * f(r - e) + f(r - 2 * e)) / (12 * h)
    return g


@pytest.mark.parametrize("degrees", SUBSETS, ids=lambda d: "J" + "".join(map(str, d)))
@PROPERTY
@given(r=positions())
def test_accel_is_gradient_of_potential(degrees, r):
    model = GravityModel.with_degrees(degrees)
    acc = gravity_accel(r, model)
    fd = fd_gradient(lambda x: float(zonal_potential(x, model)), r, h=200.0)
    a_zonal = acc + MU_EARTH * r / np.linalg.norm(r) ** 3
    # Error of the 4th-order stencil: truncation h^4 |d5 U| / 30 ~ 1e-15 m/s^2 at h = 200 m;
    # rounding of U ~ 6e7 m^2/s^2 at eps: (18/12) eps U / h ~ 1e-10 m/s^2. So 1e-9 abs, or
    # 1e-7 of the zonal part where that is larger, is ten times the noise and far below any
    # single zonal term's size at LEO (J3 ~ 1e-5 m/s^2, J6 ~ 1e-6 m/s^2).
    tol = max(1e-7 * np.linalg.norm(a_zonal), 1e-9)
    assert np.linalg.norm(acc - fd) < tol


@pytest.mark.parametrize("degrees", SUBSETS, ids=lambda d: "J" + "".join(map(str, d)))
def test_vectorised_equals_rows(degrees):
    model = GravityModel.with_degrees(degrees)
    rng = np.random.default_rng(7)
    r = rng.normal(size=(25, 3))
    r *= rng.uniform(6.5e6, 4.5e7, size=(25, 1)) / np.linalg.norm(r, axis=1, keepdims=True)
    r[0] = [0.0, 0.0, 7e6]  # on the pole: u = 1
    r[1] = [7e6, 0.0, 0.0]  # on the equator: u = 0
    acc = gravity_accel(r, model)
    pot = zonal_potential(r, model)
    assert acc.shape == (25, 3) and pot.shape == (25,)
    for k in range(25):
        np.testing.assert_allclose(acc[k], gravity_accel(r[k], model), rtol=1e-15, atol=0)
        assert pot[k] == pytest.approx(float(zonal_potential(r[k], model)), rel=1e-15)
    # And (K, N, 3) stacks, as the propagator may pass.
    np.testing.assert_allclose(
        gravity_accel(r.reshape(5, 5, 3), model).reshape(25, 3), acc, rtol=1e-15, atol=0
    )


def j2_textbook(r: np.ndarray) -> np.ndarray:
    """J2 acceleration, e.g. Vallado Eq. 8-30 / Curtis Eq. 12.30 (independent truth)."""
    x, y, z = r
    rn = np.linalg.norm(r)
    k = -1.5 * J_ZONAL[2] * MU_EARTH * R_EARTH**2 / rn**5
    q = 5 * z * z / rn**2
    return k * np.array([x * (1 - q), y * (1 - q), z * (3 - q)])


@PROPERTY
@given(r=positions())
def test_j2_matches_textbook_formula(r):
    acc = gravity_accel(r, GravityModel.with_degrees([2]))
    a_j2 = acc + MU_EARTH * r / np.linalg.norm(r) ** 3
    truth = j2_textbook(r)
    # Subtracting the point mass (~10 m/s^2 at LEO) from acc leaves rounding of
    # ~eps * 10 = 2e-15 m/s^2, i.e. ~1e-12 of |a_J2| (>= ~1e-6 m/s^2 even at 4.5e4 km).
    np.testing.assert_allclose(a_j2, truth, rtol=0, atol=1e-10 * np.linalg.norm(truth) + 1e-17)


def test_point_mass_and_known_values():
    r = np.array([7e6, 0.0, 0.0])
    np.testing.assert_allclose(
        gravity_accel(r, GravityModel.with_degrees([])), [-MU_EARTH / 7e6**2, 0, 0], rtol=1e-15
    )
    # On the equator J2 strengthens the pull by 3/2 J2 (Re/r)^2, at the pole by 3 J2 (Re/r)^2.
    g0 = MU_EARTH / 7e6**2
    q = (R_EARTH / 7e6) ** 2
    eq = gravity_accel(r, GravityModel.with_degrees([2]))
    assert eq[0] == pytest.approx(-g0 * (1 + 1.5 * J_ZONAL[2] * q), rel=1e-14)
    pole = gravity_accel(np.array([0.0, 0.0, 7e6]), GravityModel.with_degrees([2]))
    assert pole[2] == pytest.approx(-g0 * (1 - 3 * J_ZONAL[2] * q), rel=1e-14)
    np.testing.assert_allclose(pole[:2], 0.0, atol=1e-20)


def test_zonal_parity_under_north_south_mirror():
    """P_n(-u) = (-1)^n P_n(u): mirroring z -> -z mirrors the zonal acceleration for even n
    and mirrors and negates it for odd n (J3, J5 make the field north-south asymmetric)."""
    r = np.array([4e6, 3e6, 5e6])
    mirror = r * [1, 1, -1]

    def zonal_part(x, model):
        return gravity_accel(x, model) + MU_EARTH * x / np.linalg.norm(x) ** 3

    for n in (2, 3, 4, 5, 6):
        model = GravityModel.with_degrees([n])
        a, b = zonal_part(r, model), zonal_part(mirror, model)
        sign = (-1) ** n
        # The zonal part is obtained by cancelling ~8 m/s^2: rounding ~eps * 8 = 2e-15 m/s^2.
        np.testing.assert_allclose(b, sign * a * [1, 1, -1], rtol=0, atol=1e-14)
        assert np.linalg.norm(a) > 1e-7  # every degree is visible at this radius
        mu_r = MU_EARTH / np.linalg.norm(r)
        u_r = float(zonal_potential(r, model)) - mu_r
        u_m = float(zonal_potential(mirror, model)) - mu_r
        assert abs(u_r) > 1.0  # m^2/s^2, far above the 1e-7 rounding of U ~ 6e7 below
        assert u_m == pytest.approx(sign * u_r, abs=1e-7)


@pytest.mark.slow
def test_energy_and_polar_angular_momentum_conserved_over_ten_orbits():
    """No thrust, J2..J6: energy v^2/2 - U and H_z = (r x v)_z are integrals of motion."""
    model = GravityModel.with_degrees([2, 3, 4, 5, 6])
    e = 0.025
    a = (R_EARTH + 550e3) / (1 - e)  # CanX-4&5 chief, Eyer & Damaren 2009 Table 2
    el = OrbitalElements(a, e, np.radians(97.6), np.radians(99.56), 0.0, 0.0)
    x0 = np.concatenate(eci_from_elements(el))
    t_end = 10 * el.period_s()
    traj = propagate(x0, 0.0, t_end, model, t_eval=np.linspace(0.0, t_end, 201))
    s = traj.states[:, 0]
    r, v = s[:, :3], s[:, 3:]
    energy = 0.5 * np.einsum("ij,ij->i", v, v) - zonal_potential(r, model)
    hz = np.cross(r, v)[:, 2]
    drift_e = np.max(np.abs(energy - energy[0])) / abs(energy[0])
    drift_h = np.max(np.abs(hz - hz[0])) / np.linalg.norm(np.cross(r[0], v[0]))
    # Observed over 10 orbits with the old default (scipy DOP853, rtol 1e-12, atol 1e-6):
    # relative energy drift 2.2e-12 and H_z drift 1.5e-13 of |h|; the bounds are ~10x that.
    # The current default (Chebyshev-Picard) gives 2.1e-15 and 2.5e-16.
    assert drift_e < 2e-11
    assert drift_h < 2e-12
    # The check is not vacuous: the total |h| is not conserved under zonal gravity.
    h_norm = np.linalg.norm(np.cross(r, v), axis=1)
    assert np.max(np.abs(h_norm - h_norm[0])) / h_norm[0] > 1e-5
