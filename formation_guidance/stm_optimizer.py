"""STM-optimised two-impulse reconfiguration (Eyer & Damaren 2009 Sections 4-8) and beyond.

Paper method: the impulses come from the HCW solve of Eq. 14 for start times (t1, t2); the
times are chosen against the nonlinear J2-J6 finite-burn model. A design-space grid
(Figs 2-5) flown with the ensemble propagator finds the feasible islands, then SLSQP from
every island minimises the total delta-v subject to |x~_i| <= pos_tol, |v~_i| <= vel_tol,
t0 <= t1, burns not overlapping and the second ending by t_f.

Beyond the paper: the six impulse components are corrected against the nonlinear model
(chord iteration with the HCW [B1 B2] as a fixed Jacobian, or Newton with a finite-difference
Jacobian), and (t1, t2) are re-optimised with that correction inside.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage, optimize

from formation_guidance.errors import PlanningError
from formation_guidance.two_impulse import TwoImpulseProblem, dv_total, rotation_about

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


# --- beyond the paper: corrected impulses ------------------------------------------------


@dataclass
class Correction:
    """Impulses corrected against the nonlinear model at fixed start times (absolute s)."""

    t_imp: tuple[float, float]
    u: NDArray
    err: NDArray
    target_shift: NDArray  # the HCW solve aims at x_T + shift (chord form)
    Ex_history_m: list[float]
    propagations: int

    @property
    def Ex_m(self) -> float:
        return float(np.linalg.norm(self.err[:3]))

    @property
    def dv_mps(self) -> float:
        return float(dv_total(self.u))


def correct_impulses(
    problem: TwoImpulseProblem,
    t_imp: tuple[float, float],
    *,
    u0: NDArray | None = None,
    target_shift: NDArray | None = None,
    method: str = "chord",
    tol_m: float = 1e-4,
    vel_tol_mps: float = 1e-6,
    max_iter: int = 8,
    fd_step_mps: float = 1e-5,
    midpoint: bool = False,
) -> Correction:
    """Correct [dv1; dv2] at fixed absolute times so the finite-burn flight hits x_T.

    ``chord``: u <- u - [B1 B2]^-1 x~(u), the HCW inputs of Eq. 14 as a fixed Jacobian (one
    propagation per iteration; cheap enough for a flight computer); ``midpoint`` takes
    [B1 B2] at the burn midpoints instead of the starts. ``broyden``: the chord Jacobian
    updated from each flight (no extra propagation). ``newton``: the Jacobian
    of x~ by forward differences (six more propagations per iteration, one ensemble).
    Stops when Ex < tol_m and |v~| < vel_tol_mps, or after max_iter iterations.
    """
    if method not in ("chord", "broyden", "newton"):
        raise PlanningError(f"correction method must be chord, broyden or newton, got {method!r}")
    props0 = problem.propagations
    B = problem.hcw_inputs(t_imp)
    shift = np.zeros(6) if target_shift is None else np.array(target_shift, float)
    u = problem.linear_impulses(*t_imp, target_shift=shift) if u0 is None else np.array(u0)
    if not np.all(np.isfinite(u)):
        raise PlanningError(f"[B1 B2] is singular at t = {t_imp}")
    if midpoint:
        # A finite burn acts like an impulse at its middle: the chord's Jacobian is the HCW
        # [B1 B2] at t_i + T_on_i / 2 (still analytic, no propagation).
        ton = np.linalg.norm(np.reshape(u, (2, 3)), axis=1) / problem.accel_max_mps2
        J_chord = problem.hcw_inputs(np.asarray(t_imp) + 0.5 * ton)
    else:
        J_chord = B
    err = problem.overshoot([(t_imp, u)])[0]
    hist = [float(np.linalg.norm(err[:3]))]
    for _ in range(max_iter):
        if hist[-1] < tol_m and np.linalg.norm(err[3:]) < vel_tol_mps:
            break
        if method == "chord":
            step = np.linalg.solve(J_chord, err)
        elif method == "broyden":
            step = np.linalg.solve(J_chord, err)
        else:
            pert = [u + fd_step_mps * np.eye(6)[k] for k in range(6)]
            errs = problem.overshoot([(t_imp, q) for q in pert])
            J = (errs - err).T / fd_step_mps
            step = np.linalg.solve(J, err)
        u = u - step
        shift = shift - B @ step
        err_new = problem.overshoot([(t_imp, u)])[0]
        if method == "broyden":
            # Good Broyden update of the chord Jacobian from the flight just flown (no extra
            # propagation): J += (d_err - J d_u) d_u^T / |d_u|^2 with d_u = -step.
            J_chord = J_chord + np.outer(err_new - err + J_chord @ step, -step) / (step @ step)
        err = err_new
        hist.append(float(np.linalg.norm(err[:3])))
    return Correction(tuple(t_imp), u, err, shift, hist, problem.propagations - props0)


def _linear_optimum(
    problem: TwoImpulseProblem, shift: NDArray, x0: NDArray | None, n1: int = 40, n2: int = 80
) -> NDArray:
    """Least-dv (t1, t2) (relative s) of the HCW solve aimed at x_T + shift, burns valid.

    No propagation: the linear dv is analytic. A grid finds the basin (or ``x0`` is used),
    then SLSQP polishes it with the timing margins as constraints.
    """
    p = problem
    if x0 is None:
        D = p.duration_s
        T1, T2 = np.meshgrid(np.linspace(0, 0.6 * D, n1), np.linspace(0, D, n2), indexing="ij")
        a = np.stack([T1.ravel(), T2.ravel()], axis=1)
        u = p.linear_impulses_grid(p.t0_s + a[:, 0], p.t0_s + a[:, 1], shift)
        ok = np.all(np.isfinite(u), 1) & (a[:, 0] < a[:, 1])
        ok &= np.all(p.timing_margins(p.t0_s + a, np.nan_to_num(u)) >= 0, axis=1)
        if not ok.any():
            raise PlanningError("no valid impulse timing in the linear model")
        dv = np.where(ok, dv_total(np.nan_to_num(u)), np.inf)
        x0 = a[int(np.argmin(dv))]

    def lin(x):
        return p.linear_impulses(p.t0_s + x[0], p.t0_s + x[1], shift)

    def f(x):
        u = lin(x)
        return float(dv_total(u)) if np.all(np.isfinite(u)) else 1e3

    def g(x):
        u = lin(x)
        return p.timing_margins(p.t0_s + x[None, :], np.nan_to_num(u)[None, :])[0] / 100.0

    res = optimize.minimize(
        f, np.asarray(x0, float), method="SLSQP", constraints=[{"type": "ineq", "fun": g}],
        options={"maxiter": 100, "ftol": 1e-12},
    )  # fmt: skip
    # SLSQP meets the timing constraints only to its tolerance: put t1 back inside [0, D].
    x = np.clip(res.x, 0.0, p.duration_s)
    return x if np.all(g(x) >= 0.0) else np.asarray(x0, float)


@dataclass
class CorrectedSolution:
    """Re-optimised start times with corrected impulses, and what it cost."""

    correction: Correction
    t1_s: float  # relative to t0
    t2_s: float
    propagations: int
    wall_s: float
    outer_iterations: int

    @property
    def u(self) -> NDArray:
        return self.correction.u

    @property
    def dv_mps(self) -> float:
        return self.correction.dv_mps

    @property
    def Ex_m(self) -> float:
        return self.correction.Ex_m


def optimize_corrected(
    problem: TwoImpulseProblem, *, max_outer: int = 8, time_tol_s: float = 0.05
) -> CorrectedSolution:
    """Re-optimise (t1, t2) with the impulse correction inside (beyond Eyer & Damaren 2009).

    Fixed point on the target shift s of the chord form: (t1, t2) minimise the HCW dv aimed
    at x_T + s (analytic, no propagation), then the impulses are chord-corrected at those
    times, warm-started from s, which updates s. The shift changes slowly with the times, so
    a few outer iterations converge; every iterate ends with a corrected, flown solution.
    """
    t_start, props0 = time.perf_counter(), problem.propagations
    shift = np.zeros(6)
    x = None
    best: tuple[float, NDArray, Correction] | None = None
    outer = 0
    for outer in range(1, max_outer + 1):  # noqa: B007 (reported after the loop)
        x_new = _linear_optimum(problem, shift, x)
        corr = correct_impulses(problem, tuple(problem.t0_s + x_new), target_shift=shift)
        shift = corr.target_shift
        ok = corr.Ex_m < 1e-3 and np.all(
            problem.timing_margins(problem.t0_s + x_new[None, :], corr.u[None, :]) >= -1e-6
        )
        if ok and (best is None or corr.dv_mps < best[0]):
            best = (corr.dv_mps, x_new, corr)
        moved = np.inf if x is None else float(np.max(np.abs(x_new - x)))
        x = x_new
        if moved < time_tol_s:
            break
    if best is None:
        raise PlanningError("the corrected re-optimisation found no converged solution")
    _, xb, corr = best
    return CorrectedSolution(
        corr, float(xb[0]), float(xb[1]), problem.propagations - props0,
        time.perf_counter() - t_start, outer,
    )  # fmt: skip


# --- studies: Pareto frontier, timing and thrust errors -----------------------------------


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
