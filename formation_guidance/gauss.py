"""Gauss's variational equations for velocity impulses in classical (mean) elements.

Sengupta 2003 Eq. 2.21 and Sec. 5.2.1 (Vadali 1999 Eq. 26, B(e)): an impulse dv = u dt in
the spacecraft's own (r, theta, h) axes changes the elements by d(a, e, i, RAAN, argp, M) =
G(e) dv. The matrix is the one of the mean-element feedback law
(``mean_oe_feedback.gauss_matrix``: one implementation); this module gives it the impulse
reading and the mean-element coasting with the secular rates (``mean_elements.propagate_mean``,
Sengupta Eqs 2.15) between impulses. G is evaluated at the mean elements, as Vadali 1999 and
Sengupta Sec. 5.2.3 do ("this may not be precise but proves useful").

The rows for argp and M carry 1 / e (singular for circular orbits; their sum is regular).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from formation_guidance.constants import MU_EARTH, R_EARTH
from formation_guidance.elements import OrbitalElements, eci_from_elements, elements_from_eci
from formation_guidance.formation_design import add_differences
from formation_guidance.frames import dcm_lvlh_eci
from formation_guidance.mean_elements import (
    J2_EARTH,
    eci_from_mean_elements,
    mean_elements_from_eci,
)
from formation_guidance.mean_oe_feedback import gauss_matrix


def gauss_matrix_classical(el: OrbitalElements, mu: float = MU_EARTH) -> NDArray:
    """G (6 x 3): d(a_m, e, i, RAAN, argp, M) per RTN velocity impulse (m/s) at ``el``
    (Sengupta 2003 Eq. 2.21, Vadali 1999 Eq. 26; the same matrix as the acceleration form)."""
    return gauss_matrix(el, mu)


def apply_impulse_mean(
    el: OrbitalElements, dv_rtn_mps: NDArray, mu: float = MU_EARTH
) -> OrbitalElements:
    """Elements just after an RTN impulse, to first order: el + G(el) dv (Sec. 5.2.1)."""
    return add_differences(el, gauss_matrix_classical(el, mu) @ np.asarray(dv_rtn_mps, float))


def apply_impulse_kepler(
    el: OrbitalElements, dv_rtn_mps: NDArray, mu: float = MU_EARTH
) -> OrbitalElements:
    """Elements just after an RTN impulse, exactly in two-body terms: the elements' ECI state
    with dv added to its velocity (what Eq. 2.21 linearises; Sengupta 2003 Sec. 5.2.3 flies
    mean-element impulses this way). Angles continue ``el``'s revolutions."""
    r, v = eci_from_elements(el, mu)
    new = elements_from_eci(r, v + dcm_rtn_eci(r, v).T @ np.asarray(dv_rtn_mps, float), mu)
    d = new.as_array() - el.as_array()
    d[2:] = (d[2:] + np.pi) % (2 * np.pi) - np.pi
    return add_differences(el, d)


def apply_impulse_osculating(
    el: OrbitalElements,
    dv_rtn_mps: NDArray,
    mu: float = MU_EARTH,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
) -> OrbitalElements:
    """Mean elements just after a physical impulse: the osculating (Brouwer) state of the
    mean elements ``el``, dv added to its velocity in its own RTN axes, back to mean
    elements. What a burn does to mean elements; Eq. 2.21 and ``apply_impulse_kepler`` act on
    the mean state instead (the thesis's model), which differs by O(J2) of the jump."""
    r, v = eci_from_mean_elements(el, mu, j2, re_m)
    kick = dcm_rtn_eci(r, v).T @ np.asarray(dv_rtn_mps, float)
    new = mean_elements_from_eci(r, v + kick, mu, j2, re_m)
    d = new.as_array() - el.as_array()
    d[2:] = (d[2:] + np.pi) % (2 * np.pi) - np.pi
    return add_differences(el, d)


def dcm_rtn_eci(r_eci_m: NDArray, v_eci_mps: NDArray) -> NDArray:
    """ECI -> a spacecraft's own (r, theta, h) axes, rows in ECI: the LVLH construction of
    ``frames.dcm_lvlh_eci`` applied to that spacecraft's state."""
    return dcm_lvlh_eci(r_eci_m, v_eci_mps)
