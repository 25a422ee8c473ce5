"""STM-optimised two-impulse reconfiguration (Eyer & Damaren 2009 Sections 4-6).

The impulses come from the HCW solve of Eq. 14 for given start times (t1, t2); the times are
chosen against the nonlinear J2-J6 finite-burn model: a design-space grid (Figs 2-5) flown
with the ensemble propagator finds the feasible islands, then SLSQP from every island
minimises the total delta-v subject to |x~_i| <= pos_tol, |v~_i| <= vel_tol, t0 <= t1 < t2,
burns not overlapping and the second ending by t_f.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage, optimize

from formation_guidance.errors import PlanningError
from formation_guidance.two_impulse import TwoImpulseProblem, dv_total


@dataclass(frozen=True)
class DesignSpace:
    """Grid over start times (relative to t0): linear dv, nonlinear overshoot, feasibility.

    Arrays are (n1, n2) over ``t1_s`` x ``t2_s``; NaN where the timing is invalid (t1 >= t2,
    burns overlapping or ending after t_f, or [B1 B2] singular).
    """

    t1_s: NDArray
    t2_s: NDArray
    dv_mps: NDArray
    err: NDArray  # (n1, n2, 6) [x~, v~]
    valid: NDArray
    feasible: NDArray

    def islands(self) -> list[tuple[float, float]]:
        """Start times of the least-dv grid point of every connected feasible island."""
        labels, count = ndimage.label(self.feasible)
        starts = []
        for k in range(1, count + 1):
            dv = np.where(labels == k, self.dv_mps, np.inf)
            i, j = np.unravel_index(np.argmin(dv), dv.shape)
            starts.append((float(self.t1_s[i]), float(self.t2_s[j])))
        return starts


def explore(problem: TwoImpulseProblem, t1_s: NDArray, t2_s: NDArray) -> DesignSpace:
    """Fly Eq. 14's impulses for every valid grid pair (one ensemble); Figs 2-5."""
    T1, T2 = np.meshgrid(np.asarray(t1_s, float), np.asarray(t2_s, float), indexing="ij")
    a1, a2 = problem.t0_s + T1.ravel(), problem.t0_s + T2.ravel()
    u = problem.linear_impulses_grid(a1, a2)
    valid = (a1 < a2) & np.all(np.isfinite(u), axis=1)
    margins = problem.burn_margins(np.stack([a1, a2], axis=1), np.nan_to_num(u))
    valid &= np.all(margins >= 0.0, axis=1)
    idx = np.flatnonzero(valid)
    err = np.full((a1.size, 6), np.nan)
    err[idx] = problem.overshoot([((a1[k], a2[k]), u[k]) for k in idx])
    dv = np.where(valid, dv_total(np.nan_to_num(u)), np.nan)
    feasible = np.zeros(a1.size, bool)
    feasible[idx] = problem.violation(err[idx]) <= 0.0
    shape = T1.shape
    return DesignSpace(
        np.asarray(t1_s, float),
        np.asarray(t2_s, float),
        dv.reshape(shape),
        err.reshape(*shape, 6),
        valid.reshape(shape),
        feasible.reshape(shape),
    )


@dataclass
class StmSolution:
    """Result of the paper's method: start times (relative to t0), impulses, outcome, cost."""

    t1_s: float
    t2_s: float
    u: NDArray  # [dv1; dv2] LVLH m/s
    err: NDArray  # [x~, v~] in the search integrator
    dv_mps: float
    feasible: bool
    propagations: int
    wall_s: float
    starts: list[tuple[float, float]] = field(default_factory=list)
    history: list[dict] = field(default_factory=list)


class _Evaluator:
    """Cached Eq. 14 + nonlinear overshoot at (t1, t2) (relative s), with batched FD gradients."""

    def __init__(self, problem: TwoImpulseProblem, step_s: float) -> None:
        self.p = problem
        self.h = step_s
        self.cache: dict[tuple[float, float], tuple[NDArray, NDArray]] = {}

    def _key(self, x: NDArray) -> tuple[float, float]:
        return (round(float(x[0]), 9), round(float(x[1]), 9))

    def batch(self, points: list[NDArray]) -> list[tuple[NDArray, NDArray]]:
        todo = []
        for x in points:
            k = self._key(x)
            if k not in self.cache and k not in [self._key(y) for y in todo]:
                todo.append(np.asarray(x, float))
        cases, keys = [], []
        for x in todo:
            a = self.p.t0_s + x
            u = self.p.linear_impulses(a[0], a[1])
            if not np.all(np.isfinite(u)):
                self.cache[self._key(x)] = (u, np.full(6, 1e3))
                continue
            cases.append(((a[0], a[1]), u))
            keys.append(self._key(x))
        for k, (t, u), e in zip(keys, cases, self.p.overshoot(cases), strict=True):
            self.cache[k] = (u, e)
        return [self.cache[self._key(x)] for x in points]

    def at(self, x: NDArray) -> tuple[NDArray, NDArray]:
        return self.batch([x])[0]

    def constraints(self, x: NDArray) -> NDArray:
        """SLSQP inequality values (>= 0 feasible): overshoot bounds and burn timing."""
        u, e = self.at(x)
        p = self.p
        tol = np.r_[np.full(3, p.pos_tol_m), np.full(3, p.vel_tol_mps)]
        scale = np.r_[np.full(3, p.pos_tol_m), np.full(3, p.vel_tol_mps)]
        margins = p.burn_margins(p.t0_s + np.asarray(x)[None, :], np.nan_to_num(u)[None, :])[0]
        return np.r_[(tol - e) / scale, (tol + e) / scale, margins / 100.0]

    def constraint_jac(self, x: NDArray) -> NDArray:
        x = np.asarray(x, float)
        pts = [x, x + [self.h, 0.0], x + [0.0, self.h]]
        self.batch(pts)
        c0 = self.constraints(pts[0])
        return np.stack([(self.constraints(pts[1]) - c0) / self.h, (self.constraints(pts[2]) - c0) / self.h], axis=1)

    def dv(self, x: NDArray) -> float:
        a = self.p.t0_s + np.asarray(x, float)
        u = self.p.linear_impulses(a[0], a[1])
        return float(dv_total(u)) if np.all(np.isfinite(u)) else 1e3


def default_grid(problem: TwoImpulseProblem, n1: int = 24, n2: int = 48) -> tuple[NDArray, NDArray]:
    """Start-time grids (relative s): t1 over the first half, t2 over the whole manoeuvre."""
    D = problem.duration_s
    return np.linspace(0.0, 0.5 * D, n1), np.linspace(0.0, D, n2)


def optimize_stm(
    problem: TwoImpulseProblem,
    *,
    grid: tuple[NDArray, NDArray] | None = None,
    space: DesignSpace | None = None,
    fd_step_s: float = 0.5,
    max_iter: int = 30,
) -> StmSolution:
    """Eyer & Damaren 2009 Section 4: SLSQP over (t1, t2) from every feasible island, keep the best.

    Without a feasible grid point, starts from the three least-violating grid points.
    """
    t_start = time.perf_counter()
    props0 = problem.propagations
    if space is None:
        space = explore(problem, *(grid or default_grid(problem)))
    starts = space.islands()
    if not starts:
        viol = np.where(space.valid, problem.violation(space.err.reshape(-1, 6)).reshape(space.valid.shape), np.inf)
        order = np.argsort(viol, axis=None)[:3]
        starts = [
            (float(space.t1_s[i]), float(space.t2_s[j]))
            for i, j in zip(*np.unravel_index(order, viol.shape), strict=True)
            if np.isfinite(viol[i, j])
        ]
    ev = _Evaluator(problem, fd_step_s)
    best: tuple | None = None
    history = []
    for s in starts:
        res = optimize.minimize(
            ev.dv,
            np.array(s),
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": ev.constraints, "jac": ev.constraint_jac}],
            options={"maxiter": max_iter, "ftol": 1e-9},
        )
        x = res.x
        u, e = ev.at(x)
        feas = bool(np.all(np.isfinite(u)) and np.all(ev.constraints(x) >= -1e-9))
        dv = float(dv_total(u))
        history.append({"start_s": s, "t_s": (float(x[0]), float(x[1])), "dv_mps": dv, "feasible": feas, "nit": int(res.nit)})
        if best is None or (feas, -dv) > (best[0], -best[1]):
            best = (feas, dv, x, u, e)
    if best is None:
        raise PlanningError("the design space has no valid impulse timing")
    feas, dv, x, u, e = best
    return StmSolution(
        float(x[0]), float(x[1]), u, e, dv, feas, problem.propagations - props0,
        time.perf_counter() - t_start, starts, history,
    )  # fmt: skip
