"""Baseline impulsive reconfigurations of Eyer & Damaren 2009 Table 1.

Lovell & Tragesser 2004 (ATO -> ATO, ATO -> PCO) and Vaddi et al. 2005 (PCO -> PCO): LVLH
impulses at fixed phase angles beta of the relative orbit, n the HCW rate. Conventions
(the printed table leaves them open; see docs/eyer_damaren.md):

- beta = 0 is the start of the manoeuvre for ATO -> ATO and ATO -> PCO; impulse k is at
  t0 + beta_k / n. ATO -> ATO spreads over N = ``periods`` orbits (beta = 0 and 2 pi N).
- c2 of Table 1 is the along-track offset (the ATO separation), c1 the PCO radius.
- PCO -> PCO: Vaddi's beta = 0 is where x-dot and z-dot of the Sengupta 2003 Eq. 3.12 PCO are
  both negative, i.e. its phase n t + a0 = pi; the element differences of the two PCOs are
  |dq| = d(rho) / (2a) and |(di, dOmega sin i)| = d(rho) / a, gamma = sqrt(a / mu) with
  n = sqrt(mu / a^3). (Table 1 prints dq1^2 + dq1^2 and 2 nu for dq1^2 + dq2^2 and 2 gamma.)
- The target of the baseline is where its impulses land in the HCW model at t_f. For
  ATO -> ATO and PCO -> PCO that is the scenario's target; for ATO -> PCO Table 1 fixes the
  final phase (Eq. 3.12 phase -pi/2 at t_f, with z = -2x: the mirror image of Eq. 3.12's
  circle, as the printed z impulse gives), whatever phase the scenario asks for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation_guidance.errors import PlanningError
from formation_guidance.hcw import hcw_stm
from formation_guidance.problem import GuidanceSpec


@dataclass(frozen=True)
class BaselineManeuver:
    """Impulses (absolute t, LVLH dv) and the HCW landing state at t_f."""

    kind: str
    impulses: list[tuple[float, NDArray]]
    hcw_final: NDArray

    @property
    def dv_mps(self) -> float:
        return float(sum(np.linalg.norm(dv) for _, dv in self.impulses))


def hcw_fly(n: float, x0: NDArray, t0: float, impulses, tf: float) -> NDArray:
    """Final HCW state at tf of x0 at t0 with impulses (t, dv) applied (Eq. 13)."""
    x, t = np.asarray(x0, float).copy(), t0
    for tk, dv in sorted(impulses, key=lambda i: i[0]):
        x = hcw_stm(n, tk - t) @ x
        x[3:] += dv
        t = tk
    return hcw_stm(n, tf - t) @ x


def baseline_maneuver(
    spec: GuidanceSpec, n: float, x0_lvlh: NDArray, t0_s: float, tf_s: float, periods: float
) -> BaselineManeuver:
    """Table 1 impulses for a deputy's ATO/PCO initial and target formations."""
    if spec.initial is None:
        raise PlanningError(f"deputy '{spec.deputy}': the baseline needs its initial formation")
    a, b = spec.initial.type, spec.target.type
    kind = f"{a}->{b}"
    T = 2.0 * math.pi / n
    ey, ez, ex = np.array([0, 1.0, 0]), np.array([0, 0, 1.0]), np.array([1.0, 0, 0])
    if kind == "ato->ato":
        N = round(periods)
        if N < 1 or abs(periods - N) > 1e-9:
            raise PlanningError(
                f"baseline ato->ato: maneuver.periods must be whole, got {periods}"
            )
        dc2 = spec.target.params["separation_m"] - spec.initial.params["separation_m"]
        dvy = n * dc2 / (6.0 * N * math.pi)
        imps = [(t0_s, -dvy * ey), (t0_s + N * T, dvy * ey)]
    elif kind == "ato->pco":
        if abs(tf_s - t0_s - T) > 1e-6 * T:
            raise PlanningError("baseline ato->pco: the manoeuvre must last one period")
        dc1 = spec.target.params["radius_m"]
        dc2 = -spec.initial.params["separation_m"]
        w = n
        imps = [
            (t0_s, (w * dc1 / 16 - w * dc2 / (6 * math.pi)) * ey),
            (t0_s + T / 4, -w * dc1 * ez),
            (t0_s + T / 2, -w * dc1 / 8 * ey),
            (t0_s + T, (w * dc1 / 16 + w * dc2 / (6 * math.pi)) * ey),
        ]
    elif kind == "pco->pco":
        p_i, p_f = spec.initial.params, spec.target.params
        if abs(math.remainder(p_i["phase_rad"] - p_f["phase_rad"], 2 * math.pi)) > 1e-9:
            raise PlanningError("baseline pco->pco: initial and target phase_deg must be equal")
        a_m = (1.0 / n**2) ** (1 / 3)  # mu^(1/3) cancels: only n a gamma = 1 matters below
        gamma = 1.0 / (n * a_m)
        d_rho = p_f["radius_m"] - p_i["radius_m"]
        dq = abs(d_rho) / (2 * a_m)
        di = abs(d_rho) / a_m
        sign = 1.0 if d_rho >= 0 else -1.0
        # First impulse where the Eq. 3.12 phase n t + a0 is pi (mod 2 pi).
        t1 = t0_s + ((math.pi - p_i["phase_rad"] - n * t0_s) % (2 * math.pi)) / n
        imps = [
            (t1, sign * (-dq / (2 * gamma) * ex - di / gamma * ez)),
            (t1 + T / 2, sign * dq / (2 * gamma) * ex),
        ]
    else:
        raise PlanningError(
            f"baseline: Eyer & Damaren 2009 Table 1 covers ato->ato, ato->pco and pco->pco, "
            f"not {kind}"
        )
    last = max(t for t, _ in imps)
    if last > tf_s + 1e-6:
        raise PlanningError(
            f"baseline {kind}: the last impulse at {last - t0_s:.1f}s is after the manoeuvre "
            f"end {tf_s - t0_s:.1f}s"
        )
    return BaselineManeuver(kind, imps, hcw_fly(n, x0_lvlh, t0_s, imps, tf_s))


def finite_burn_times(
    impulses: list[tuple[float, NDArray]], accel_max_mps2: float, tf_s: float
) -> list[tuple[float, NDArray]]:
    """Burn start times: each burn starts at its impulse time, except that one which would
    end after t_f ends at t_f instead (all burns stay inside the manoeuvre)."""
    out = []
    for t, dv in impulses:
        t_on = float(np.linalg.norm(dv)) / accel_max_mps2
        out.append((min(t, tf_s - t_on), dv))
    return out
