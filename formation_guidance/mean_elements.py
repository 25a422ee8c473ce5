"""Brouwer mean elements (first order in J2) and their secular rates.

Mean -> osculating: Brouwer's (1959) first-order short- and long-period J2 corrections in the
Lyddane form of Schaub & Junkins, *Analytical Mechanics of Space Systems*, Appendix F
(Eqs F.1-F.22). Osculating -> mean: the exact inverse of that map, found by fixed-point
iteration in non-singular (equinoctial) elements, started from the one-shot inverse (the map
with the sign of J2 flipped, Sengupta 2003 Sec. 2.4.3; up to ~60 m off in a in LEO,
benchmarks/bench_mean_elements.py).
Rates: Sengupta 2003 Eqs 2.15 (Vadali 1999 Eqs 1-2). Option ``j3``: the first-order J3
long-period terms (``_j3_long_period``, derived in docs/formation_design.md); J2 only by
default; J4, J5 long-period terms are not implemented.

Where the theory is singular (stated here, tested in test_mean_elements.py):

- e -> 0 and i -> 0: the iteration runs on (a, e sin(w+W), e cos(w+W), tan(i/2) sin W,
  tan(i/2) cos W, M+w+W), so circular and equatorial orbits converge; the long-period
  factor 1 - 11 c^2 - 40 c^4 / (1 - 5 c^2) is used in its factored form
  s^2 (1 - 15 c^2) / (1 - 5 c^2), so F.10's e^2 / tan i term vanishes like sin i.
- critical inclination (cos^2 i = 1/5, i = 63.43 or 116.57 deg): the long-period terms carry
  1 / (1 - 5 cos^2 i) and 1 / (1 - 5 cos^2 i)^2. Within |1 - 5 cos^2 i| < CRITICAL_MARGIN
  (about 0.7 deg of it) both directions raise MeanElementsError naming the inclination;
  ``long_period=False`` (short-period terms only, regular there) is the documented fallback.
- e >= 1, a <= 0, i near 180 deg (retrograde equatorial, where tan(i/2) is unbounded),
  non-finite input, or no convergence within ``max_iter`` steps: MeanElementsError, never NaN.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from formation_guidance.constants import J_ZONAL, MU_EARTH, R_EARTH
from formation_guidance.elements import OrbitalElements, eci_from_elements, elements_from_eci
from formation_guidance.errors import FormationError
from formation_guidance.kepler import true_from_mean

J2_EARTH = J_ZONAL[2]
CRITICAL_MARGIN = 0.05  # |1 - 5 cos^2 i| below this: long-period terms refused (~0.7 deg)
MEAN_TOL = 1e-12  # relative: |a| to 1e-12 a (7 um at 7000 km), other elements to 1e-12
MEAN_MAX_ITER = 30  # the iteration contracts by ~J2 per step: ~4 steps in LEO
_RETROGRADE_LIMIT = math.radians(179.9)


class MeanElementsError(FormationError, ValueError):
    """Brouwer mean elements are undefined or did not converge for these elements."""


def _check(el: OrbitalElements, long_period: bool) -> None:
    v = el.as_array()
    if not np.all(np.isfinite(v)):
        raise MeanElementsError(f"non-finite elements {v.tolist()}")
    if el.a_m <= 0 or not 0 <= el.e < 1:
        raise MeanElementsError(f"need a > 0 and 0 <= e < 1, got a = {el.a_m} m, e = {el.e}")
    if el.i_rad > _RETROGRADE_LIMIT:
        raise MeanElementsError(
            f"inclination {math.degrees(el.i_rad):.4f} deg: retrograde equatorial orbits "
            "are outside the equinoctial iteration"
        )
    if long_period and abs(1 - 5 * math.cos(el.i_rad) ** 2) < CRITICAL_MARGIN:
        raise MeanElementsError(
            f"inclination {math.degrees(el.i_rad):.4f} deg is within "
            f"|1 - 5 cos^2 i| < {CRITICAL_MARGIN} of the critical inclination "
            "(63.43 / 116.57 deg), where Brouwer's long-period terms are singular; "
            "pass long_period=False for the short-period map"
        )


def _brouwer_map(
    el: OrbitalElements,
    j2: float,
    re_m: float,
    sign: float,
    long_period: bool = True,
    j3: float = 0.0,
) -> OrbitalElements:
    """Schaub & Junkins App. F: sign = +1 mean -> osculating, -1 the one-shot inverse;
    ``j3`` adds the first-order J3 long-period terms (``_j3_long_period``)."""
    a, e, i, raan, argp, M = el.a_m, el.e, el.i_rad, el.raan_rad, el.argp_rad, el.M_rad
    f = float(true_from_mean(M, e))
    g2 = sign * j2 / 2.0 * (re_m / a) ** 2  # F.1-F.2
    eta = math.sqrt(1.0 - e * e)
    g2p = g2 / eta**4  # F.3
    ar = (1.0 + e * math.cos(f)) / eta**2  # a / r, F.6
    ci, si = math.cos(i), math.sin(i)
    c2, c4, c6 = ci**2, ci**4, ci**6
    crit = 1.0 - 5.0 * c2  # vanishes at the critical inclination
    lp = 1.0 if long_period else 0.0
    # 1 - 11 c^2 - 40 c^4 / crit, factored: it vanishes like sin^2 i (regular F.10 at i -> 0)
    lp_factor = lp * si * si * (1 - 15 * c2) / crit
    cf = math.cos(f)
    w2f2, w2f1, w2f3 = 2 * argp + 2 * f, 2 * argp + f, 2 * argp + 3 * f
    f_minus_M = f - M + e * math.sin(f)  # equation of the centre plus e sin f

    a_p = a + a * g2 * (
        (3 * c2 - 1) * (ar**3 - 1 / eta**3) + 3 * (1 - c2) * ar**3 * math.cos(w2f2)
    )  # F.7
    long_e = g2p / 8 * e * eta**2 * lp_factor * math.cos(2 * argp)  # F.8
    poly = 3 * cf + 3 * e * cf**2 + e * e * cf**3
    de = long_e + eta**2 / 2 * (
        g2 * ((3 * c2 - 1) / eta**6 * (e * eta + e / (1 + eta) + poly))
        + g2 * (3 * (1 - c2) / eta**6 * (e + poly) * math.cos(w2f2))
        - g2p * (1 - c2) * (3 * math.cos(w2f1) + math.cos(w2f3))
    )  # F.9
    # F.10: -e long_e / (eta^2 tan i) with the sin^2 i of lp_factor cancelled against tan i
    di = -g2p / 8 * e * e * lp * si * ci * (1 - 15 * c2) / crit * math.cos(
        2 * argp
    ) + g2p / 2 * ci * si * (3 * math.cos(w2f2) + 3 * e * math.cos(w2f1) + e * math.cos(w2f3))
    short_sin = 3 * math.sin(w2f2) + 3 * e * math.sin(w2f1) + e * math.sin(w2f3)
    d_raan = -lp * g2p / 8 * e * e * ci * (11 + 80 * c2 / crit + 200 * c4 / crit**2) * math.sin(
        2 * argp
    ) - g2p / 2 * ci * (6 * f_minus_M - short_sin)  # F.13
    lam = (
        M
        + argp
        + raan
        + g2p / 8 * eta**3 * lp_factor * math.sin(2 * argp)
        - lp
        * g2p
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
    e_dM = g2p / 8 * e * eta**3 * lp_factor * math.sin(2 * argp) - g2p / 4 * eta**3 * (
        2 * (3 * c2 - 1) * (are + ar + 1) * math.sin(f)
        + 3 * (1 - c2) * ((-are - ar + 1) * math.sin(w2f1) + (are + ar + 1 / 3) * math.sin(w2f3))
    )  # F.12
    si2, ci2 = math.sin(i / 2), math.cos(i / 2)
    si2_d_raan = si2 * d_raan
    if j3 and long_period and j2:
        d = _j3_long_period(e, eta, si, ci, argp, sign * 0.5 * (j3 / j2) * (re_m / a))
        de, di, lam, e_dM = de + d[0], di + d[1], lam + d[2], e_dM + d[3]
        si2_d_raan += d[4] / (2 * ci2)  # sin(i/2) dW = (sin i dW) / (2 cos(i/2))
    d1 = (e + de) * math.sin(M) + e_dM * math.cos(M)  # F.14
    d2 = (e + de) * math.cos(M) - e_dM * math.sin(M)  # F.15
    M_p = math.atan2(d1, d2)  # F.16
    e_p = math.hypot(d1, d2)  # F.17
    d3 = (si2 + ci2 * di / 2) * math.sin(raan) + si2_d_raan * math.cos(raan)  # F.18
    d4 = (si2 + ci2 * di / 2) * math.cos(raan) - si2_d_raan * math.sin(raan)  # F.19
    raan_p = math.atan2(d3, d4)  # F.20
    i_p = 2 * math.asin(min(1.0, math.hypot(d3, d4)))  # F.21
    argp_p = lam - M_p - raan_p  # F.22
    two_pi = 2 * math.pi
    return OrbitalElements(a_p, e_p, i_p, raan_p % two_pi, argp_p % two_pi, M_p % two_pi)


def _j3_long_period(
    e: float, eta: float, si: float, ci: float, argp: float, k: float
) -> tuple[float, float, float, float, float]:
    """First-order J3 long-period terms (de, di, d lambda, e dM, sin i dW), k = J3 Re / (2 J2 a).

    Lagrange's equations on the orbit-averaged J3 potential R = 3/2 mu J3 Re^3 / (a^4 eta^5)
    e sin i (1 - 5/4 sin^2 i) sin w, integrated over the J2 perigee rate (Brouwer 1959,
    Kozai 1959; derived in docs/formation_design.md): de = -k s sin w, di = k e c sin w /
    eta^2, and dM, dw, dW proportional to cos w, combined here into d lambda and e dM,
    which are regular at e = 0 (the 1/e terms cancel) and at i = 0."""
    q = 1 - 1.25 * si * si  # (4 - 5 s^2) / 4: vanishes at the critical inclination
    f15 = 1 - 3.75 * si * si
    cw, sw = math.cos(argp), math.sin(argp)
    t_half = si / (1 + ci)  # tan(i/2) = (1 - cos i) / sin i, regular at i = 0
    de = -k * si * sw
    di = k * e * ci / eta**2 * sw
    d_lam = (
        k
        * cw
        * (
            -si * (1 + 4 * e * e) * e / ((1 + eta) * eta**2)
            - 8 * e * si / eta
            - e * ci * t_half * f15 / (eta**2 * q)
        )
    )
    e_dM = k * si / eta * (1 - 4 * e * e) * cw
    si_d_raan = -k * e / eta**2 * ci * f15 / q * cw
    return de, di, d_lam, e_dM, si_d_raan


def _equinoctial(el: OrbitalElements) -> NDArray:
    """[a, e sin(w+W), e cos(w+W), tan(i/2) sin W, tan(i/2) cos W, M+w+W]: non-singular
    at e = 0 and i = 0, the variables the inverse iterates on."""
    lon_peri = el.argp_rad + el.raan_rad
    t = math.tan(el.i_rad / 2)
    return np.array(
        [
            el.a_m,
            el.e * math.sin(lon_peri),
            el.e * math.cos(lon_peri),
            t * math.sin(el.raan_rad),
            t * math.cos(el.raan_rad),
            el.M_rad + lon_peri,
        ]
    )


def _classical(y: NDArray) -> OrbitalElements:
    """Inverse of ``_equinoctial`` (w = -W at e = 0, W = 0 at i = 0), angles in [0, 2 pi)."""
    two_pi = 2 * math.pi
    lon_peri = math.atan2(y[1], y[2])
    raan = math.atan2(y[3], y[4])
    return OrbitalElements(
        float(y[0]),
        math.hypot(y[1], y[2]),
        2 * math.atan(math.hypot(y[3], y[4])),
        raan % two_pi,
        (lon_peri - raan) % two_pi,
        float((y[5] - lon_peri) % two_pi),
    )


def _wrap(x: float) -> float:
    return (x + math.pi) % (2 * math.pi) - math.pi


def mean_from_osculating(
    el: OrbitalElements,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
    *,
    long_period: bool = True,
    j3: float = 0.0,
    tol: float = MEAN_TOL,
    max_iter: int = MEAN_MAX_ITER,
) -> OrbitalElements:
    """Brouwer mean elements of osculating elements: the exact inverse of
    ``osculating_from_mean`` (first order in J2, Schaub & Junkins App. F).

    Fixed-point iteration y <- y + (y_osc - F(y)) on equinoctial elements, the mean longitude
    residual wrapped to [-pi, pi), from the one-shot inverse; stops when the residual is below
    ``tol`` (relative in a, absolute in the others), else MeanElementsError after ``max_iter``
    steps. See the module docstring for e -> 0, small i and the critical inclination.
    """
    _check(el, long_period)
    if j2 == 0.0:
        return el
    target = _equinoctial(el)
    y = _equinoctial(_brouwer_map(el, j2, re_m, -1.0, long_period, j3))
    for _ in range(max_iter):
        mean = _classical(y)
        _check(mean, long_period)
        r = target - _equinoctial(_brouwer_map(mean, j2, re_m, 1.0, long_period, j3))
        r[5] = _wrap(r[5])
        y = y + r
        if abs(r[0]) <= tol * el.a_m and np.max(np.abs(r[1:])) <= tol:
            return _classical(y)
    raise MeanElementsError(
        f"Brouwer mean elements did not converge in {max_iter} steps (a = {el.a_m:.1f} m, "
        f"e = {el.e:.6f}, i = {math.degrees(el.i_rad):.4f} deg; last residual in a "
        f"{abs(r[0]):.3g} m)"
    )


def osculating_from_mean(
    el: OrbitalElements,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
    *,
    long_period: bool = True,
    j3: float = 0.0,
) -> OrbitalElements:
    """Osculating elements of Brouwer mean elements (first order in J2, App. F; with
    ``j3``, plus the J3 long-period terms)."""
    _check(el, long_period)
    return _brouwer_map(el, j2, re_m, 1.0, long_period, j3)


def mean_elements_from_eci(
    r_eci_m: NDArray,
    v_eci_mps: NDArray,
    mu: float = MU_EARTH,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
    *,
    long_period: bool = True,
    j3: float = 0.0,
) -> OrbitalElements:
    """Brouwer mean elements of an ECI state (the exact inverse, ``mean_from_osculating``)."""
    osc = elements_from_eci(r_eci_m, v_eci_mps, mu)
    return mean_from_osculating(osc, j2, re_m, long_period=long_period, j3=j3)


def eci_from_mean_elements(
    el: OrbitalElements,
    mu: float = MU_EARTH,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
    *,
    long_period: bool = True,
    j3: float = 0.0,
) -> tuple[NDArray, NDArray]:
    """ECI position (m) and velocity (m/s) of Brouwer mean elements."""
    osc = osculating_from_mean(el, j2, re_m, long_period=long_period, j3=j3)
    return eci_from_elements(osc, mu)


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
