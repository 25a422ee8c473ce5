"""Formation design in mean elements: PCO element differences with J2 rate matching.

Sengupta 2003 Table 3.2 (checked against Tables 3.3, 3.4, 4.1 in the tests) and the
desired-deputy construction of Sec. 5.3.5: the desired elements are fixed N orbits after the
start and carried back to t = 0 with the desired orbit's own mean rates (Eqs 2.15), so the
desired motion is a natural mean-element motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation_guidance.constants import MU_EARTH, R_EARTH
from formation_guidance.elements import OrbitalElements
from formation_guidance.gravity import GravityModel
from formation_guidance.mean_elements import (
    J2_EARTH,
    eci_from_mean_elements,
    mean_elements_from_eci,
    mean_rates,
    propagate_mean,
)
from formation_guidance.propagator import propagate


def pco_element_differences(
    chief: OrbitalElements,
    radius_m: float,
    phase_rad: float,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
) -> NDArray:
    """Mean element differences [da_m, de, di, draan, dargp, dM] of a PCO (rho, alpha0).

    Sengupta 2003 Table 3.2 with M_C0, omega_C of ``chief`` (mean elements). The da row is the
    rate-matching condition Eq. 3.28a; it is zero without J2.
    """
    a, e, i, w, M0 = chief.a_m, chief.e, chief.i_rad, chief.argp_rad, chief.M_rad
    rho, a0 = radius_m, phase_rad
    eta = math.sqrt(1 - e * e)
    de = -rho / (2 * a) * (math.sin(w + a0) + 2 * e * math.sin(M0 + w + a0))
    di = rho / a * math.cos(a0)
    draan = -rho / a * math.sin(a0) / math.sin(i)
    dM = rho / (2 * a * e) * math.cos(w + a0)
    dargp = -dM + rho / a * math.cos(i) * math.sin(a0) / math.sin(i)
    da = (
        0.5
        * j2
        * (re_m**2 / a)
        * (3 * eta + 4)
        / eta**4
        * (-(1 - 3 * math.cos(i) ** 2) * e / eta**2 * de - math.sin(2 * i) * di)
    )
    return np.array([da, de, di, draan, dargp, dM])


def add_differences(el: OrbitalElements, d: NDArray) -> OrbitalElements:
    """Elements plus differences [da, de, di, draan, dargp, dM]."""
    return OrbitalElements(
        el.a_m + d[0],
        el.e + d[1],
        el.i_rad + d[2],
        el.raan_rad + d[3],
        el.argp_rad + d[4],
        el.M_rad + d[5],
    )


def desired_deputy_mean_elements(
    chief_mean0: OrbitalElements,
    radius_m: float,
    phase_rad: float,
    n_orbits: float = 0.0,
    mu: float = MU_EARTH,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
) -> OrbitalElements:
    """Desired deputy mean elements at t = 0 for a PCO reached N orbits on (Sec. 5.3.5).

    e_Ddes(NT) = e_C(NT) + delta_e(rho, alpha0, NT), with e_C(NT) from the chief's mean rates
    and T its Keplerian period; then e_Ddes(0) = e_Ddes(NT) minus N T times the desired
    orbit's own mean rates. ``n_orbits = 0`` is Table 3.2 applied at t = 0.
    """
    t_N = n_orbits * 2 * math.pi * math.sqrt(chief_mean0.a_m**3 / mu)
    chief_N = propagate_mean(chief_mean0, t_N, mu, j2, re_m)
    deputy_N = add_differences(
        chief_N, pco_element_differences(chief_N, radius_m, phase_rad, j2, re_m)
    )
    return propagate_mean(deputy_N, -t_N, mu, j2, re_m)


def relative_mean_drift(
    chief: OrbitalElements, deputy: OrbitalElements, mu: float = MU_EARTH, j2: float = J2_EARTH
) -> tuple[float, float]:
    """(d RAAN/dt, d(argp + M + RAAN cos i)/dt) of deputy minus chief, rad/s (Eqs 3.28)."""
    rc, rd = mean_rates(chief, mu, j2), mean_rates(deputy, mu, j2)
    ci = math.cos(chief.i_rad)
    return rd[0] - rc[0], (rd[1] + rd[2] + rd[0] * ci) - (rc[1] + rc[2] + rc[0] * ci)


def pco_mean_elements(
    chief_r_eci_m: NDArray,
    chief_v_eci_mps: NDArray,
    params: dict,
    mu: float = MU_EARTH,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
    n_orbits: float = 0.0,
) -> OrbitalElements:
    """Deputy mean elements of a PCO {radius_m, phase_rad} about a chief's ECI state: the
    chief's Brouwer mean elements plus Table 3.2 (at N orbits on, Sec. 5.3.5)."""
    chief = mean_elements_from_eci(chief_r_eci_m, chief_v_eci_mps, mu, j2, re_m)
    return desired_deputy_mean_elements(
        chief, params["radius_m"], params["phase_rad"], n_orbits, mu, j2, re_m
    )


DESIRED_KINDS = ("truth", "mean")


@dataclass
class DesiredTrajectory:
    """The desired deputy motion from mean elements at t0_s (Sengupta 2003 Sec. 5.3.5).

    ``mean``: mean elements carried by the mean rates (Eqs 2.15), converted to osculating
    (Brouwer) at each time: the thesis's low-eccentricity implementation. ``truth``: the
    osculating state of those mean elements at t0, propagated thrust-free in the truth model
    with the one propagator: a natural motion, as the thesis needs for high eccentricity.
    Times must not decrease between calls for ``truth`` (it propagates incrementally).
    """

    mean0: OrbitalElements
    t0_s: float
    model: GravityModel
    kind: str = "truth"

    def __post_init__(self) -> None:
        self._j2 = self.model.zonals.get(2, 0.0)
        r, v = eci_from_mean_elements(self.mean0, self.model.mu, self._j2, self.model.re_m)
        self._t = self.t0_s
        self._x = np.concatenate([r, v])

    def state(self, t_s: float) -> NDArray:
        """Desired ECI state [r_m, v_mps] at t_s."""
        m = self.model
        if self.kind == "mean":
            el = propagate_mean(self.mean0, t_s - self.t0_s, m.mu, self._j2, m.re_m)
            return np.concatenate(eci_from_mean_elements(el, m.mu, self._j2, m.re_m))
        if t_s < self._t - 1e-9:
            self.__post_init__()
        if t_s > self._t:
            self._x = propagate(self._x, self._t, t_s, m).final[0]
            self._t = t_s
        return self._x.copy()
