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

import numpy as np
from numpy.typing import NDArray

from formation_guidance.elements import elements_from_eci
from formation_guidance.gravity import GravityModel
from formation_guidance.relative_orbits import FormationSpec


@dataclass(frozen=True)
class Thruster:
    """Thrust acceleration limit (m/s^2); optional mass (kg), Isp (s) and the delta-v budget
    (m/s) beyond which the simulator delivers no thrust."""

    accel_max_mps2: float
    mass_kg: float | None = None
    isp_s: float | None = None
    dv_budget_mps: float | None = None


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
    # The formation the deputy starts in, for methods defined between formations (the
    # baseline of Eyer & Damaren 2009 Table 1); None when only navigation knows the start.
    initial: FormationSpec | None = None

    @property
    def accel_max_mps2(self) -> float:
        return self.thruster.accel_max_mps2

    def window_s(self, chief0: NDArray) -> float:
        """Manoeuvre duration (s) planned from the chief's ECI state ``chief0``."""
        if self.duration_s is not None:
            return float(self.duration_s)
        n = elements_from_eci(chief0[:3], chief0[3:], self.gravity.mu).mean_motion(self.gravity.mu)
        return float(self.periods) * 2.0 * math.pi / n

    def meets(self, err_lvlh: NDArray) -> bool:
        """Whether an LVLH error [x~, v~] meets this task's tolerances (``within_tolerance``)."""
        return within_tolerance(err_lvlh, self.pos_tol_m, self.vel_tol_mps)


def _tolerances(pos_tol_m: float, vel_tol_mps: float) -> NDArray:
    return np.r_[np.full(3, pos_tol_m), np.full(3, vel_tol_mps)]


def within_tolerance(err_lvlh: NDArray, pos_tol_m: float, vel_tol_mps: float) -> bool:
    """The one tolerance check: every LVLH component of [x~ (m), v~ (m/s)] within its
    tolerance, |x~_i| <= pos_tol and |v~_i| <= vel_tol (Eyer & Damaren 2009 Section 4)."""
    err = np.asarray(err_lvlh, dtype=float)
    return bool(np.all(np.abs(err) <= _tolerances(pos_tol_m, vel_tol_mps)))


def tolerance_excess(err_lvlh: NDArray, pos_tol_m: float, vel_tol_mps: float) -> NDArray:
    """Largest scaled excess max_i(|x~_i| / pos_tol, |v~_i| / vel_tol) - 1 per row of
    (..., 6) errors: <= 0 where ``within_tolerance`` holds (the optimisers' constraint)."""
    err = np.atleast_2d(np.asarray(err_lvlh, dtype=float))
    return np.max(np.abs(err) / _tolerances(pos_tol_m, vel_tol_mps), axis=1) - 1.0
