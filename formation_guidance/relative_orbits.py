"""HCW reference relative orbits in the chief's LVLH frame: ATO and PCO formations.

PCO uses the projected-circle form of Sengupta 2003 Eq. 3.12 (c3 = 0, beta0 = alpha0):
x = rho/2 sin(n t + a0), y = rho cos(n t + a0), z = rho sin(n t + a0). Eyer & Damaren 2009
Eq. 2 as printed puts y and z in phase, which is not a projected circle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from formation_guidance.errors import ScenarioError


def ato_state(separation_m: float) -> NDArray:
    """Along-track orbit: the deputy ``separation_m`` ahead of the chief (y > 0), at rest."""
    return np.array([0.0, separation_m, 0.0, 0.0, 0.0, 0.0])


def pco_state(radius_m: float, phase_rad: float, n: float, t_s: float) -> NDArray:
    """Projected circular orbit of radius rho at time t (Sengupta 2003 Eqs 3.12a-f)."""
    ang = n * t_s + phase_rad
    s, c = np.sin(ang), np.cos(ang)
    rho = radius_m
    return np.array([rho / 2 * s, rho * c, rho * s, rho / 2 * n * c, -rho * n * s, rho * n * c])


@dataclass(frozen=True)
class FormationSpec:
    """A deputy's relative orbit: type plus its parameters (SI, radians)."""

    type: str
    params: dict[str, Any] = field(default_factory=dict)

    def lvlh_state(self, n: float, t_s: float) -> NDArray:
        """Reference LVLH state [r_m, v_mps] at time t (only for ato, pco, lvlh)."""
        if self.type == "ato":
            return ato_state(self.params["separation_m"])
        if self.type == "pco":
            return pco_state(self.params["radius_m"], self.params["phase_rad"], n, t_s)
        if self.type == "lvlh":
            return np.concatenate([self.params["r_m"], self.params["v_mps"]])
        raise ScenarioError(f"a '{self.type}' formation has no LVLH reference state")
