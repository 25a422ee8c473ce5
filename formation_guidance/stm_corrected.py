"""Corrected two-impulse method (beyond Eyer & Damaren 2009): ``stm_corrected``.

The six impulse components are corrected against the nonlinear model (chord iteration with
the HCW [B1 B2] as a fixed Jacobian, or Newton with a finite-difference Jacobian), and
(t1, t2) are re-optimised with that correction inside. Both are written as generators of
flights (``two_impulse.Flight``: ``*_steps``), so that many problems can be solved in
lockstep with shared ensembles (``two_impulse.run_steps_batched``); ``correct_impulses`` and
``optimize_corrected`` fly one problem's flights as they come.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import optimize

from formation_guidance.errors import PlanningError
from formation_guidance.hcw import SINGULAR_CONDITION, hcw_system_matrix
from formation_guidance.two_impulse import Steps, TwoImpulseProblem, dv_total, run_steps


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
    problem: TwoImpulseProblem, t_imp: tuple[float, float], **options: Any
) -> Correction:
    """``correct_impulses_steps`` (the options are its keywords), its flights flown one by
    one."""
    return run_steps(correct_impulses_steps(problem, t_imp, **options))


def correct_impulses_steps(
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
) -> Steps[Correction]:
    """Correct [dv1; dv2] at fixed absolute times so the finite-burn flight hits x_T.

    ``chord``: u <- u - [B1 B2]^-1 x~(u), the HCW inputs of Eq. 14 as a fixed Jacobian (one
    propagation per iteration; cheap enough for a flight computer); ``midpoint`` takes
    [B1 B2] at the burn midpoints instead of the starts. ``broyden``: the chord Jacobian
    updated from each flight (no extra propagation). ``newton``: the Jacobian
    of x~ by forward differences (six more propagations per iteration, one ensemble).
    Stops when Ex < tol_m and |v~| < vel_tol_mps, or after max_iter iterations. A generator
    of flights (``two_impulse.Flight``): ``run_steps`` or ``run_steps_batched`` drive it.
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
    err = (yield from problem.overshoot_steps([(t_imp, u)]))[0]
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
            errs = yield from problem.overshoot_steps([(t_imp, q) for q in pert])
            J = (errs - err).T / fd_step_mps
            step = np.linalg.solve(J, err)
        u = u - step
        shift = shift - B @ step
        err_new = (yield from problem.overshoot_steps([(t_imp, u)]))[0]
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

    No propagation: the linear dv and its gradient are analytic. A grid finds the basin (or
    ``x0`` is used), then SLSQP polishes it with the timing margins as constraints.
    """
    p = problem
    if x0 is None:
        D = p.duration_s
        T1, T2 = np.meshgrid(np.linspace(0, 0.6 * D, n1), np.linspace(0, D, n2), indexing="ij")
        a = np.stack([T1.ravel(), T2.ravel()], axis=1)
        a = a[a[:, 0] < a[:, 1]]  # (the others are no timing)
        u = p.linear_impulses_grid(p.t0_s + a[:, 0], p.t0_s + a[:, 1], shift)
        ok = np.all(np.isfinite(u), 1)
        ok &= np.all(p.timing_margins(p.t0_s + a, np.nan_to_num(u)) >= 0, axis=1)
        if not ok.any():
            raise PlanningError("no valid impulse timing in the linear model")
        dv = np.where(ok, dv_total(np.nan_to_num(u)), np.inf)
        x0 = a[int(np.argmin(dv))]

    lin = LinearDv(p, shift)
    res = optimize.minimize(
        lin.dv, np.asarray(x0, float), jac=lin.dv_grad, method="SLSQP",
        constraints=[{"type": "ineq", "fun": lin.margins, "jac": lin.margins_jac}],
        options={"maxiter": 100, "ftol": 1e-12},
    )  # fmt: skip
    # SLSQP meets the timing constraints only to its tolerance: put t1 back inside [0, D].
    x = np.clip(res.x, 0.0, p.duration_s)
    return x if np.all(lin.margins(x) >= 0.0) else np.asarray(x0, float)


class LinearDv:
    """The HCW two-impulse dv of Eq. 14 aimed at x_T + shift and the timing margins, as
    functions of x = (t1, t2) relative to t0, with analytic gradients (for SLSQP).

    From B u = rhs with dB_k/dt_k = -A B_k (the STM's Phi' = A Phi at tf - t_k):
    du/dt_k = B^-1 A B_k u_k; d|u_k|/du_k = u_k / |u_k|. Each point is solved once (SLSQP
    asks for the values and gradients at the same points)."""

    def __init__(self, problem: TwoImpulseProblem, shift: NDArray) -> None:
        self.problem, self.shift = problem, shift
        self._A = hcw_system_matrix(problem.n)
        self._rhs = problem.free_response() + shift  # Eq. 14's right-hand side, shifted
        self._solved: dict[bytes, tuple[NDArray, NDArray]] = {}

    def solve(self, x: NDArray) -> tuple[NDArray, NDArray]:
        """u (6,) (NaN where [B1 B2] is singular) and du/dx (6, 2)."""
        key = np.asarray(x, float).tobytes()
        if key not in self._solved:
            p = self.problem
            B = p.hcw_inputs((p.t0_s + x[0], p.t0_s + x[1]))
            u, J = np.full(6, np.nan), np.zeros((6, 2))
            if np.linalg.cond(B) < SINGULAR_CONDITION:  # as linear_impulses
                u = np.linalg.solve(B, self._rhs)
                dB_u = np.stack([self._A @ (B[:, :3] @ u[:3]), self._A @ (B[:, 3:] @ u[3:])], 1)
                J = np.linalg.solve(B, dB_u)
            self._solved[key] = (u, J)
        return self._solved[key]

    def dv(self, x: NDArray) -> float:
        """|dv1| + |dv2| (m/s); 1e3 where singular."""
        u, _ = self.solve(x)
        return float(dv_total(u)) if np.all(np.isfinite(u)) else 1e3

    def dv_grad(self, x: NDArray) -> NDArray:
        u, J = self.solve(x)
        if not np.all(np.isfinite(u)):
            return np.zeros(2)
        w = _unit_rows(u)
        return w[0] @ J[:3] + w[1] @ J[3:]

    def margins(self, x: NDArray) -> NDArray:
        """``timing_margins`` / 100 s (3,): all >= 0 when the burns fit."""
        p = self.problem
        u, _ = self.solve(x)
        return p.timing_margins(p.t0_s + x[None, :], np.nan_to_num(u)[None, :])[0] / 100.0

    def margins_jac(self, x: NDArray) -> NDArray:
        u, J = self.solve(x)
        w, a = _unit_rows(np.nan_to_num(u)), self.problem.accel_max_mps2
        rows = [[1.0, 0.0], [-1.0, 1.0] - w[0] @ J[:3] / a, [0.0, -1.0] - w[1] @ J[3:] / a]
        return np.array(rows) / 100.0


def _unit_rows(u: NDArray) -> NDArray:
    """u_k / |u_k| for the two impulses (2, 3); 0 for a zero impulse (a subgradient)."""
    n = np.linalg.norm(np.reshape(u, (2, 3)), axis=1, keepdims=True)
    return np.divide(np.reshape(u, (2, 3)), n, out=np.zeros((2, 3)), where=n > 0)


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
    """Re-optimise (t1, t2) with the impulse correction inside (``optimize_corrected_steps``,
    its flights flown one by one)."""
    return run_steps(optimize_corrected_steps(problem, max_outer=max_outer, time_tol_s=time_tol_s))


def optimize_corrected_steps(
    problem: TwoImpulseProblem, *, max_outer: int = 8, time_tol_s: float = 0.05
) -> Steps[CorrectedSolution]:
    """Re-optimise (t1, t2) with the impulse correction inside (beyond Eyer & Damaren 2009).

    Fixed point on the target shift s of the chord form: (t1, t2) minimise the HCW dv aimed
    at x_T + s (analytic, no propagation), then the impulses are chord-corrected at those
    times, warm-started from s, which updates s. The shift changes slowly with the times, so
    a few outer iterations converge; every iterate ends with a corrected, flown solution.
    A generator of flights, as ``correct_impulses_steps``; ``wall_s`` is the time from its
    start to its end (in lockstep with others, theirs too).
    """
    t_start, props0 = time.perf_counter(), problem.propagations
    shift = np.zeros(6)
    x = None
    best: tuple[float, NDArray, Correction] | None = None
    outer = 0
    for outer in range(1, max_outer + 1):  # noqa: B007 (reported after the loop)
        x_new = _linear_optimum(problem, shift, x)
        corr = yield from correct_impulses_steps(
            problem, tuple(problem.t0_s + x_new), target_shift=shift
        )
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
