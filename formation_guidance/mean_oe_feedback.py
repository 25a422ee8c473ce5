"""Mean-element Lyapunov feedback (Schaub et al. 2000, Sengupta 2003 ref. 17; the form of
Basilisk's meanOEFeedback, AVSLab/basilisk src/fswAlgorithms/formationFlying/meanOEFeedback).

u = -B(oe)^T K d_oe with d_oe the Brouwer mean element error of the deputy against the
desired mean elements and B Gauss's matrix at the deputy's mean elements, so V = d_oe^T K
d_oe / 2 has V_dot = -|B^T K d_oe|^2 <= 0 in the mean dynamics (plus the mean-rate
difference d_oe^T K d_f, which the a-error feedback removes).

The law runs in equinoctial elements (a, P1 = e sin(RAAN + argp), P2 = e cos(RAAN + argp),
Q1 = tan(i/2) sin RAAN, Q2 = tan(i/2) cos RAAN, l = RAAN + argp + M), with the a error
normalised by a, and Basilisk's constant gains K = diag(1e6, 5e4, 5e4, 5e4, 5e4, 1e4)
(m/s^2 per unit error, unit mass): nonsingular for e -> 0 and i -> 0 (singular at i = 180
deg only). The classical (Eq. 2.21) and Sec. 2.3.3 nonsingular matrices stay for reference:
with classical elements d_argp and d_M each carry 1 / e and saturate the thruster at low e.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from formation_guidance.elements import OrbitalElements
from formation_guidance.kepler import true_from_mean

# Basilisk's example gains (issue 10): a strong, fast a loop (time constant ~ 15 s at LEO, stable
# for a 10 s zero-order hold), weaker e / i loops, a slow l loop (~ one orbit).
BASILISK_GAINS = (1e6, 5e4, 5e4, 5e4, 5e4, 1e4)
ERROR_NAMES = ("da_rel", "dP1", "dP2", "dQ1", "dQ2", "dl")


def _orbit_geometry(el: OrbitalElements, mu: float) -> tuple[float, ...]:
    """(p, h, r, eta, sin f, cos f, sin theta, cos theta) of Eq. 2.21, theta = argp + f."""
    e = el.e
    f = float(true_from_mean(el.M_rad, e))
    p = el.a_m * (1 - e * e)
    r = p / (1 + e * math.cos(f))
    th = el.argp_rad + f
    return (
        p, math.sqrt(mu * p), r, math.sqrt(1 - e * e),
        math.sin(f), math.cos(f), math.sin(th), math.cos(th),
    )  # fmt: skip


def gauss_matrix(el: OrbitalElements, mu: float) -> NDArray:
    """d[a, e, i, RAAN, argp, M]/dt per unit (r, theta, h) acceleration, Eq. 2.21 (6 x 3)."""
    a, e, i = el.a_m, el.e, el.i_rad
    p, h, r, eta, sf, cf, st, ct = _orbit_geometry(el, mu)
    return np.array(
        [
            [2 * a * a / h * e * sf, 2 * a * a / h * p / r, 0.0],
            [p * sf / h, ((p + r) * cf + r * e) / h, 0.0],
            [0.0, 0.0, r * ct / h],
            [0.0, 0.0, r * st / (h * math.sin(i))],
            [-p * cf / (h * e), (p + r) * sf / (h * e), -r * st * math.cos(i) / (h * math.sin(i))],
            [eta / (h * e) * (p * cf - 2 * r * e), -eta / (h * e) * (p + r) * sf, 0.0],
        ]
    )


def element_error(el: OrbitalElements, el_des: OrbitalElements) -> NDArray:
    """el - el_des with the angle differences wrapped to (-pi, pi]."""
    d = el.as_array() - el_des.as_array()
    d[2:] = (d[2:] + np.pi) % (2 * np.pi) - np.pi
    return d


def default_gain_matrix(scale: float = 1.0) -> NDArray:
    """K = scale diag(BASILISK_GAINS) on the equinoctial error (da / a, dP1, dP2, dQ1, dQ2,
    dl): m/s^2 per unit error."""
    return scale * np.diag(BASILISK_GAINS)


def equinoctial(el: OrbitalElements) -> NDArray:
    """(a, P1, P2, Q1, Q2, l) of classical elements (Basilisk's clElem2eqElem)."""
    w = el.raan_rad + el.argp_rad
    t = math.tan(el.i_rad / 2)
    return np.array(
        [
            el.a_m,
            el.e * math.sin(w),
            el.e * math.cos(w),
            t * math.sin(el.raan_rad),
            t * math.cos(el.raan_rad),
            w + el.M_rad,
        ]
    )


def equinoctial_error(el: OrbitalElements, el_des: OrbitalElements) -> NDArray:
    """(da / a_des, dP1, dP2, dQ1, dQ2, dl) of el against el_des, dl wrapped to (-pi, pi]."""
    q, q_des = equinoctial(el), equinoctial(el_des)
    d = q - q_des
    d[0] /= q_des[0]
    d[5] = (d[5] + np.pi) % (2 * np.pi) - np.pi
    return d


def equinoctial_gauss_matrix(el: OrbitalElements, mu: float) -> NDArray:
    """d(a / a, P1, P2, Q1, Q2, l)/dt per unit (r, theta, h) acceleration (6 x 3): Gauss's
    equations in equinoctial elements (Naasz, Karlgaard & Hall 2002 in Basilisk's element
    definitions, its calc_B_eq), the a row divided by a; the l row from
    ``nonsingular_gauss_matrix``."""
    a, P1, P2, Q1, Q2, _ = equinoctial(el)
    L = el.raan_rad + el.argp_rad + float(true_from_mean(el.M_rad, el.e))
    b = a * math.sqrt(1 - P1 * P1 - P2 * P2)
    h = math.sqrt(mu / a**3) * a * b
    sL, cL = math.sin(L), math.cos(L)
    p_r = 1 + P1 * sL + P2 * cL
    r_h = h / (mu * p_r)
    r = r_h * h
    p = p_r * r
    s2 = 0.5 * r_h * (1 + Q1 * Q1 + Q2 * Q2)
    # l = psi + RAAN: Basilisk's l row has about half the radial term at e -> 0 (-r/h for
    # -2 r/h; test_lyapunov checks every row against an impulse), so it comes from ours.
    ns = nonsingular_gauss_matrix(el, mu)
    return np.array(
        [
            [2 * a / h * (P2 * sL - P1 * cL), 2 * a * p_r / h, 0.0],
            [-p * cL / h, (r * P1 + (r + p) * sL) / h, r_h * P2 * (Q2 * sL - Q1 * cL)],
            [p * sL / h, (r * P2 + (r + p) * cL) / h, r_h * P1 * (Q1 * cL - Q2 * sL)],
            [0.0, 0.0, s2 * sL],
            [0.0, 0.0, s2 * cL],
            ns[1] + ns[5],
        ]
    )


def mean_oe_feedback(
    mean_dep: OrbitalElements, mean_des: OrbitalElements, K: NDArray, mu: float
) -> tuple[NDArray, NDArray, float]:
    """(u in the deputy's (r, theta, h) axes m/s^2, d_oe equinoctial, V = d_oe^T K d_oe / 2)."""
    d = equinoctial_error(mean_dep, mean_des)
    u = -equinoctial_gauss_matrix(mean_dep, mu).T @ (K @ d)
    return u, d, float(0.5 * d @ K @ d)


def nonsingular(el: OrbitalElements) -> NDArray:
    """(a, psi = argp + M, i, q1 = e cos argp, q2 = e sin argp, RAAN), Sec. 2.3.3."""
    w = el.argp_rad
    return np.array(
        [el.a_m, w + el.M_rad, el.i_rad, el.e * math.cos(w), el.e * math.sin(w), el.raan_rad]
    )


def nonsingular_error(el: OrbitalElements, el_des: OrbitalElements) -> NDArray:
    """nonsingular(el) - nonsingular(el_des), psi and RAAN wrapped to (-pi, pi]."""
    d = nonsingular(el) - nonsingular(el_des)
    d[[1, 5]] = (d[[1, 5]] + np.pi) % (2 * np.pi) - np.pi
    return d


def nonsingular_gauss_matrix(el: OrbitalElements, mu: float) -> NDArray:
    """d(a, psi, i, q1, q2, RAAN)/dt per unit (r, theta, h) acceleration (6 x 3): the rows of
    Eq. 2.21 combined so the 1 / e terms cancel analytically (psi = argp + M uses
    (1 - eta) / e = e / (1 + eta); q1, q2 use e d_argp)."""
    a, e, i, w = el.a_m, el.e, el.i_rad, el.argp_rad
    p, h, r, eta, sf, cf, st, ct = _orbit_geometry(el, mu)
    si, ci = math.sin(i), math.cos(i)
    raan_h = r * st / (h * si)
    de = np.array([p * sf / h, ((p + r) * cf + r * e) / h, 0.0])
    e_dargp = np.array([-p * cf / h, (p + r) * sf / h, -e * ci * raan_h])
    dpsi = np.array(
        [
            -p * cf * e / (h * (1 + eta)) - 2 * r * eta / h,
            (p + r) * sf * e / (h * (1 + eta)),
            -ci * raan_h,
        ]
    )
    cw, sw = math.cos(w), math.sin(w)
    return np.array(
        [
            [2 * a * a / h * e * sf, 2 * a * a / h * p / r, 0.0],
            dpsi,
            [0.0, 0.0, r * ct / h],
            cw * de - sw * e_dargp,
            sw * de + cw * e_dargp,
            [0.0, 0.0, raan_h],
        ]
    )
