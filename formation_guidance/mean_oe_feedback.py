"""Mean-element Lyapunov feedback (Schaub et al. 2000, Sengupta 2003 ref. 17).

u = -G(oe)^T K d_oe with d_oe the Brouwer mean element error of the deputy against the
desired mean elements and G Gauss's matrix (Sengupta 2003 Eq. 2.21) at the deputy's mean
elements, so V = d_oe^T K d_oe / 2 has V_dot = -|G^T K d_oe|^2 <= 0 in the mean dynamics.
Classical elements: singular for e -> 0 and i -> 0 (d_argp and d_M carry 1 / e).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from formation_guidance.elements import OrbitalElements
from formation_guidance.kepler import true_from_mean


def gauss_matrix(el: OrbitalElements, mu: float) -> NDArray:
    """d[a, e, i, RAAN, argp, M]/dt per unit (r, theta, h) acceleration, Eq. 2.21 (6 x 3)."""
    a, e, i, w = el.a_m, el.e, el.i_rad, el.argp_rad
    f = float(true_from_mean(el.M_rad, e))
    p = a * (1 - e * e)
    h = math.sqrt(mu * p)
    r = p / (1 + e * math.cos(f))
    eta = math.sqrt(1 - e * e)
    th = w + f
    sf, cf, st, ct = math.sin(f), math.cos(f), math.sin(th), math.cos(th)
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
    """K = scale n^3 diag(1, a^2, a^2, a^2, a^2, a^2): every element error weighted as the
    position error it makes (a d_a, a d_angle), so u ~ n^2 (position error)."""
    return scale * n_rad_s**3 * np.diag([1.0, a_m**2, a_m**2, a_m**2, a_m**2, a_m**2])


def mean_oe_feedback(
    mean_dep: OrbitalElements, mean_des: OrbitalElements, K: NDArray, mu: float
) -> tuple[NDArray, NDArray, float]:
    """(u in the deputy's (r, theta, h) axes m/s^2, d_oe, V = d_oe^T K d_oe / 2)."""
    d = element_error(mean_dep, mean_des)
    u = -gauss_matrix(mean_dep, mu).T @ (K @ d)
    return u, d, float(0.5 * d @ K @ d)
