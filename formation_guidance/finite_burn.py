"""Finite-burn targeting on the nonlinear J2-J6 model (beyond Eyer & Damaren 2009).

The unknowns are the burns themselves: burn k is the ECI delta-v vector dv_k, flown at the
full acceleration a_max along dv_k / |dv_k| (fixed in ECI, as every burn of this project) for
T_k = |dv_k| / a_max, centred on its time c_k (clipped into the window). A finite burn acts
like an impulse at its middle, so centring keeps the HCW start (Eyer & Damaren 2009 Eq. 14,
or its minimum-norm form for more than two impulses) close to the answer even for burns of
thousands of seconds. The six terminal constraints (LVLH position and velocity at t_f) are
solved by damped Newton with a minimum-norm step; the Jacobian is taken by forward
differences, every perturbed case and the trial point flown in ONE ``propagate_ensemble``
call per iteration. Where two burns cannot fit the window, N burns spread over it are
solved the same way (a multi-burn plan). ``solve_finite_burns`` tries several starts and,
when none converges inside the window, raises a PlanningError that states the physics.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation_guidance.errors import PlanningError
from formation_guidance.hcw import hcw_stm
from formation_guidance.propagator import Burn
from formation_guidance.two_impulse import TwoImpulseProblem, dv_total

# Newton stops at these fractions of the task's tolerances: far inside them, so the plan
# integrator's re-flight (~1e-6 m from the search integrator) meets them too.
CONVERGED_FRACTION = 1e-4
FD_STEP_MPS = 1e-5
FIT_MARGIN = 1.15  # burns may grow by this much during the correction and still fit
MULTI_BURN_COUNTS = (3, 4, 6, 8)


@dataclass
class FiniteBurnSolution:
    """Burns (absolute times) that hit the target on the search model, and what it cost."""

    burns: list[Burn]
    centres_s: NDArray
    dv_eci: NDArray  # (N, 3)
    err: NDArray  # [x~, v~] on the search integrator
    iterations: int
    propagations: int
    starts_tried: int

    @property
    def dv_mps(self) -> float:
        return float(np.linalg.norm(self.dv_eci, axis=1).sum())


def burns_at(problem: TwoImpulseProblem, centres_s: NDArray, dv_eci: NDArray) -> list[Burn]:
    """Burns of ECI delta-v ``dv_eci`` (N, 3) centred on ``centres_s`` (absolute s), each
    clipped into [t0, tf]; ``dv_lvlh_mps`` records dv in the chief's LVLH at the burn start."""
    a = problem.accel_max_mps2
    mags = np.linalg.norm(dv_eci, axis=1)
    keep = mags > 1e-12
    if not keep.any():
        return []
    T = mags[keep] / a
    starts = np.clip(np.asarray(centres_s)[keep] - 0.5 * T, problem.t0_s, problem.tf_s - T)
    starts = np.maximum(starts, problem.t0_s)
    C = problem.dcms(starts)
    return [
        Burn(1, t, dur, a * dv / m, Ck @ dv)
        for t, dur, dv, m, Ck in zip(starts, T, dv_eci[keep], mags[keep], C, strict=True)
    ]


def fits(problem: TwoImpulseProblem, burns: Sequence[Burn]) -> bool:
    """Every burn inside [t0, tf] and none overlapping the next."""
    if not burns:
        return True
    ok = burns[0].t_start_s >= problem.t0_s - 1e-9 and burns[-1].t_end_s <= problem.tf_s + 1e-9
    return ok and all(b0.t_end_s <= b1.t_start_s + 1e-9 for b0, b1 in itertools.pairwise(burns))


def impulses_min_norm(problem: TwoImpulseProblem, centres_s: NDArray) -> NDArray:
    """LVLH impulses (N, 3) at absolute times that reach x_T in the HCW model: Eyer & Damaren
    2009 Eq. 14 for N = 2, the minimum sum |dv_k|^2 solution for N > 2."""
    B = np.hstack([hcw_stm(problem.n, problem.tf_s - c)[:, 3:] for c in centres_s])
    u = np.linalg.lstsq(B, problem.free_response(), rcond=None)[0]
    return u.reshape(-1, 3)


def two_burn_centres(problem: TwoImpulseProblem, n_grid: int = 48, max_starts: int = 3):
    """Up to ``max_starts`` (c1, c2) pairs (absolute s), cheapest HCW dv first, whose centred
    burns fit the window with FIT_MARGIN room; [] when no pair does.

    Grid pairs are moved inwards so the burns start at t0 and end at tf at the earliest and
    latest (the impulsive optimum often sits on the window's edges), with the HCW impulses
    recomputed at the moved centres. Pairs closer than a tenth of the window to a cheaper
    one are skipped (distinct starts).
    """
    t0, tf, D, a = problem.t0_s, problem.tf_s, problem.duration_s, problem.accel_max_mps2
    c = t0 + np.linspace(0.0, D, n_grid + 1)
    C1, C2 = np.meshgrid(c, c, indexing="ij")
    sel = C1.ravel() < C2.ravel()
    c1, c2 = C1.ravel()[sel], C2.ravel()[sel]
    for _ in range(3):
        u = problem.linear_impulses_grid(c1, c2)
        T = FIT_MARGIN * np.linalg.norm(np.nan_to_num(u).reshape(-1, 2, 3), axis=2) / a
        c1 = np.maximum(c1, t0 + 0.5 * T[:, 0])
        c2 = np.minimum(c2, tf - 0.5 * T[:, 1])
    u = problem.linear_impulses_grid(c1, c2)
    T = FIT_MARGIN * np.linalg.norm(np.nan_to_num(u).reshape(-1, 2, 3), axis=2) / a
    ok = np.all(np.isfinite(u), axis=1)
    ok &= (c1 - 0.5 * T[:, 0] >= t0 - 1e-9) & (c2 + 0.5 * T[:, 1] <= tf + 1e-9)
    ok &= c1 + 0.5 * T[:, 0] <= c2 - 0.5 * T[:, 1]
    order = np.argsort(np.where(ok, dv_total(np.nan_to_num(u)), np.inf))
    out: list[tuple[float, float]] = []
    for k in order[: int(ok.sum())]:
        if all(max(abs(c1[k] - p), abs(c2[k] - q)) > 0.1 * D for p, q in out):
            out.append((float(c1[k]), float(c2[k])))
        if len(out) == max_starts:
            break
    return out


def spread_centres(problem: TwoImpulseProblem, count: int, offset: float = 0.5) -> NDArray:
    """``count`` burn centres evenly spread over the window (absolute s); ``offset`` in
    (0, 1) places them within their slots."""
    D = problem.duration_s
    return problem.t0_s + (np.arange(count) + offset) * D / count


def target_burns(
    problem: TwoImpulseProblem,
    centres_s: NDArray,
    dv_eci0: NDArray,
    *,
    max_iter: int = 15,
) -> FiniteBurnSolution:
    """Damped Newton on the ECI delta-v of burns centred on ``centres_s`` (absolute s).

    Residual: the LVLH error at t_f, velocity scaled by 1/n to metres. Step: minimum-norm
    least squares (square for two burns). Each iteration flies the trial point and its 3N
    forward-difference perturbations in one ensemble; a trial that does not lower the
    residual halves the step. Raises PlanningError when it does not converge.
    """
    centres = np.asarray(centres_s, float)
    x = np.asarray(dv_eci0, float).ravel()
    m = x.size
    scale = np.r_[np.ones(3), np.full(3, 1.0 / problem.n)]
    tol = np.r_[np.full(3, problem.pos_tol_m), np.full(3, problem.vel_tol_mps)]
    goal = CONVERGED_FRACTION * tol
    props0 = problem.propagations

    def fly(x_trial: NDArray) -> tuple[NDArray, NDArray]:
        pts = [x_trial] + [x_trial + FD_STEP_MPS * np.eye(m)[k] for k in range(m)]
        sets = [burns_at(problem, centres, p.reshape(-1, 3)) for p in pts]
        errs = np.array([e.err for e in problem.evaluate(sets)])
        return errs[0], (errs[1:] - errs[0]).T / FD_STEP_MPS

    err, J = fly(x)
    best = float(np.linalg.norm(err * scale))
    alpha = 1.0
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 (reported after the loop)
        if np.all(np.abs(err) <= goal):
            break
        step = -np.linalg.lstsq(J * scale[:, None], err * scale, rcond=None)[0]
        x_try = x + alpha * step
        err_try, J_try = fly(x_try)
        r_try = float(np.linalg.norm(err_try * scale))
        if np.isfinite(r_try) and r_try < best:
            x, err, J, best = x_try, err_try, J_try, r_try
            alpha = min(1.0, 2.0 * alpha)
        else:
            alpha *= 0.5
            if alpha < 1e-3:
                break
    if not np.all(np.abs(err) <= goal):
        raise PlanningError(
            f"finite-burn targeting did not converge ({len(centres)} burns, "
            f"Ex {np.linalg.norm(err[:3]):.3g} m after {it} iterations)"
        )
    dv = x.reshape(-1, 3)
    return FiniteBurnSolution(
        burns_at(problem, centres, dv), centres, dv, err, it, problem.propagations - props0, 1
    )


def _lvlh_to_eci(problem: TwoImpulseProblem, centres: NDArray, u_lvlh: NDArray) -> NDArray:
    return np.einsum("kji,kj->ki", problem.dcms(centres), u_lvlh)


def candidate_starts(problem: TwoImpulseProblem) -> list[NDArray]:
    """Burn centres to start the targeting from, in the order tried: the distinct cheapest
    two-burn pairs that fit, then N spread burns for N in MULTI_BURN_COUNTS whose HCW
    minimum-norm burns each fit their slot."""
    starts = [np.array(c) for c in two_burn_centres(problem)]
    a, D = problem.accel_max_mps2, problem.duration_s
    for count in MULTI_BURN_COUNTS:
        for offset in (0.5, 0.3, 0.7):
            c = spread_centres(problem, count, offset)
            T = FIT_MARGIN * np.linalg.norm(impulses_min_norm(problem, c), axis=1) / a
            lo = np.r_[problem.t0_s, c[:-1] + 0.5 * T[:-1]]
            room = np.minimum(c - lo, np.r_[c[1:] - 0.5 * T[1:], problem.tf_s] - c)
            if np.all(0.5 * T <= room) and T.sum() < D:
                starts.append(c)
                break
    return starts


def linear_dv_estimate(problem: TwoImpulseProblem, n_grid: int = 48) -> float:
    """Least HCW two-impulse dv (m/s) over all start-time pairs, timing ignored: what any
    plan needs at least, for messages."""
    c = problem.t0_s + np.linspace(0.0, problem.duration_s, n_grid + 1)
    C1, C2 = np.meshgrid(c, c, indexing="ij")
    sel = C1.ravel() < C2.ravel()
    u = problem.linear_impulses_grid(C1.ravel()[sel], C2.ravel()[sel])
    dv = dv_total(u)
    return float(np.nanmin(dv)) if np.isfinite(dv).any() else float("nan")


def refusal(problem: TwoImpulseProblem, tried: int) -> PlanningError:
    """The error of a case no start could plan, with the physics in numbers."""
    dv = linear_dv_estimate(problem)
    a, D = problem.accel_max_mps2, problem.duration_s
    t_on = dv / a
    return PlanningError(
        f"needs about {dv:.2g} m/s: {t_on:.0f} s of thrust at {a:.2g} m/s^2, "
        f"{100 * t_on / D:.0f}% of the {D:.0f} s window; no finite-burn plan from {tried} "
        "starts met the tolerances inside the window; lengthen the window or use lyapunov"
    )


def solve_finite_burns(problem: TwoImpulseProblem) -> FiniteBurnSolution:
    """The first start of ``candidate_starts`` whose targeting converges with the burns
    inside the window and not overlapping; PlanningError (``refusal``) when none does."""
    props0 = problem.propagations
    starts = candidate_starts(problem)
    for k, centres in enumerate(starts, start=1):
        u = impulses_min_norm(problem, centres)
        try:
            sol = target_burns(problem, centres, _lvlh_to_eci(problem, centres, u))
        except PlanningError:
            continue
        if fits(problem, sol.burns):
            sol.starts_tried = k
            sol.propagations = problem.propagations - props0
            return sol
    raise refusal(problem, len(starts))
