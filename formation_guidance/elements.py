"""Classical orbital elements <-> ECI position and velocity (two-body, osculating)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation_guidance.constants import MU_EARTH
from formation_guidance.kepler import mean_from_true, true_from_mean


@dataclass(frozen=True)
class OrbitalElements:
    """Osculating classical elements: a (m), e, i, RAAN, arg. of perigee, mean anomaly (rad)."""

    a_m: float
    e: float
    i_rad: float
    raan_rad: float
    argp_rad: float
    M_rad: float

    @property
    def nu_rad(self) -> float:
        """True anomaly (rad)."""
        return float(true_from_mean(self.M_rad, self.e))

    def mean_motion(self, mu: float = MU_EARTH) -> float:
        """Keplerian mean motion sqrt(mu / a^3) (rad/s)."""
        return float(np.sqrt(mu / self.a_m**3))

    def period_s(self, mu: float = MU_EARTH) -> float:
        """Keplerian period 2 pi / n (s)."""
        return 2.0 * np.pi / self.mean_motion(mu)

    def as_array(self) -> NDArray:
        return np.array([self.a_m, self.e, self.i_rad, self.raan_rad, self.argp_rad, self.M_rad])


def dcm_eci_from_perifocal(i: float, raan: float, argp: float) -> NDArray:
    """Rotation matrix R3(-raan) R1(-i) R3(-argp): perifocal (P, Q, W) axes to ECI."""
    cO, sO = np.cos(raan), np.sin(raan)
    ci, si = np.cos(i), np.sin(i)
    cw, sw = np.cos(argp), np.sin(argp)
    return np.array(
        [
            [cO * cw - sO * sw * ci, -cO * sw - sO * cw * ci, sO * si],
            [sO * cw + cO * sw * ci, -sO * sw + cO * cw * ci, -cO * si],
            [sw * si, cw * si, ci],
        ]
    )


def eci_from_elements(el: OrbitalElements, mu: float = MU_EARTH) -> tuple[NDArray, NDArray]:
    """ECI position (m) and velocity (m/s) of osculating elements."""
    nu = el.nu_rad
    p = el.a_m * (1.0 - el.e**2)
    r = p / (1.0 + el.e * np.cos(nu))
    r_pf = np.array([r * np.cos(nu), r * np.sin(nu), 0.0])
    v_pf = np.sqrt(mu / p) * np.array([-np.sin(nu), el.e + np.cos(nu), 0.0])
    R = dcm_eci_from_perifocal(el.i_rad, el.raan_rad, el.argp_rad)
    return R @ r_pf, R @ v_pf


def _wrap_2pi(angle: float) -> float:
    """Angle in [0, 2 pi): ``x % 2 pi`` rounds tiny negative x up to exactly 2 pi."""
    w = float(angle) % (2.0 * np.pi)
    return 0.0 if w >= 2.0 * np.pi else w


def elements_from_eci(
    r_eci_m: NDArray, v_eci_mps: NDArray, mu: float = MU_EARTH
) -> OrbitalElements:
    """Osculating classical elements of an elliptic ECI state.

    Angles are in [0, 2 pi). For a circular orbit argp = 0 and M is the argument of latitude;
    for an equatorial one RAAN = 0 and argp is measured from the x axis.
    """
    r = np.asarray(r_eci_m, dtype=float)
    v = np.asarray(v_eci_mps, dtype=float)
    rn = np.linalg.norm(r)
    h = np.cross(r, v)
    hn = np.linalg.norm(h)
    e_vec = np.cross(v, h) / mu - r / rn
    e = float(np.linalg.norm(e_vec))
    energy = 0.5 * (v @ v) - mu / rn
    a = -mu / (2.0 * energy)
    i = float(np.arccos(np.clip(h[2] / hn, -1.0, 1.0)))
    node = np.array([-h[1], h[0], 0.0])
    nn = np.linalg.norm(node)
    eps = 1e-11
    if nn > eps * hn:
        raan = _wrap_2pi(np.arctan2(node[1], node[0]))
        n_hat = node / nn
    else:
        raan = 0.0
        n_hat = np.array([1.0, 0.0, 0.0])
    # m_hat completes (n_hat, m_hat, h_hat) in the orbit plane: angles are measured from n_hat.
    m_hat = np.cross(h / hn, n_hat)
    if e > eps:
        argp = _wrap_2pi(np.arctan2(e_vec @ m_hat, e_vec @ n_hat))
        e_hat = e_vec / e
        q_hat = np.cross(h / hn, e_hat)
        nu = float(np.arctan2(r @ q_hat, r @ e_hat))
    else:
        argp = 0.0
        nu = float(np.arctan2(r @ m_hat, r @ n_hat))
    M = _wrap_2pi(mean_from_true(nu, e))
    return OrbitalElements(float(a), e, i, raan, argp, M)
