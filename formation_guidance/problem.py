"""The onboard guidance problem: what planners and executives need, and no more.

A flight computer knows its deputy, the target formation, the window, its thruster and the
gravity model it plans with, but not any true initial state: the states to plan from come
from navigation at run time. ``GuidanceSpec`` is that knowledge; it is built once at the edge,
from a scenario (``Scenario.guidance_spec``) or from the guidance node's parameters, and the
planners and executives take it instead of the scenario.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from numpy.typing import NDArray

from formation_guidance.elements import elements_from_eci
from formation_guidance.formations import FormationSpec
from formation_guidance.gravity import GravityModel


@dataclass(frozen=True)
class Thruster:
    """Thrust acceleration limit (m/s^2); optional mass (kg) and Isp (s)."""

    accel_max_mps2: float
    mass_kg: float | None = None
    isp_s: float | None = None


@dataclass(frozen=True)
class GuidanceSpec:
    """One deputy's guidance task (SI units).

    The window is ``duration_s``, or ``periods`` of the chief's osculating orbit at the plan
    epoch when no duration is given. ``options`` are the method's own keys (``maneuver.*`` of
    the scenario: t1_s, t2_s, control_period_s, gains, desired, ...).
    """

    deputy: str
    method: str
    target: FormationSpec
    thruster: Thruster
    gravity: GravityModel
    duration_s: float | None = None
    periods: float | None = 1.0
    pos_tol_m: float = 2.5
    vel_tol_mps: float = 0.1
    options: Mapping[str, Any] = field(default_factory=dict)
    chief: str = "chief"
    name: str = ""  # what plans call their scenario

    @property
    def accel_max_mps2(self) -> float:
        return self.thruster.accel_max_mps2

    def window_s(self, chief0: NDArray) -> float:
        """Manoeuvre duration (s) planned from the chief's ECI state ``chief0``."""
        if self.duration_s is not None:
            return float(self.duration_s)
        n = elements_from_eci(chief0[:3], chief0[3:], self.gravity.mu).mean_motion(self.gravity.mu)
        return float(self.periods) * 2.0 * math.pi / n
