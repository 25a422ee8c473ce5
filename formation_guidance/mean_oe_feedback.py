"""Mean-element Lyapunov feedback (Schaub et al. 2000, Sengupta 2003 ref. 17).

u = -G(oe)^T K d_oe with d_oe the Brouwer mean element error of the deputy against the
desired mean elements and G Gauss's matrix (Sengupta 2003 Eq. 2.21) at the deputy's mean
elements, so V = d_oe^T K d_oe / 2 has V_dot = -|G^T K d_oe|^2 <= 0 in the mean dynamics
(plus the mean-rate difference d_oe^T K d_f, which the a-error feedback removes).

The law runs in the nonsingular elements of Sengupta 2003 Sec. 2.3.3, (a, psi = argp + M, i,
q1 = e cos argp, q2 = e sin argp, RAAN): with classical elements d_argp and d_M each carry
1 / e and at e = 0.005 (Table 5.4 case 1) their large, nearly cancelling errors saturate
the thruster and the loop diverges. Singular only for i -> 0 (the RAAN row).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from formation_guidance.elements import OrbitalElements
from formation_guidance.kepler import true_from_mean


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


def default_gain_matrix(a_m: float, n_rad_s: float, scale: float = 1.0) -> NDArray:
    """K = scale n^3 diag(4, a^2, a^2, a^2, a^2, a^2): each element error weighted as the
    position error it makes (d_a, a d_angle, a d_q), so u ~ n^2 (position error); d_a counts
    4 times as much because it also drifts psi (3 pi d_a / a per orbit). More weight on d_a
    makes its loop (rate ~ 4 n K_a / n^3) too fast for a 10-30 s zero-order hold."""
    return scale * n_rad_s**3 * np.diag([4.0, a_m**2, a_m**2, a_m**2, a_m**2, a_m**2])


def mean_oe_feedback(
    mean_dep: OrbitalElements, mean_des: OrbitalElements, K: NDArray, mu: float
) -> tuple[NDArray, NDArray, float]:
    """(u in the deputy's (r, theta, h) axes m/s^2, d_oe nonsingular, V = d_oe^T K d_oe / 2)."""
    d = nonsingular_error(mean_dep, mean_des)
    u = -nonsingular_gauss_matrix(mean_dep, mu).T @ (K @ d)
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
