"""Studies over STM-optimised solutions: Pareto frontier (dv vs position tolerance), timing
sensitivity (Eyer & Damaren 2009 Table 6) and thrust magnitude/pointing error sensitivity.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from formation_guidance.stm_paper import DesignSpace, StmSolution, optimize_stm
from formation_guidance.two_impulse import TwoImpulseProblem, rotation_about


def pareto_front(
    problem: TwoImpulseProblem, pos_tols_m: Sequence[float], space: DesignSpace
) -> list[StmSolution]:
    """Eyer & Damaren 2009 Figs 6-8: the paper method for each position tolerance (sweep
    them in increasing order so each can start from the tighter solutions)."""
    saved = problem.pos_tol_m
    out: list[StmSolution] = []
    try:
        for tol in pos_tols_m:
            problem.pos_tol_m = float(tol)
            # Warm start from the solutions at the other tolerances seen so far: a point
            # feasible at a tighter tolerance is feasible at a looser one.
            warm = [(s.t1_s, s.t2_s) for s in out if s.feasible]
            out.append(optimize_stm(problem, space=space, extra_starts=warm[-2:]))
    finally:
        problem.pos_tol_m = saved
    return out


def timing_sensitivity(
    problem: TwoImpulseProblem, t_imp: tuple[float, float], u: NDArray, shifts_s=(-10, 0, 10)
) -> tuple[NDArray, NDArray]:
    """Eyer & Damaren 2009 Table 6: Ex (len, len), rows dt1 and columns dt2, same impulses.

    A shifted start before t0 is held at t0 (the flight starts there); the second array
    marks those cells.
    """
    cases, clipped = [], []
    for d1 in shifts_s:
        for d2 in shifts_s:
            t1 = t_imp[0] + d1
            clipped.append(t1 < problem.t0_s)
            cases.append(((max(t1, problem.t0_s), t_imp[1] + d2), u))
    err = problem.overshoot(cases)
    shape = (len(shifts_s), len(shifts_s))
    return np.linalg.norm(err[:, :3], axis=1).reshape(shape), np.array(clipped).reshape(shape)


def thrust_error_sensitivity(
    problem: TwoImpulseProblem,
    t_imp: tuple[float, float],
    u: NDArray,
    mag_error: float = 0.01,
    pointing_deg: float = 0.1,
) -> dict[str, float]:
    """Ex under a thrust-magnitude error (both signs) and a pointing error (about each LVLH
    axis, both signs, the same rotation on both burns): worst case of each, and nominal."""
    mags = [1.0 + mag_error, 1.0 - mag_error]
    rots = [
        rotation_about(np.eye(3)[k], s * np.radians(pointing_deg))
        for k in range(3)
        for s in (1, -1)
    ]
    e_mag = [problem.overshoot([(t_imp, u)], accel_scale=m)[0] for m in mags]
    e_rot = [problem.overshoot([(t_imp, u)], rot=r)[0] for r in rots]
    nominal = problem.overshoot([(t_imp, u)])[0]
    return {
        "nominal_Ex_m": float(np.linalg.norm(nominal[:3])),
        "magnitude_Ex_m": max(float(np.linalg.norm(e[:3])) for e in e_mag),
        "pointing_Ex_m": max(float(np.linalg.norm(e[:3])) for e in e_rot),
    }
