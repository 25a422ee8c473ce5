"""HCW reference relative orbits in the chief's LVLH frame: ATO and PCO formations.

PCO uses the projected-circle form of Sengupta 2003 Eq. 3.12 (c3 = 0, beta0 = alpha0):
x = rho/2 sin(n t + a0), y = rho cos(n t + a0), z = rho sin(n t + a0). Eyer & Damaren 2009
Eq. 2 as printed puts y and z in phase, which is not a projected circle.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def ato_state(separation_m: float) -> NDArray:
    """Along-track orbit: the deputy ``separation_m`` ahead of the chief (y > 0), at rest."""
    return np.array([0.0, separation_m, 0.0, 0.0, 0.0, 0.0])


def pco_state(radius_m: float, phase_rad: float, n: float, t_s: float) -> NDArray:
    """Projected circular orbit of radius rho at time t (Sengupta 2003 Eqs 3.12a-f)."""
    ang = n * t_s + phase_rad
    s, c = np.sin(ang), np.cos(ang)
    rho = radius_m
    return np.array([rho / 2 * s, rho * c, rho * s, rho / 2 * n * c, -rho * n * s, rho * n * c])
