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
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation_guidance.errors import PlanningError
from formation_guidance.propagator import Burn
from formation_guidance.two_impulse import TwoImpulseProblem, dv_total

# Newton stops at these fractions of the task's tolerances: far inside them, so the plan
# integrator's re-flight (~1e-6 m from the search integrator) meets them too.
CONVERGED_FRACTION = 1e-4
FD_STEP_MPS = 1e-5
FIT_MARGIN = 1.15  # burns may grow by this much during the correction and still fit
MULTI_BURN_COUNTS = (3, 4, 6, 8)
PINV_RCOND = 1e-9
BURN_MODEL_PASSES = 5
# A burn held in LVLH is flown as ECI-fixed segments turning at most this much (rad) each.
SEGMENT_ANGLE_RAD = 0.1


@dataclass
class FiniteBurnSolution:
    """Burns (absolute times) that hit the target on the search model, and what it cost."""

    burns: list[Burn]
    centres_s: NDArray
    dv: NDArray  # (N, 3): ECI, or LVLH for burns held in LVLH (``segments``)
    segments: NDArray | None  # ECI-fixed segments per LVLH-held burn; None: ECI-fixed burns
    err: NDArray  # [x~, v~] on the search integrator
    iterations: int
    propagations: int
    starts_tried: int

    @property
    def dv_mps(self) -> float:
        return float(np.linalg.norm(self.dv, axis=1).sum())


def burns_at(
    problem: TwoImpulseProblem,
    centres_s: NDArray,
    dv: NDArray,
    segments: NDArray | None = None,
) -> list[Burn]:
    """Burns of delta-v ``dv`` (N, 3) centred on ``centres_s`` (absolute s), each clipped
    into [t0, tf]; ``dv_lvlh_mps`` records dv in the chief's LVLH at each burn's start.

    ``segments`` None: ``dv`` is ECI and each burn is fixed in ECI. Otherwise ``dv`` is LVLH
    and burn k is held in LVLH, flown as ``segments[k]`` equal back-to-back ECI-fixed burns,
    each pointed along dv from the chief's LVLH at its own start.
    """
    a = problem.accel_max_mps2
    mags = np.linalg.norm(dv, axis=1)
    keep = mags > 1e-12
    if not keep.any():
        return []
    T = mags[keep] / a
    starts = _starts(problem, np.asarray(centres_s, float)[keep], T)
    units = dv[keep] / mags[keep, None]
    if segments is None:
        C = problem.dcms(starts)
        return [
            Burn(1, t, dur, a * d, m * (Ck @ d))
            for t, dur, d, m, Ck in zip(starts, T, units, mags[keep], C, strict=True)
        ]
    m = np.asarray(segments, int)[keep]
    k = np.repeat(np.arange(m.size), m)
    j = np.concatenate([np.arange(mk) for mk in m])
    h = (T / m)[k]
    t = starts[k] + j * h
    C = problem.dcms(t)
    return [
        Burn(1, tj, hj, a * (Cj.T @ units[kj]), a * hj * units[kj])
        for tj, hj, Cj, kj in zip(t, h, C, k, strict=True)
    ]


def fits(problem: TwoImpulseProblem, burns: Sequence[Burn]) -> bool:
    """Every burn inside [t0, tf] and none overlapping the next."""
    if not burns:
        return True
    ok = burns[0].t_start_s >= problem.t0_s - 1e-9 and burns[-1].t_end_s <= problem.tf_s + 1e-9
    return ok and all(b0.t_end_s <= b1.t_start_s + 1e-9 for b0, b1 in itertools.pairwise(burns))


def impulses_min_norm(
    problem: TwoImpulseProblem,
    centres_s: NDArray,
    weights: NDArray | None = None,
    hold: bool = False,
    rhs: NDArray | None = None,
) -> NDArray:
    """LVLH dv (N, 3) of burns centred at absolute times that reach x_T in the HCW model of
    finite burns (``_min_norm_grid``): Eyer & Damaren 2009 Eq. 14 for N = 2 short burns, the
    least sum w_k |dv_k|^2 for N > 2."""
    c = np.asarray(centres_s, float)[None, :]
    return _min_norm_grid(problem, c, weights=weights, hold=hold, rhs=rhs)[0].reshape(-1, 3)


def _min_norm_grid(
    problem: TwoImpulseProblem,
    centres_s: NDArray,
    passes: int = BURN_MODEL_PASSES,
    weights: NDArray | None = None,
    hold: bool = False,
    rhs: NDArray | None = None,
) -> NDArray:
    """Minimum-norm LVLH dv (M, 3N), each at its burn's start, for M sets of N burn centres
    (M, N), in the HCW model of finite burns (``_burn_inputs``): a fixed point in the burn
    durations, which the inputs depend on. A pseudo-inverse rather than Eq. 14's inverse:
    two burns one orbit apart make [B1 B2] singular in the cross-track pair only, and with
    no cross-track demand that pair is still a good start."""
    c = np.asarray(centres_s, float)
    T = np.zeros_like(c)
    rhs = problem.free_response() if rhs is None else rhs
    # Weighted minimum norm, sum w_k |dv_k|^2: columns scaled by w^-1/2, solution back.
    w = np.ones(c.shape[1]) if weights is None else np.asarray(weights, float)
    col = np.repeat(w**-0.5, 3)

    def inputs(T: NDArray) -> NDArray:
        start = _starts(problem, c, T)
        return np.concatenate(
            [_burn_inputs(problem, start[:, k], T[:, k], hold) for k in range(c.shape[1])],
            axis=2,
        )

    for _ in range(passes + 1):
        B = inputs(T)
        u = np.einsum("mij,j->mi", np.linalg.pinv(B * col, rcond=PINV_RCOND), rhs) * col
        T = np.linalg.norm(u.reshape(*c.shape, 3), axis=2) / problem.accel_max_mps2
    if passes:
        B = inputs(T)  # the model at the durations of the dv found
    # Not a solution where the pseudo-inverse dropped a demanded direction or the durations
    # did not settle: the final-state miss, scaled like the Newton residual, must be small.
    scale = np.r_[np.ones(3), np.full(3, 1.0 / problem.n)]
    miss = np.linalg.norm((np.einsum("mij,mj->mi", B, u) - rhs) * scale, axis=1)
    u[miss > 1e-2 * (1.0 + np.linalg.norm(rhs * scale))] = np.nan
    return u


def _starts(problem: TwoImpulseProblem, centres_s: NDArray, T_s: NDArray) -> NDArray:
    """Burn starts (absolute s) centred on the centres, clipped into the window."""
    lo = problem.t0_s
    return np.maximum(np.minimum(np.maximum(centres_s - 0.5 * T_s, lo), problem.tf_s - T_s), lo)


def _burn_inputs(
    problem: TwoImpulseProblem, start_s: NDArray, T_s: NDArray, hold: bool = False
) -> NDArray:
    """HCW final-state response (M, 6, 3) to a unit LVLH dv (direction at the burn start)
    spread over a burn of T_s from start_s, its direction fixed in ECI, i.e. turning by
    -n (t - start) about the orbit normal in LVLH (Gauss-Legendre over the burn; an
    impulse at the start, Eyer & Damaren 2009 Eq. 14's B_i, for T = 0); ``hold``: the
    direction held in LVLH instead."""
    n = problem.n
    x, w = np.polynomial.legendre.leggauss(6)
    t = start_s[:, None] + 0.5 * (x + 1.0) * T_s[:, None]  # (M, q)
    tau, ang = problem.tf_s - t, -n * (t - start_s[:, None]) * (not hold)
    s, c = np.sin(n * tau), np.cos(n * tau)
    z = np.zeros_like(s)
    V = np.stack(
        [
            np.stack([s / n, 2 * (1 - c) / n, z], -1),
            np.stack([-2 * (1 - c) / n, (4 * s - 3 * n * tau) / n, z], -1),
            np.stack([z, z, s / n], -1),
            np.stack([c, 2 * s, z], -1),
            np.stack([-2 * s, 4 * c - 3, z], -1),
            np.stack([z, z, c], -1),
        ],
        axis=-2,
    )  # (M, q, 6, 3)
    ca, sa, o, i = np.cos(ang), np.sin(ang), np.zeros_like(ang), np.ones_like(ang)
    R = np.stack(
        [np.stack([ca, -sa, o], -1), np.stack([sa, ca, o], -1), np.stack([o, o, i], -1)], -2
    )
    return np.einsum("q,mqij,mqjk->mik", 0.5 * w, V, R)


def two_burn_centres(
    problem: TwoImpulseProblem,
    n_grid: int = 48,
    max_starts: int = 3,
    hold: bool = False,
    rhs: NDArray | None = None,
):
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
        u = _min_norm_grid(problem, np.stack([c1, c2], axis=1), hold=hold, rhs=rhs)
        T = FIT_MARGIN * np.linalg.norm(np.nan_to_num(u).reshape(-1, 2, 3), axis=2) / a
        c1 = np.maximum(c1, t0 + 0.5 * T[:, 0])
        c2 = np.minimum(c2, tf - 0.5 * T[:, 1])
    u = _min_norm_grid(problem, np.stack([c1, c2], axis=1), hold=hold, rhs=rhs)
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
    dv0: NDArray,
    segments: NDArray | None = None,
    *,
    max_iter: int = 15,
) -> FiniteBurnSolution:
    """Damped Newton on the delta-v of burns centred on ``centres_s`` (absolute s): ECI
    vectors, or LVLH ones for burns held in LVLH (``segments``, as ``burns_at``).

    Residual: the LVLH error at t_f, velocity scaled by 1/n to metres. Step: minimum-norm
    least squares (square for two burns). Each iteration flies the trial point and its 3N
    forward-difference perturbations in one ensemble; a trial that does not lower the
    residual halves the step. Raises PlanningError when it does not converge.
    """
    centres = np.asarray(centres_s, float)
    x = np.asarray(dv0, float).ravel()
    m = x.size
    scale = np.r_[np.ones(3), np.full(3, 1.0 / problem.n)]
    tol = np.r_[np.full(3, problem.pos_tol_m), np.full(3, problem.vel_tol_mps)]
    goal = CONVERGED_FRACTION * tol
    props0 = problem.propagations

    def fly(x_trial: NDArray) -> tuple[NDArray, NDArray]:
        pts = [x_trial] + [x_trial + FD_STEP_MPS * np.eye(m)[k] for k in range(m)]
        sets = [burns_at(problem, centres, p.reshape(-1, 3), segments) for p in pts]
        errs = np.array([e.err for e in problem.evaluate(sets)])
        return errs[0], (errs[1:] - errs[0]).T / FD_STEP_MPS

    err, J = fly(x)
    best = float(np.linalg.norm(err * scale))
    alpha = 1.0
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 (reported after the loop)
        if np.all(np.abs(err) <= goal):
            break
        step = -np.linalg.pinv(J * scale[:, None], rcond=PINV_RCOND) @ (err * scale)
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
        burns_at(problem, centres, dv, segments), centres, dv, segments, err, it,
        problem.propagations - props0, 1,
    )  # fmt: skip


def _initial_dv(
    problem: TwoImpulseProblem, centres: NDArray, weights: NDArray, hold: bool, rhs: NDArray
) -> tuple[NDArray, NDArray | None]:
    """The HCW finite-burn dv (``impulses_min_norm``) as ``target_burns`` takes it, and the
    segments: in ECI (each rotated with the chief's LVLH at its burn start) and None, or
    held in LVLH with enough segments that each turns at most SEGMENT_ANGLE_RAD."""
    u = impulses_min_norm(problem, centres, weights, hold, rhs)
    if not np.all(np.isfinite(u)):  # no finite-burn fixed point: start from impulses
        c = np.asarray(centres, float)[None, :]
        u = _min_norm_grid(problem, c, 0, weights, hold, rhs)[0].reshape(-1, 3)
    T = np.linalg.norm(u, axis=1) / problem.accel_max_mps2
    if hold:
        segs = np.maximum(1, np.ceil(FIT_MARGIN * T * problem.n / SEGMENT_ANGLE_RAD))
        return u, segs.astype(int)
    C = problem.dcms(_starts(problem, np.asarray(centres, float), T))
    return np.einsum("kji,kj->ki", C, u), None


def fit_centres(
    problem: TwoImpulseProblem,
    centres_s: NDArray,
    passes: int = 8,
    hold: bool = False,
    rhs: NDArray | None = None,
):
    """Move burn centres (absolute s) until their HCW minimum-norm burns, FIT_MARGIN longer,
    lie inside the window without overlapping; None when they do not fit.

    Each pass clips the burns to the edges and pushes them apart (forwards, then
    backwards), and re-weights the minimum norm so burns longer than their share of the
    window (the edge burns, where the unweighted solution puts most dv) give dv to the rest.
    Returns (centres, weights).
    """
    c = np.array(centres_s, float)
    w = np.ones(c.size)
    t0, tf, a, D = problem.t0_s, problem.tf_s, problem.accel_max_mps2, problem.duration_s
    for _ in range(passes):
        T = FIT_MARGIN * np.linalg.norm(impulses_min_norm(problem, c, w, hold, rhs), axis=1) / a
        if not np.all(np.isfinite(T)):
            return None
        if _fit(c, T, t0, tf):
            return c, w
        w = w * np.maximum(1.0, T / (D / c.size)) ** 2
        c = np.clip(c, t0 + 0.5 * T, tf - 0.5 * T)
        for k in range(1, c.size):
            c[k] = max(c[k], c[k - 1] + 0.5 * (T[k - 1] + T[k]))
        for k in range(c.size - 2, -1, -1):
            c[k] = min(c[k], c[k + 1] - 0.5 * (T[k + 1] + T[k]))
    T = FIT_MARGIN * np.linalg.norm(impulses_min_norm(problem, c, w, hold, rhs), axis=1) / a
    return (c, w) if np.all(np.isfinite(T)) and _fit(c, T, t0, tf) else None


def _fit(c: NDArray, T: NDArray, t0: float, tf: float) -> bool:
    lo, hi = c - 0.5 * T, c + 0.5 * T
    return bool(lo[0] >= t0 - 1e-9 and hi[-1] <= tf + 1e-9 and np.all(hi[:-1] <= lo[1:] + 1e-9))


Start = tuple[NDArray, NDArray, bool]  # burn centres (absolute s), weights, held in LVLH


def candidate_starts(problem: TwoImpulseProblem, rhs: NDArray) -> Iterator[list[Start]]:
    """Groups of starts for the targeting, in the order tried, each built only when asked
    for: the distinct cheapest two-burn centre pairs that fit, with burns fixed in ECI, then
    the same with burns held in LVLH (long burns lose less to the turning frame), then N
    spread burns (N in MULTI_BURN_COUNTS, moved by ``fit_centres``), ECI-fixed and then held
    in LVLH, one group per N; last, 4 and 8 spread LVLH-held burns whatever the linear fit.
    ``rhs``: what the burns must add (``demand``)."""
    for hold in (False, True):
        yield [
            (np.array(c), np.ones(2), hold) for c in two_burn_centres(problem, hold=hold, rhs=rhs)
        ]
    for count, hold in itertools.product(MULTI_BURN_COUNTS, (False, True)):
        for offset in (0.5, 0.3, 0.7):
            fit = fit_centres(problem, spread_centres(problem, count, offset), hold=hold, rhs=rhs)
            if fit is not None:
                yield [(*fit, hold)]
                break
    # Last: spread burns the linear model says do not fit; the nonlinear solve may still
    # find burns that do (``fits`` is checked on its answer), and a refusal must come from
    # the solver having failed, not from the linear model alone.
    yield [(spread_centres(problem, count), np.ones(count), True) for count in (4, 8)]


def demand(problem: TwoImpulseProblem) -> NDArray:
    """What the burns must add to the final LVLH state, -(coast miss): the nonlinear coast
    (one propagation) replaces Eq. 14's HCW free response x_T - Phi x0, so the linear
    starts already account for J2 and eccentricity drift (an HCW-form ATO or PCO in an
    eccentric orbit drifts tens of metres an orbit; picking burn times without knowing
    that can put the burns where correcting it costs metres per second)."""
    return -problem.evaluate([[]])[0].err


def linear_dv_estimate(
    problem: TwoImpulseProblem, n_grid: int = 48, rhs: NDArray | None = None
) -> float:
    """Least HCW two-impulse dv (m/s) over all impulse-time pairs, burn lengths ignored:
    about what any plan needs at least, for messages."""
    c = problem.t0_s + np.linspace(0.0, problem.duration_s, n_grid + 1)
    C1, C2 = np.meshgrid(c, c, indexing="ij")
    sel = C1.ravel() < C2.ravel()
    c = np.stack([C1.ravel()[sel], C2.ravel()[sel]], axis=1)
    u = _min_norm_grid(problem, c, 0, rhs=rhs)
    dv = dv_total(u)
    return float(np.nanmin(dv)) if np.isfinite(dv).any() else float("nan")


def refusal(problem: TwoImpulseProblem, tried: int, rhs: NDArray | None = None) -> PlanningError:
    """The error of a case no start could plan, with the physics in numbers."""
    dv = linear_dv_estimate(problem, rhs=rhs)
    a, D = problem.accel_max_mps2, problem.duration_s
    t_on = dv / a
    why = f"no finite-burn plan from {tried} starts met the tolerances inside the window"
    return PlanningError(
        f"needs about {dv:.2g} m/s: {t_on:.0f} s of thrust at {a:.2g} m/s^2, "
        f"{100 * t_on / D:.0f}% of the {D:.0f} s window; {why}; "
        "lengthen the window or use lyapunov"
    )


def solve_finite_burns(problem: TwoImpulseProblem) -> FiniteBurnSolution:
    """The least-dv converged solution of the first group of ``candidate_starts`` that has
    one, its burns inside the window and not overlapping (the two-burn starts are distinct
    local optima of the linear model, and the nonlinear cost can order them differently).
    PlanningError (``refusal``) when no start converges."""
    props0 = problem.propagations
    rhs = demand(problem)
    tried = 0
    for group in candidate_starts(problem, rhs):
        best: FiniteBurnSolution | None = None
        for centres, weights, hold in group:
            tried += 1
            dv0, segments = _initial_dv(problem, centres, weights, hold, rhs)
            try:
                sol = target_burns(problem, centres, dv0, segments)
            except PlanningError:
                continue
            if fits(problem, sol.burns) and (best is None or sol.dv_mps < best.dv_mps):
                best = sol
        if best is not None:
            best.starts_tried = tried
            best.propagations = problem.propagations - props0
            return best
    raise refusal(problem, tried, rhs)
