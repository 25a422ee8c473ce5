"""STM-optimised two-impulse reconfiguration: the paper method (Eyer & Damaren 2009 Sec. 4-8).

The impulses come from the HCW solve of Eq. 14 for start times (t1, t2); the times are
chosen against the nonlinear J2-J6 finite-burn model. A design-space grid (Figs 2-5) flown
with the ensemble propagator finds the feasible islands, then SLSQP from every island
minimises the total delta-v subject to |x~_i| <= pos_tol, |v~_i| <= vel_tol, t0 <= t1,
burns not overlapping and the second ending by t_f. Beyond the paper: ``stm_corrected``;
studies over these solutions: ``stm_studies``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage, optimize

from formation_guidance.errors import PlanningError
from formation_guidance.two_impulse import TwoImpulseProblem, dv_total

TOL_MARGIN = 1e-5  # relative tightening of the tolerances inside the search (see _Sqp)


@dataclass(frozen=True)
class DesignSpace:
    """Grid over start times (relative to t0): linear dv and nonlinear overshoot (Figs 2-5).

    Arrays are (n1, n2) over ``t1_s`` x ``t2_s``; ``valid`` is False (dv, err NaN) where the
    timing is invalid (t1 >= t2, burns overlapping or ending after t_f, [B1 B2] singular).
    """

    t1_s: NDArray
    t2_s: NDArray
    dv_mps: NDArray
    err: NDArray  # (n1, n2, 6) [x~, v~]
    valid: NDArray
    propagations: int
    wall_s: float

    def violation(self, problem: TwoImpulseProblem) -> NDArray:
        """(n1, n2) largest constraint excess at the problem's tolerances, inf where invalid."""
        v = np.full(self.valid.shape, np.inf)
        v[self.valid] = problem.violation(self.err[self.valid])
        return v

    def starts(
        self, problem: TwoImpulseProblem, max_starts: int = 3, near: float = 2.0
    ) -> list[tuple[float, float]]:
        """SQP start points (relative s), cheapest first: the least-dv point of each feasible
        island and each local minimum of the violation within ``near`` (scaled: x~ up to
        (1 + near) tol). Islands narrower than the grid show up as such near-feasible minima.
        Without any: the least-violating valid point.
        """
        v = self.violation(problem)
        labels, count = ndimage.label(v <= 0.0)
        cands = []
        for k in range(1, count + 1):
            dv = np.where(labels == k, self.dv_mps, np.inf)
            i, j = np.unravel_index(np.argmin(dv), dv.shape)
            cands.append((float(dv[i, j]), i, j))
        local = (v == ndimage.minimum_filter(v, size=3, mode="constant", cval=np.inf)) & (
            (v > 0.0) & (v <= near)
        )
        cands += [
            (float(self.dv_mps[i, j]), i, j) for i, j in zip(*np.nonzero(local), strict=True)
        ]
        if not cands and np.isfinite(v).any():
            i, j = np.unravel_index(np.argmin(v), v.shape)
            cands = [(float(self.dv_mps[i, j]), i, j)]
        cands.sort()
        return [(float(self.t1_s[i]), float(self.t2_s[j])) for _, i, j in cands[:max_starts]]


def default_grid(problem: TwoImpulseProblem, per_period: int = 16) -> tuple[NDArray, NDArray]:
    """Start-time grids (relative s), ``per_period`` steps per orbit: t1 over the first half
    of the manoeuvre, t2 over all of it (9 x 17 points for one orbit)."""
    D = problem.duration_s
    steps = max(4, round(per_period * D * problem.n / (2 * np.pi)))
    return np.linspace(0.0, 0.5 * D, steps // 2 + 1), np.linspace(0.0, D, steps + 1)


def explore(
    problem: TwoImpulseProblem, t1_s: NDArray, t2_s: NDArray, dv_cap: float | None = 3.0
) -> DesignSpace:
    """Fly Eq. 14's impulses for every valid grid pair in one ensemble (Figs 2-5).

    The HCW dv is analytic, so pairs costing more than ``dv_cap`` times the cheapest valid
    pair (the slopes of the singular ridge of Fig. 2) are not flown and count as invalid.
    """
    start, props0 = time.perf_counter(), problem.propagations
    T1, T2 = np.meshgrid(np.asarray(t1_s, float), np.asarray(t2_s, float), indexing="ij")
    a1, a2 = problem.t0_s + T1.ravel(), problem.t0_s + T2.ravel()
    u = problem.linear_impulses_grid(a1, a2)
    valid = (a1 < a2) & np.all(np.isfinite(u), axis=1)
    margins = problem.timing_margins(np.stack([a1, a2], axis=1), np.nan_to_num(u))
    valid &= np.all(margins >= 0.0, axis=1)
    if dv_cap is not None and valid.any():
        dv_all = dv_total(np.nan_to_num(u))
        valid &= dv_all <= dv_cap * dv_all[valid].min()
    idx = np.flatnonzero(valid)
    err = np.full((a1.size, 6), np.nan)
    err[idx] = problem.overshoot([((a1[k], a2[k]), u[k]) for k in idx])
    dv = np.where(valid, dv_total(np.nan_to_num(u)), np.nan)
    return DesignSpace(
        np.asarray(t1_s, float),
        np.asarray(t2_s, float),
        dv.reshape(T1.shape),
        err.reshape(*T1.shape, 6),
        valid.reshape(T1.shape),
        problem.propagations - props0,
        time.perf_counter() - start,
    )


@dataclass
class StmSolution:
    """A two-impulse solution: start times (relative to t0), LVLH impulses, outcome, cost."""

    t1_s: float
    t2_s: float
    u: NDArray  # [dv1; dv2] LVLH m/s
    err: NDArray  # [x~, v~] with the search integrator
    dv_mps: float
    feasible: bool
    propagations: int
    wall_s: float
    starts: list[tuple[float, float]] = field(default_factory=list)
    history: list[dict] = field(default_factory=list)

    @property
    def Ex_m(self) -> float:
        return float(np.linalg.norm(self.err[:3]))


class _Sqp:
    """Trust-region SQP over (t1, t2) (relative s) with one propagation per iteration.

    The objective (HCW dv of Eq. 14) and the timing margins are analytic and used exactly;
    the overshoot x~(t1, t2) is linearised, its Jacobian taken by forward differences at the
    start (two propagations, one ensemble) and then updated by Broyden's rule from each new
    flight. Each quadratic subproblem is solved on those models by SLSQP (no propagation).
    """

    def __init__(self, problem: TwoImpulseProblem, fd_step_s: float) -> None:
        self.p = problem
        self.h = fd_step_s
        tol = np.r_[np.full(3, problem.pos_tol_m), np.full(3, problem.vel_tol_mps)]
        # The search integrator and the plan integrator that re-flies the optimum differ by
        # ~1e-6 m; an optimum on the constraint boundary must stay inside it when re-flown.
        self.tol = tol * (1.0 - TOL_MARGIN)
        self.debug = False

    def lin(self, x: NDArray) -> NDArray:
        p = self.p
        return p.linear_impulses(p.t0_s + x[0], p.t0_s + x[1])

    def dv(self, x: NDArray) -> float:
        u = self.lin(x)
        return float(dv_total(u)) if np.all(np.isfinite(u)) else 1e3

    def margins(self, x: NDArray) -> NDArray:
        u = self.lin(x)
        if not np.all(np.isfinite(u)):
            return np.full(3, -1e3)
        return self.p.timing_margins(self.p.t0_s + x[None, :], u[None, :])[0]

    def fly(self, xs: Sequence[NDArray]) -> NDArray:
        p = self.p
        return p.overshoot([(tuple(p.t0_s + x), self.lin(x)) for x in xs])

    def violation(self, e: NDArray) -> float:
        """Largest scaled excess over the (margined) tolerances; <= 0 is feasible."""
        return float(np.max(np.abs(np.ravel(e)) / self.tol) - 1.0)

    def run(self, x0: NDArray, max_iter: int, radius_s: float) -> tuple[NDArray, NDArray, int]:
        x = np.asarray(x0, float)
        if np.any(self.margins(x) < 0):
            raise PlanningError(f"SQP start {x} has invalid burn timing")
        ex, ey = np.array([self.h, 0.0]), np.array([0.0, self.h])
        pts = [x, x + ex, x + ey]
        if np.any(self.margins(pts[1]) < 0):
            pts[1] = x - ex
        if np.any(self.margins(pts[2]) < 0):
            pts[2] = x - ey
        e3 = self.fly(pts)
        e = e3[0]
        J = np.stack([(e3[k] - e) / (pts[k] - x)[k - 1] for k in (1, 2)], axis=1)
        it = 0
        for it in range(1, max_iter + 1):
            d = self._subproblem(x, e, J, radius_s)
            if d is None:
                break
            for _ in range(10):  # SLSQP honours the timing bounds only to its tolerance
                if np.all(self.margins(x + d) >= 0.0):
                    break
                d = 0.5 * d
            else:
                break
            x_new = x + d
            if self.debug:
                print("sqp", it, x, self.violation(e), self.dv(x), d, radius_s)
            e_new = self.fly([x_new])[0]
            pred = e + J @ d
            if float(d @ d) == 0.0:
                break
            J = J + np.outer(e_new - pred, d) / float(d @ d)
            v_old, v_new = self.violation(e), self.violation(e_new)
            better = (v_new <= 0 and (v_old > 0 or self.dv(x_new) <= self.dv(x))) or (
                v_old > 0 and v_new < v_old
            )
            model_ok = self.violation(e_new - pred) < -0.5  # model error below tol / 2
            if better:
                x, e = x_new, e_new
            radius_s = radius_s * (2.0 if model_ok and better else 0.5 if not better else 1.0)
            if np.max(np.abs(d)) < 0.01 and (better or radius_s < 0.01):
                break
            if radius_s < 1e-3:
                break
        return x, e, it

    def _subproblem(self, x, e, J, radius) -> NDArray | None:
        """Step d minimising dv(x + d) s.t. |e + J d| <= tol, margins(x + d) >= 0, |d| <= r.

        When the linearised overshoot cannot be met inside the trust region, the step
        minimises the linearised violation instead (feasibility restoration).
        """
        tol = self.tol
        lin_c = [
            {"type": "ineq", "fun": lambda d: (tol - (e + J @ d)) / tol},
            {"type": "ineq", "fun": lambda d: (tol + (e + J @ d)) / tol},
            {"type": "ineq", "fun": lambda d: self.margins(x + d) / 100.0},
        ]
        bounds = [(-radius, radius)] * 2
        res = optimize.minimize(
            lambda d: self.dv(x + d), np.zeros(2), method="SLSQP", constraints=lin_c,
            bounds=bounds, options={"maxiter": 50, "ftol": 1e-10},
        )  # fmt: skip
        if res.success and all(np.all(c["fun"](res.x) >= -1e-6) for c in lin_c):
            return res.x
        # Restoration: least linearised violation (scaled), timing kept valid.
        res = optimize.minimize(
            lambda d: float(np.max(np.abs(e + J @ d) / tol)), np.zeros(2), method="SLSQP",
            constraints=lin_c[2:], bounds=bounds, options={"maxiter": 50},
        )  # fmt: skip
        if np.all(self.margins(x + res.x) >= 0) and np.linalg.norm(res.x) > 0:
            return res.x
        return None


def _slsqp(sqp: _Sqp, x0: NDArray, max_iter: int) -> tuple[NDArray, NDArray, int]:
    """Plain scipy SLSQP on the nonlinear constraints, forward-difference gradients (the
    three flights of a gradient in one ensemble); the comparison for the trust-region SQP."""
    cache: dict[tuple[float, float], NDArray] = {}
    h = sqp.h

    def key(x):
        return (round(float(x[0]), 9), round(float(x[1]), 9))

    def flights(xs):
        todo = [x for x in xs if key(x) not in cache]
        ok = [x for x in todo if np.all(sqp.margins(x) >= 0.0)]
        for x in todo:
            cache[key(x)] = np.full(6, 1e3)  # invalid timing: not flown, far outside
        for x, e in zip(ok, sqp.fly(ok) if ok else [], strict=True):
            cache[key(x)] = e
        return [cache[key(x)] for x in xs]

    def cons(x):
        e = flights([x])[0]
        return np.r_[(sqp.tol - e) / sqp.tol, (sqp.tol + e) / sqp.tol, sqp.margins(x) / 100.0]

    def cons_jac(x):
        x = np.asarray(x, float)
        pts = [x, x + np.array([h, 0.0]), x + np.array([0.0, h])]
        flights(pts)
        c0 = cons(x)
        return np.stack([(cons(q) - c0) / h for q in pts[1:]], axis=1)

    res = optimize.minimize(
        sqp.dv, np.asarray(x0, float), method="SLSQP",
        constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
        options={"maxiter": max_iter, "ftol": 1e-8},
    )  # fmt: skip
    x = res.x
    if np.any(sqp.margins(x) < 0.0):
        x = np.asarray(x0, float)
    return x, flights([x])[0], int(res.nit)


def optimize_stm(
    problem: TwoImpulseProblem,
    *,
    space: DesignSpace | None = None,
    grid: tuple[NDArray, NDArray] | None = None,
    fd_step_s: float = 1.0,
    max_iter: int = 15,
    max_starts: int = 3,
    radius_s: float = 200.0,
    extra_starts: Sequence[tuple[float, float]] = (),
    solver: str = "trust",
) -> StmSolution:
    """Eyer & Damaren 2009 Section 4: SQP over (t1, t2) from the feasible islands.

    ``solver``: ``trust`` (the trust-region SQP of ``_Sqp``, one propagation per iteration)
    or ``slsqp`` (scipy SLSQP directly on the nonlinear constraints, three per gradient).

    ``space`` (from ``explore``) is reused when given (a Pareto sweep explores once); its
    cost is counted only when it is explored here. Returns the best feasible solution, or
    the least-violating one with ``feasible`` False.
    """
    t_start, props0 = time.perf_counter(), problem.propagations
    if space is None:
        space = explore(problem, *(grid or default_grid(problem)))
    starts = space.starts(problem, max_starts) + [tuple(map(float, s)) for s in extra_starts]
    if not starts:
        raise PlanningError("the design space has no valid impulse timing")
    if solver not in ("trust", "slsqp"):
        raise PlanningError(f"solver must be trust or slsqp, got {solver!r}")
    sqp = _Sqp(problem, fd_step_s)
    best: tuple | None = None
    history = []
    for s in starts:
        props = problem.propagations
        if solver == "trust":
            x, e, nit = sqp.run(np.array(s), max_iter, radius_s)
        else:
            x, e, nit = _slsqp(sqp, np.array(s), 3 * max_iter)
        u = sqp.lin(x)
        viol = sqp.violation(e)
        feas = viol <= 1e-9 and bool(np.all(sqp.margins(x) >= -1e-9))
        dv = float(dv_total(u))
        history.append(
            {"start_s": s, "t_s": (float(x[0]), float(x[1])), "dv_mps": dv, "feasible": feas,
             "iterations": nit, "propagations": problem.propagations - props}
        )  # fmt: skip
        key = (feas, -dv if feas else -viol)
        if best is None or key > best[0]:
            best = (key, x, u, e, feas, dv)
    _, x, u, e, feas, dv = best
    return StmSolution(
        max(float(x[0]), 0.0),  # the margins allow -1e-9 s; t1 = 0 must not round below t0
        float(x[1]),
        u,
        e,
        dv,
        feas,
        problem.propagations - props0,
        time.perf_counter() - t_start,
        starts,
        history,
    )
