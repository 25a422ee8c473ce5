"""Brouwer mean elements (first order in J2) and their secular rates.

Conversion: Brouwer's (1959) first-order short- and long-period J2 corrections in the
Lyddane form of Schaub & Junkins, *Analytical Mechanics of Space Systems*, Appendix F
(Eqs F.1-F.22). The same map with the sign of J2 flipped takes osculating to mean elements
(first order, as Sengupta 2003 Sec. 2.4.3 uses it). Rates: Sengupta 2003 Eqs 2.15 (Vadali
1999 Eqs 1-2). Singular at the critical inclination (cos^2 i = 1/5) and for e -> 0 (long-period
terms carry e / (1 - 5 cos^2 i) and the anomaly is recovered from e sin M, e cos M).
"""

from __future__ import annotations

import math

from numpy.typing import NDArray

from formation_guidance.constants import J_ZONAL, MU_EARTH, R_EARTH
from formation_guidance.elements import OrbitalElements, eci_from_elements, elements_from_eci
from formation_guidance.kepler import true_from_mean

J2_EARTH = J_ZONAL[2]


def _brouwer_map(el: OrbitalElements, j2: float, re_m: float, sign: float) -> OrbitalElements:
    """Schaub & Junkins App. F: sign = +1 mean -> osculating, -1 osculating -> mean."""
    a, e, i, raan, argp, M = el.a_m, el.e, el.i_rad, el.raan_rad, el.argp_rad, el.M_rad
    f = float(true_from_mean(M, e))
    g2 = sign * j2 / 2.0 * (re_m / a) ** 2  # F.1-F.2
    eta = math.sqrt(1.0 - e * e)
    g2p = g2 / eta**4  # F.3
    ar = (1.0 + e * math.cos(f)) / eta**2  # a / r, F.6
    ci = math.cos(i)
    c2, c4, c6 = ci**2, ci**4, ci**6
    crit = 1.0 - 5.0 * c2  # vanishes at the critical inclination
    cf = math.cos(f)
    w2f2, w2f1, w2f3 = 2 * argp + 2 * f, 2 * argp + f, 2 * argp + 3 * f
    f_minus_M = f - M + e * math.sin(f)  # equation of the centre plus e sin f

    a_p = a + a * g2 * (
        (3 * c2 - 1) * (ar**3 - 1 / eta**3) + 3 * (1 - c2) * ar**3 * math.cos(w2f2)
    )  # F.7
    long_e = g2p / 8 * e * eta**2 * (1 - 11 * c2 - 40 * c4 / crit) * math.cos(2 * argp)  # F.8
    poly = 3 * cf + 3 * e * cf**2 + e * e * cf**3
    de = long_e + eta**2 / 2 * (
        g2 * ((3 * c2 - 1) / eta**6 * (e * eta + e / (1 + eta) + poly))
        + g2 * (3 * (1 - c2) / eta**6 * (e + poly) * math.cos(w2f2))
        - g2p * (1 - c2) * (3 * math.cos(w2f1) + math.cos(w2f3))
    )  # F.9
    di = -e * long_e / eta**2 / math.tan(i) + g2p / 2 * ci * math.sqrt(1 - c2) * (
        3 * math.cos(w2f2) + 3 * e * math.cos(w2f1) + e * math.cos(w2f3)
    )  # F.10
    short_sin = 3 * math.sin(w2f2) + 3 * e * math.sin(w2f1) + e * math.sin(w2f3)
    d_raan = -g2p / 8 * e * e * ci * (11 + 80 * c2 / crit + 200 * c4 / crit**2) * math.sin(
        2 * argp
    ) - g2p / 2 * ci * (6 * f_minus_M - short_sin)  # F.13
    lam = (
        M
        + argp
        + raan
        + g2p / 8 * eta**3 * (1 - 11 * c2 - 40 * c4 / crit) * math.sin(2 * argp)
        - g2p
        / 16
        * (
            2
            + e * e
            - 11 * (2 + 3 * e * e) * c2
            - 40 * (2 + 5 * e * e) * c4 / crit
            - 400 * e * e * c6 / crit**2
        )
        * math.sin(2 * argp)
        + g2p / 4 * (-6 * crit * f_minus_M + (3 - 5 * c2) * short_sin)
        + d_raan
    )  # F.11 (its last two terms are F.13)
    are = (ar * eta) ** 2
    e_dM = g2p / 8 * e * eta**3 * (1 - 11 * c2 - 40 * c4 / crit) * math.sin(
        2 * argp
    ) - g2p / 4 * eta**3 * (
        2 * (3 * c2 - 1) * (are + ar + 1) * math.sin(f)
        + 3 * (1 - c2) * ((-are - ar + 1) * math.sin(w2f1) + (are + ar + 1 / 3) * math.sin(w2f3))
    )  # F.12
    d1 = (e + de) * math.sin(M) + e_dM * math.cos(M)  # F.14
    d2 = (e + de) * math.cos(M) - e_dM * math.sin(M)  # F.15
    M_p = math.atan2(d1, d2)  # F.16
    e_p = math.hypot(d1, d2)  # F.17
    si2, ci2 = math.sin(i / 2), math.cos(i / 2)
    d3 = (si2 + ci2 * di / 2) * math.sin(raan) + si2 * d_raan * math.cos(raan)  # F.18
    d4 = (si2 + ci2 * di / 2) * math.cos(raan) - si2 * d_raan * math.sin(raan)  # F.19
    raan_p = math.atan2(d3, d4)  # F.20
    i_p = 2 * math.asin(min(1.0, math.hypot(d3, d4)))  # F.21
    argp_p = lam - M_p - raan_p  # F.22
    two_pi = 2 * math.pi
    return OrbitalElements(a_p, e_p, i_p, raan_p % two_pi, argp_p % two_pi, M_p % two_pi)


def mean_from_osculating(
    el: OrbitalElements, j2: float = J2_EARTH, re_m: float = R_EARTH
) -> OrbitalElements:
    """Brouwer mean elements of osculating elements (first order in J2)."""
    return _brouwer_map(el, j2, re_m, -1.0)


def osculating_from_mean(
    el: OrbitalElements, j2: float = J2_EARTH, re_m: float = R_EARTH
) -> OrbitalElements:
    """Osculating elements of Brouwer mean elements (first order in J2)."""
    return _brouwer_map(el, j2, re_m, 1.0)


def mean_elements_from_eci(
    r_eci_m: NDArray,
    v_eci_mps: NDArray,
    mu: float = MU_EARTH,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
) -> OrbitalElements:
    """Brouwer mean elements of an ECI state."""
    return mean_from_osculating(elements_from_eci(r_eci_m, v_eci_mps, mu), j2, re_m)


def eci_from_mean_elements(
    el: OrbitalElements, mu: float = MU_EARTH, j2: float = J2_EARTH, re_m: float = R_EARTH
) -> tuple[NDArray, NDArray]:
    """ECI position (m) and velocity (m/s) of Brouwer mean elements."""
    return eci_from_elements(osculating_from_mean(el, j2, re_m), mu)


def mean_rates(
    el: OrbitalElements, mu: float = MU_EARTH, j2: float = J2_EARTH, re_m: float = R_EARTH
) -> tuple[float, float, float]:
    """Secular rates (RAAN, arg. of perigee, mean anomaly) in rad/s, Sengupta 2003 Eqs 2.15."""
    n = math.sqrt(mu / el.a_m**3)
    p = el.a_m * (1 - el.e**2)
    k = j2 * (re_m / p) ** 2
    ci = math.cos(el.i_rad)
    raan_dot = -1.5 * n * k * ci
    argp_dot = 0.75 * n * k * (5 * ci**2 - 1)
    M_dot = n * (1 + 0.75 * math.sqrt(1 - el.e**2) * k * (3 * ci**2 - 1))
    return raan_dot, argp_dot, M_dot


def propagate_mean(
    el: OrbitalElements,
    dt_s: float,
    mu: float = MU_EARTH,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
) -> OrbitalElements:
    """Mean elements after dt_s of secular J2 drift (a, e, i constant; Eqs 2.15)."""
    raan_dot, argp_dot, M_dot = mean_rates(el, mu, j2, re_m)
    return OrbitalElements(
        el.a_m,
        el.e,
        el.i_rad,
        el.raan_rad + raan_dot * dt_s,
        el.argp_rad + argp_dot * dt_s,
        el.M_rad + M_dot * dt_s,
    )
