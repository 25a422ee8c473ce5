"""The unit-sphere relative motion model of Sengupta 2003 Sec. 3.5 (Eqs 3.31-3.43), its
true-anomaly form for high eccentricity (Ch. 4) and the linearised geometric model (Eq. 3.17).

Each spacecraft's LVLH frame is the 3-1-3 rotation (RAAN, i, theta) of Eq. 2.4. On the unit
sphere the deputy sits at C_rel e1 in the chief's LVLH frame, C_rel = C_C C_D^T (Eq. 3.31);
the true relative position follows from the two radii (Eq. 3.32). With the elements' exact
(osculating) angles and radii the model is exact; with mean elements carried by the secular
J2 rates (Eqs 2.15) it neglects the short-period motion. Everything is vectorised over the
time (or chief true anomaly) grid. Units: m, m/s, rad, s; t = 0 is the elements' epoch.

Checked against the thesis by derivation and by the tests (test_unit_sphere.py):

- Eqs 3.36a-c, 3.38 and 3.39a-d agree with the matrix product of Eq. 3.31 to round-off; the
  relative Euler parameters of Eq. 3.37 are those of C_C C_D^T (Delta Omega = Omega_D -
  Omega_C, Delta theta = theta_D - theta_C).
- Eq. 3.43a as printed, r_dot = a (e sin M + e^2 sin M) M_dot, is not the derivative of
  Eq. 3.42a: the second term is e^2 sin 2M (used here).
- Eq. 3.40 is the rate of the relative Euler parameters with Delta omega of Eq. 3.41 in the
  chief's LVLH axes (checked by finite differences).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation_guidance.constants import MU_EARTH, R_EARTH
from formation_guidance.elements import OrbitalElements
from formation_guidance.frames import dcm_from_euler_parameters
from formation_guidance.kepler import mean_from_true, true_from_mean
from formation_guidance.mean_elements import J2_EARTH, mean_rates, osculating_from_mean

ELEMENT_KINDS = ("mean", "osculating")
KEPLER_KINDS = ("exact", "series")


@dataclass(frozen=True)
class RelativeMotion:
    """Deputy position (N, 3) m and rotating-frame velocity (N, 3) m/s in the chief's LVLH
    frame (x radial, y along-track, z normal) at times t_s (N,) s after the elements' epoch."""

    t_s: NDArray
    r_lvlh_m: NDArray
    v_lvlh_mps: NDArray


@dataclass(frozen=True)
class AngleHistory:
    """One spacecraft's radius, 3-1-3 angles (RAAN, i, theta = argp + f), their rates and its
    LVLH frame's angular velocity in its own axes (3, N), over a time grid: arrays (N,) in m,
    m/s, rad, rad/s."""

    r_m: NDArray
    rdot_mps: NDArray
    raan_rad: NDArray
    i_rad: NDArray
    theta_rad: NDArray
    raan_dot: NDArray
    theta_dot: NDArray
    omega_lvlh: NDArray


# --- Kinematics on the unit sphere ------------------------------------------------------


def relative_euler_parameters(beta_c, beta_d):
    """Eq. 3.37 (and Eq. 5.3): Euler parameters of C(beta_c) C(beta_d)^T.

    ``beta_c``/``beta_d`` are 4-sequences of floats or of equal-shape arrays; the result is
    a 4-tuple of the same kind. Plain products only, so it runs on floats (lyapunov.py) and
    on arrays (the model below) alike.
    """
    b0, b1, b2, b3 = beta_c
    d0, d1, d2, d3 = beta_d
    return (
        b0 * d0 + b1 * d1 + b2 * d2 + b3 * d3,
        b1 * d0 - b0 * d1 - b3 * d2 + b2 * d3,
        b2 * d0 + b3 * d1 - b0 * d2 - b1 * d3,
        b3 * d0 - b2 * d1 + b1 * d2 - b0 * d3,
    )


def relative_euler_parameters_from_angles(
    i_c: ArrayLike, i_d: ArrayLike, theta_c: ArrayLike, dtheta: ArrayLike, draan: ArrayLike
) -> NDArray:
    """Eqs 3.39a-d: relative Euler parameters (4, N) from i_C, i_D, theta_C and the angle
    differences dtheta = theta_D - theta_C, draan = RAAN_D - RAAN_C (rad)."""
    ci_c, si_c = np.cos(np.asarray(i_c) / 2), np.sin(np.asarray(i_c) / 2)
    ci_d, si_d = np.cos(np.asarray(i_d) / 2), np.sin(np.asarray(i_d) / 2)
    sp = (np.asarray(dtheta) + draan) / 2
    sm = (np.asarray(dtheta) - draan) / 2
    return np.array(
        [
            ci_c * ci_d * np.cos(sp) + si_c * si_d * np.cos(sm),
            si_c * ci_d * np.cos(sp + theta_c) - ci_c * si_d * np.cos(sm + theta_c),
            -si_c * ci_d * np.sin(sp + theta_c) + ci_c * si_d * np.sin(sm + theta_c),
            -ci_c * ci_d * np.sin(sp) - si_c * si_d * np.sin(sm),
        ]
    )


def unit_sphere_position(dbeta: ArrayLike) -> NDArray:
    """Eq. 3.38: (x_bar, y_bar, z_bar) (3, N) = first column of C_rel minus e1."""
    b0, b1, b2, b3 = np.asarray(dbeta, dtype=float)
    return np.array([-2 * (b2 * b2 + b3 * b3), 2 * (b1 * b2 - b0 * b3), 2 * (b1 * b3 + b0 * b2)])


def unit_sphere_position_from_angles(
    i_c: ArrayLike, i_d: ArrayLike, theta_c: ArrayLike, dtheta: ArrayLike, draan: ArrayLike
) -> NDArray:
    """Eqs 3.36a-c: (x_bar, y_bar, z_bar) (3, N) from the angles (same arguments as
    ``relative_euler_parameters_from_angles``)."""
    i_c, i_d, theta_c = np.asarray(i_c), np.asarray(i_d), np.asarray(theta_c)
    dtheta, draan = np.asarray(dtheta), np.asarray(draan)
    cc, sc = np.cos(i_c / 2) ** 2, np.sin(i_c / 2) ** 2
    cd, sd = np.cos(i_d / 2) ** 2, np.sin(i_d / 2) ** 2
    half = 0.5 * np.sin(i_c) * np.sin(i_d)
    p, m, t2 = dtheta + draan, dtheta - draan, 2 * theta_c + dtheta
    x = (
        -1
        + cc * cd * np.cos(p)
        + sc * sd * np.cos(m)
        + sc * cd * np.cos(t2 + draan)
        + cc * sd * np.cos(t2 - draan)
        + half * (np.cos(dtheta) - np.cos(t2))
    )
    y = (
        cc * cd * np.sin(p)
        + sc * sd * np.sin(m)
        - sc * cd * np.sin(t2 + draan)
        - cc * sd * np.sin(t2 - draan)
        + half * (np.sin(dtheta) + np.sin(t2))
    )
    theta_d = theta_c + dtheta
    z = -np.sin(i_c) * np.sin(draan) * np.cos(theta_d) - (
        np.sin(i_c) * np.cos(i_d) * np.cos(draan) - np.cos(i_c) * np.sin(i_d)
    ) * np.sin(theta_d)
    return np.array([x, y, z])


def lvlh_angular_velocity_313(
    raan_dot: ArrayLike, i_rad: ArrayLike, theta_rad: ArrayLike, theta_dot: ArrayLike
) -> NDArray:
    """Eq. 2.5b with i_dot = 0: angular velocity (3, N) of an LVLH frame in its own axes."""
    si = np.sin(i_rad)
    return np.array(
        [
            raan_dot * np.sin(theta_rad) * si,
            raan_dot * np.cos(theta_rad) * si,
            raan_dot * np.cos(i_rad) + theta_dot,
        ]
    )


def relative_angular_velocity(c_rel: NDArray, omega_c: NDArray, omega_d: NDArray) -> NDArray:
    """Eq. 3.41: omega_C - C_rel omega_D (3, N), in the chief's LVLH axes; ``c_rel`` is
    (3, 3, N), the omegas (3, N) in their own frames."""
    return omega_c - np.einsum("ijn,jn->in", c_rel, omega_d)


def relative_euler_parameter_rates(dbeta: ArrayLike, domega: ArrayLike) -> NDArray:
    """Eq. 3.40: d(dbeta)/dt (4, N) from dbeta (4, N) and domega (3, N) of Eq. 3.41."""
    b0, b1, b2, b3 = np.asarray(dbeta, dtype=float)
    w1, w2, w3 = np.asarray(domega, dtype=float)
    return 0.5 * np.array(
        [
            -w1 * b1 - w2 * b2 - w3 * b3,
            w1 * b0 + w3 * b2 - w2 * b3,
            w2 * b0 - w3 * b1 + w1 * b3,
            w3 * b0 + w2 * b1 - w1 * b2,
        ]
    )


# --- Angle histories --------------------------------------------------------------------


def _check_kinds(elements: str, kepler: str) -> None:
    if elements not in ELEMENT_KINDS:
        raise ValueError(f"elements: must be one of {', '.join(ELEMENT_KINDS)}, got {elements!r}")
    if kepler not in KEPLER_KINDS:
        raise ValueError(f"kepler: must be one of {', '.join(KEPLER_KINDS)}, got {kepler!r}")


def mean_angle_history(
    el: OrbitalElements,
    t_s: ArrayLike,
    mu: float = MU_EARTH,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
    kepler: str = "exact",
    f_rad: ArrayLike | None = None,
) -> AngleHistory:
    """Radius and angles of mean elements ``el`` carried by the secular rates (Eqs 2.15).

    ``kepler="exact"`` solves Kepler's equation (Newton, kepler.py); ``"series"`` uses the
    second-order expansions of Eqs 3.42-3.43 (low eccentricity only). ``f_rad``, when given,
    is the true anomaly at ``t_s`` already (the Ch. 4 form: no Kepler solve).
    """
    t = np.asarray(t_s, dtype=float)
    raan_dot, argp_dot, M_dot = mean_rates(el, mu, j2, re_m)
    a, e = el.a_m, el.e
    M = el.M_rad + M_dot * t
    argp = el.argp_rad + argp_dot * t
    if kepler == "series" and f_rad is None:
        r = a * (1 - e * np.cos(M) - 0.5 * e * e * (np.cos(2 * M) - 1))  # Eq. 3.42a
        theta = argp + M + 2 * e * np.sin(M) + 1.25 * e * e * np.sin(2 * M)  # Eq. 3.42b
        rdot = a * (e * np.sin(M) + e * e * np.sin(2 * M)) * M_dot  # Eq. 3.43a (corrected)
        theta_dot = argp_dot + (1 + 2 * e * np.cos(M) + 2.5 * e * e * np.cos(2 * M)) * M_dot
    else:
        f = true_from_mean(M, e) if f_rad is None else np.asarray(f_rad, dtype=float)
        eta = math.sqrt(1 - e * e)
        ecf = 1 + e * np.cos(f)
        r = a * eta * eta / ecf
        rdot = a * e * np.sin(f) / eta * M_dot  # dr/dM = a e sin f / eta
        theta = argp + f
        theta_dot = argp_dot + M_dot * ecf * ecf / eta**3  # df/dM = (1 + e cos f)^2 / eta^3
    full = np.ones_like(t)
    i = el.i_rad * full
    omega = lvlh_angular_velocity_313(raan_dot, i, theta, theta_dot)  # Eq. 2.5b, i_dot = 0
    return AngleHistory(
        r, rdot, el.raan_rad + raan_dot * t, i, theta, raan_dot * full, theta_dot, omega
    )


def osculating_angle_history(
    el: OrbitalElements,
    t_s: ArrayLike,
    mu: float = MU_EARTH,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
) -> AngleHistory:
    """Radius and angles of the osculating elements of mean elements ``el`` carried by the
    secular rates: Brouwer's map (mean_elements.osculating_from_mean) at each time, as in
    Sengupta 2003 Figs 4.4-4.13 (right). Rates: the osculating orbit's two-body r_dot; the
    LVLH frame's exact angular velocity (r a_h / h, 0, h / r^2) (frames.py) with a_h the J2
    normal acceleration -3 J2 mu Re^2 / r^4 sin i cos i sin theta.

    The Brouwer map is scalar (mean_elements.py), so this is one call per time point; the
    rest is vectorised.
    """
    t = np.asarray(t_s, dtype=float)
    raan_dot, argp_dot, M_dot = mean_rates(el, mu, j2, re_m)
    osc = np.array(
        [
            osculating_from_mean(
                OrbitalElements(
                    el.a_m,
                    el.e,
                    el.i_rad,
                    el.raan_rad + raan_dot * tk,
                    el.argp_rad + argp_dot * tk,
                    el.M_rad + M_dot * tk,
                ),
                j2,
                re_m,
            ).as_array()
            for tk in t.ravel()
        ]
    ).reshape(*t.shape, 6)
    a, e, i, raan, argp, M = np.moveaxis(osc, -1, 0)
    # Keep the angles continuous with the mean ones (the map wraps them to [0, 2 pi)).
    raan = _unwrap_near(raan, el.raan_rad + raan_dot * t)
    argp_f = argp + true_from_mean(M, e)
    mean_theta = el.argp_rad + argp_dot * t + true_from_mean(el.M_rad + M_dot * t, el.e)
    theta = _unwrap_near(argp_f, mean_theta)
    p = a * (1 - e * e)
    r = p / (1 + e * np.cos(theta - argp))
    h = np.sqrt(mu * p)
    rdot = np.sqrt(mu / p) * e * np.sin(theta - argp)
    a_h = -3 * j2 * mu * re_m**2 / r**4 * np.sin(i) * np.cos(i) * np.sin(theta)
    omega = np.array([r * a_h / h, np.zeros_like(r), h / r**2])
    theta_dot = h / r**2 - raan_dot * np.cos(i)  # so that omega_h = h / r^2 (Eq. 2.5b)
    return AngleHistory(r, rdot, raan, i, theta, raan_dot * np.ones_like(t), theta_dot, omega)


def _unwrap_near(angle: NDArray, ref: NDArray) -> NDArray:
    """``angle`` plus the multiple of 2 pi that brings it nearest ``ref``."""
    return angle + 2 * np.pi * np.round((ref - angle) / (2 * np.pi))


# --- The models ---------------------------------------------------------------------------


def relative_motion_from_angles(chief: AngleHistory, deputy: AngleHistory, t_s) -> RelativeMotion:
    """Eqs 3.39, 3.38 and 3.32 (position) and the derivative of Eq. 3.32 (velocity).

    The rotating-frame velocity is d/dt [r_D C_rel e1 - r_C e1] with
    dC_rel/dt = -[omega_C x] C_rel + C_rel [omega_D x] (each omega in its own LVLH axes).
    """
    dbeta = relative_euler_parameters_from_angles(
        chief.i_rad,
        deputy.i_rad,
        chief.theta_rad,
        deputy.theta_rad - chief.theta_rad,
        deputy.raan_rad - chief.raan_rad,
    )
    u = unit_sphere_position(dbeta)  # (3, N): C_rel e1 - e1
    c_rel = dcm_from_euler_parameters(dbeta)  # (3, 3, N)
    col1 = u + np.array([[1.0], [0.0], [0.0]])
    w_c, w_d = chief.omega_lvlh, deputy.omega_lvlh
    w_d_cross_e1 = np.array([np.zeros_like(w_d[0]), w_d[2], -w_d[1]])
    dcol1 = -np.cross(w_c, col1, axis=0) + np.einsum("ijn,jn->in", c_rel, w_d_cross_e1)
    r = deputy.r_m * col1
    r[0] -= chief.r_m
    v = deputy.rdot_mps * col1 + deputy.r_m * dcol1
    v[0] -= chief.rdot_mps
    return RelativeMotion(np.asarray(t_s, dtype=float), r.T, v.T)


def geometric_from_angles(chief: AngleHistory, deputy: AngleHistory, t_s) -> RelativeMotion:
    """Eq. 3.17 (linearised in the angle differences) and its time derivative."""
    dr, drdot = deputy.r_m - chief.r_m, deputy.rdot_mps - chief.rdot_mps
    dth, dthdot = deputy.theta_rad - chief.theta_rad, deputy.theta_dot - chief.theta_dot
    dO, dOdot = deputy.raan_rad - chief.raan_rad, deputy.raan_dot - chief.raan_dot
    di = deputy.i_rad - chief.i_rad
    ci, si = np.cos(chief.i_rad), np.sin(chief.i_rad)
    st, ct = np.sin(chief.theta_rad), np.cos(chief.theta_rad)
    rc, rcdot, thdot = chief.r_m, chief.rdot_mps, chief.theta_dot
    ang_y = dth + dO * ci
    ang_z = di * st - dO * ct * si
    r = np.array([dr, rc * ang_y, rc * ang_z])
    v = np.array(
        [
            drdot,
            rcdot * ang_y + rc * (dthdot + dOdot * ci),
            rcdot * ang_z + rc * (di * ct * thdot - dOdot * ct * si + dO * st * si * thdot),
        ]
    )
    return RelativeMotion(np.asarray(t_s, dtype=float), r.T, v.T)


def _histories(
    chief: OrbitalElements,
    deputy: OrbitalElements,
    t_s: NDArray,
    elements: str,
    kepler: str,
    mu: float,
    j2: float,
    re_m: float,
    f_c: NDArray | None = None,
) -> tuple[AngleHistory, AngleHistory]:
    _check_kinds(elements, kepler)
    if elements == "osculating":
        return (
            osculating_angle_history(chief, t_s, mu, j2, re_m),
            osculating_angle_history(deputy, t_s, mu, j2, re_m),
        )
    return (
        mean_angle_history(chief, t_s, mu, j2, re_m, kepler, f_c),
        mean_angle_history(deputy, t_s, mu, j2, re_m, kepler),
    )


def unit_sphere_motion(
    chief: OrbitalElements,
    deputy: OrbitalElements,
    t_s: ArrayLike,
    elements: str = "mean",
    kepler: str = "exact",
    mu: float = MU_EARTH,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
) -> RelativeMotion:
    """Unit-sphere relative motion (Sengupta 2003 Eqs 3.31-3.43) at times t_s (N,) s from
    the chief's and deputy's Brouwer mean elements at t = 0.

    ``elements="mean"``: the angles and radii of the mean elements (the thesis's mean model);
    ``"osculating"``: of their osculating elements (Brouwer) at each time. With j2 = 0 both
    are the exact Keplerian relative motion.
    """
    t = np.atleast_1d(np.asarray(t_s, dtype=float))
    hc, hd = _histories(chief, deputy, t, elements, kepler, mu, j2, re_m)
    return relative_motion_from_angles(hc, hd, t)


def chief_time_from_true_anomaly(
    chief: OrbitalElements,
    f_c_rad: ArrayLike,
    mu: float = MU_EARTH,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
) -> NDArray:
    """Eq. 4.3: time (s after the epoch) at which the chief's mean true anomaly is f_c (rad,
    unwrapped: 2 pi more is one orbit later), t = (M(f_c) - M_0) / M_dot."""
    M_dot = mean_rates(chief, mu, j2, re_m)[2]
    f = np.asarray(f_c_rad, dtype=float)
    return (mean_from_true(f, chief.e) - chief.M_rad) / M_dot


def unit_sphere_motion_true_anomaly(
    chief: OrbitalElements,
    deputy: OrbitalElements,
    f_c_rad: ArrayLike,
    elements: str = "mean",
    mu: float = MU_EARTH,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
) -> RelativeMotion:
    """Sengupta 2003 Sec. 4.3: the model on a grid of the chief's mean true anomaly f_c
    (rad, unwrapped, starting anywhere): times by Eq. 4.3, chief angles from f_c directly,
    Kepler's equation solved for the deputy only (mean model). Dense near perigee, where the
    motion is fast, as a time grid is not."""
    f = np.atleast_1d(np.asarray(f_c_rad, dtype=float))
    t = chief_time_from_true_anomaly(chief, f, mu, j2, re_m)
    hc, hd = _histories(chief, deputy, t, elements, "exact", mu, j2, re_m, f_c=f)
    return relative_motion_from_angles(hc, hd, t)


def geometric_motion(
    chief: OrbitalElements,
    deputy: OrbitalElements,
    t_s: ArrayLike,
    elements: str = "mean",
    kepler: str = "exact",
    mu: float = MU_EARTH,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
) -> RelativeMotion:
    """Linearised geometric model, Sengupta 2003 Eq. 3.17, on the same angle histories as
    ``unit_sphere_motion``: first order in the angle differences, so its error grows as
    rho^2 / a where the unit-sphere model's does not."""
    t = np.atleast_1d(np.asarray(t_s, dtype=float))
    hc, hd = _histories(chief, deputy, t, elements, kepler, mu, j2, re_m)
    return geometric_from_angles(hc, hd, t)
