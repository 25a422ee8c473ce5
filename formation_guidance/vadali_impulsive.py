"""Vadali 1999 multi-impulse formation establishment in mean elements.

Vadali, Schaub & Alfriend 1999, "Fuel-Optimal Multi-Impulse Control": the deputy's mean
elements jump by B(e) dv at each impulse (Gauss's equations, Eq. 26, B evaluated at the mean
elements before the impulse, as the paper does) and coast with the secular J2 rates (a, e, i
constant; RAAN, argp, M linear, Eqs 1-3). Up to six impulses with an initial and a final coast:
1 + 6 x (3 components + the coast after it) = 25 parameters. The cost is sum |dv_i|; the six
terminal equality constraints put the deputy's mean elements at t_f on the chief's plus the
desired differences (da and de from the rate-matching conditions Eqs 20-21 for the given di,
``vadali_design.method1_mean_elements``). SLSQP from several starts (the paper used NPOPT).

The paper leaves unspecified the bound on t_f (its solution has t_f = 11960 s, ~1.8 orbits):
here t_f <= ``window_s``, the scenario's window.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from formation_guidance.constants import MU_EARTH, R_EARTH
from formation_guidance.elements import OrbitalElements
from formation_guidance.errors import PlanningError
from formation_guidance.gauss import gauss_matrix_classical
from formation_guidance.mean_elements import J2_EARTH, mean_rates

if TYPE_CHECKING:
    from formation_guidance.planning import Plan
    from formation_guidance.problem import GuidanceSpec
    from formation_guidance.relative_orbits import FormationSpec
    from formation_guidance.two_impulse import TwoImpulseProblem

N_IMPULSES = 6
# |dv| smoothed as sqrt(|dv|^2 + eps^2) so SLSQP's gradients exist at a vanishing impulse.
DV_SMOOTH_MPS = 1e-5


def coast(el: NDArray, dt_s: float, mu: float, j2: float, re_m: float) -> NDArray:
    """Mean elements [a, e, i, RAAN, argp, M] after dt_s of secular J2 drift (Eqs 1-3)."""
    rates = mean_rates(OrbitalElements(*el), mu, j2, re_m)
    out = el.copy()
    out[3:] += np.asarray(rates) * dt_s
    return out


def impulse(el: NDArray, dv_rtn_mps: NDArray, mu: float, cache: dict | None = None) -> NDArray:
    """Mean elements after an impulse (radial, along-track, normal): el + B(el) dv (Eq. 26).

    ``cache`` maps element tuples to B: finite differences of a later parameter leave the
    earlier impulses' elements bit for bit unchanged, so a cache halves the cost of SLSQP's
    Jacobian (the Kepler solves inside B dominate)."""
    if cache is None:
        return el + gauss_matrix_classical(OrbitalElements(*el), mu) @ dv_rtn_mps
    key = tuple(map(float, el))
    B = cache.get(key)
    if B is None:
        if len(cache) > 20000:
            cache.clear()
        B = cache[key] = gauss_matrix_classical(OrbitalElements(*el), mu)
    return el + B @ dv_rtn_mps


def wrap(angle: NDArray) -> NDArray:
    return (np.asarray(angle) + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class MultiImpulseProblem:
    """Mean elements of chief and deputy at t0, desired mean differences
    [da_m, de, di, draan, dargp, dM] of the deputy at t_f, and the bound t_f <= window_s."""

    chief0: OrbitalElements
    deputy0: OrbitalElements
    target: NDArray
    window_s: float
    mu: float = MU_EARTH
    j2: float = J2_EARTH
    re_m: float = R_EARTH
    n_impulses: int = N_IMPULSES
    accel_max_mps2: float = math.inf  # finite: consecutive burns (centred) may not overlap
    # Drift of the target differences (per s): a target given at t0 whose differences are not
    # rate matched is reached at t_f where its natural motion has carried it.
    target_rate: NDArray = field(default_factory=lambda: np.zeros(6))
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def period_s(self) -> float:
        return 2 * math.pi * math.sqrt(self.chief0.a_m**3 / self.mu)

    def unpack(self, x: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """(coasts_s (N + 1,), impulse times from t0 (N,), dv_rtn (N, 3)) of the parameters
        x = [c0, dv1 (3), c1, ..., dvN (3), cN] (coasts in chief periods)."""
        n = self.n_impulses
        coasts = np.r_[x[0], x[4 : 4 * n + 1 : 4]] * self.period_s
        dv = np.reshape(np.delete(x[1:], np.s_[3::4]), (n, 3))
        times = np.cumsum(coasts)[:n]
        return coasts, times, dv

    def final_deputy(self, x: NDArray) -> NDArray:
        """The deputy's mean elements at t_f under the impulses and coasts of x."""
        coasts, _, dv = self.unpack(x)
        el = self.deputy0.as_array()
        args = (self.mu, self.j2, self.re_m)
        el = coast(el, coasts[0], *args)
        for k in range(self.n_impulses):
            el = coast(impulse(el, dv[k], self.mu, self._cache), coasts[k + 1], *args)
        return el

    def residual(self, x: NDArray) -> NDArray:
        """Deputy minus chief minus target mean differences at t_f (angles wrapped)."""
        coasts, _, _ = self.unpack(x)
        tf = float(np.sum(coasts))
        chief = coast(self.chief0.as_array(), tf, self.mu, self.j2, self.re_m)
        d = self.final_deputy(x) - chief - self.target - self.target_rate * tf
        d[3:] = wrap(d[3:])
        return d

    def scaled_residual(self, x: NDArray) -> NDArray:
        """The residual as lengths (km): da, a de, a di, a sin i draan, a dargp, a dM."""
        a, si = self.chief0.a_m, math.sin(self.chief0.i_rad)
        return self.residual(x) * np.array([1.0, a, a, a * si, a, a]) / 1e3

    def cost(self, x: NDArray) -> float:
        _, _, dv = self.unpack(x)
        return float(np.sum(np.sqrt(np.sum(dv * dv, axis=1) + DV_SMOOTH_MPS**2)))

    def spacing(self, x: NDArray) -> NDArray:
        """>= 0: t_f within the window and, for a finite thruster, burns centred on the
        impulses neither overlap nor start before t0."""
        coasts, _, dv = self.unpack(x)
        out = [self.window_s - float(np.sum(coasts))]
        if math.isfinite(self.accel_max_mps2):
            half = np.linalg.norm(dv, axis=1) / (2 * self.accel_max_mps2)
            out.append(coasts[0] - half[0])
            out.extend(coasts[1:-1] - half[:-1] - half[1:])
            out.append(coasts[-1] - half[-1])
        return np.array(out) / self.period_s


@dataclass(frozen=True)
class MultiImpulseSolution:
    """The best start: impulse times from t0 (s), RTN impulses (m/s), t_f (s from t0)."""

    times_s: NDArray
    dv_rtn_mps: NDArray
    tf_s: float
    dv_total_mps: float
    residual: NDArray  # deputy - chief - target mean differences at t_f
    residual_km: float  # max of the scaled residual
    success: bool
    starts: int
    iterations: int
    wall_s: float
    x: NDArray = field(repr=False)


def _guess(problem: MultiImpulseProblem, times_frac: NDArray, tf_frac: float) -> NDArray:
    """A start: impulses at ``times_frac`` of the window, min-norm dv for the element change
    needed at t_f to first order (B stacked at those times, drift of the coasts ignored)."""
    n, T = problem.n_impulses, problem.period_s
    tf = tf_frac * problem.window_s
    times = np.sort(times_frac) * tf
    coasts = np.diff(np.r_[0.0, times, tf])
    x = np.zeros(1 + 4 * n)
    x[0] = coasts[0] / T
    x[4 : 4 * n + 1 : 4] = coasts[1:] / T
    need = -problem.residual(x)
    args = (problem.mu, problem.j2, problem.re_m)
    B = np.hstack(
        [
            gauss_matrix_classical(
                OrbitalElements(*coast(problem.deputy0.as_array(), t, *args)), problem.mu
            )
            for t in times
        ]
    )
    dv = np.linalg.lstsq(B, need, rcond=None)[0].reshape(n, 3)
    idx = [k for k in range(1, 4 * n + 1) if k % 4 != 0]
    x[idx] = dv.ravel()
    return x


def solve_multi_impulse(
    problem: MultiImpulseProblem,
    starts: int = 6,
    seed: int = 0,
    maxiter: int = 400,
) -> MultiImpulseSolution:
    """Vadali 1999 multi-impulse problem by SLSQP from ``starts`` starts (fixed seed): the
    cheapest start that meets the terminal constraints. PlanningError when none does."""
    from scipy.optimize import minimize  # deferred: heavy import, only for this method

    t_start = time.perf_counter()
    rng = np.random.default_rng(seed)
    n = problem.n_impulses
    bounds = [(0.0, problem.window_s / problem.period_s)]
    for _ in range(n):
        bounds += [(None, None)] * 3 + [(0.0, problem.window_s / problem.period_s)]
    cons = [
        {"type": "eq", "fun": problem.scaled_residual},
        {"type": "ineq", "fun": problem.spacing},
    ]
    best, best_x, iters = None, None, 0
    for k in range(starts):
        if k == 0:
            frac = (np.arange(n) + 0.5) / n
        else:
            frac = rng.uniform(0.0, 1.0, n)
        x0 = _guess(problem, frac, 0.95)
        res = minimize(
            problem.cost,
            x0,
            method="SLSQP",
            bounds=bounds,
            constraints=cons,
            options={"maxiter": maxiter, "ftol": 1e-7},
        )
        iters += int(res.nit)
        err = float(np.max(np.abs(problem.scaled_residual(res.x))))
        ok = err < 1e-3 and bool(np.all(problem.spacing(res.x) > -1e-9))
        if ok and (best is None or res.fun < best):
            best, best_x = float(res.fun), res.x
    if best_x is None:
        raise PlanningError(
            f"vadali_multi_impulse: no start of {starts} met the terminal mean elements"
        )
    _, times, dv = problem.unpack(best_x)
    coasts, _, _ = problem.unpack(best_x)
    r = problem.residual(best_x)
    return MultiImpulseSolution(
        times_s=times,
        dv_rtn_mps=dv,
        tf_s=float(np.sum(coasts)),
        dv_total_mps=float(np.sum(np.linalg.norm(dv, axis=1))),
        residual=r,
        residual_km=float(np.max(np.abs(problem.scaled_residual(best_x)))),
        success=True,
        starts=starts,
        iterations=iters,
        wall_s=time.perf_counter() - t_start,
        x=best_x,
    )


def table1_problem(
    window_s: float | None = None, printed_deputy: bool = False, n_impulses: int = N_IMPULSES
) -> MultiImpulseProblem:
    """Vadali 1999's establishment example (Table 1): chief mean elements [7555 km, 0.05,
    48 deg, 0, 10 deg, 120 deg]; desired di = 0.006 deg, draan = dargp = dM = 0 with da, de rate
    matched (the paper: -0.00193 km, 0.0005767). The deputy starts at the desired elements
    with a 100 m low, i 0.05 deg high and RAAN 0.01 deg low. The paper's "e1 = e0, omega1 =
    omega0, M1 = M0" is read as "the other elements at their desired values": its printed
    deputy vector has e = 0.05057 = e0 + de (and e = e0 would cost ~2 m/s more in-plane).
    ``printed_deputy``: the printed vector [7555 km - 101.93 m, 0.05057, 48.054 deg, -0.01 deg,
    9.9981 deg, 119.9774 deg] instead. Window (the bound on t_f): two orbits."""
    from formation_guidance.gravity import GravityModel
    from formation_guidance.vadali_design import GeometricDifferences, method1_mean_elements

    d2r = math.radians
    chief = OrbitalElements(7555e3, 0.05, d2r(48.0), 0.0, d2r(10.0), d2r(120.0))
    di = d2r(0.006)
    model = GravityModel(mu=MU_EARTH, re_m=R_EARTH, zonals={2: J2_EARTH})
    matched = method1_mean_elements(chief, GeometricDifferences(di=di), model)  # Eqs 20-21
    da, de = matched.a_m - chief.a_m, matched.e - chief.e
    if printed_deputy:
        deputy = OrbitalElements(
            chief.a_m + da - 100.0, 0.05057, d2r(48.054), d2r(-0.01), d2r(9.9981), d2r(119.9774)
        )
    else:
        deputy = OrbitalElements(
            chief.a_m + da - 100.0,
            chief.e + de,
            chief.i_rad + di + d2r(0.05),
            chief.raan_rad - d2r(0.01),
            chief.argp_rad,
            chief.M_rad,
        )
    target = np.array([da, de, di, 0.0, 0.0, 0.0])
    T = 2 * math.pi * math.sqrt(chief.a_m**3 / MU_EARTH)
    return MultiImpulseProblem(chief, deputy, target, window_s or 2 * T, n_impulses=n_impulses)


# Impulses closer than this in time are flown as one burn (SLSQP splits an optimal impulse
# into collinear parts at the same time: the sum of norms is flat along that split).
MERGE_S = 1.0
MIN_DV_MPS = 1e-6  # impulses below this are dropped (the paper: "can be eliminated")


def merged_impulses(
    sol: MultiImpulseSolution, accel_max_mps2: float = math.inf
) -> list[tuple[float, NDArray]]:
    """(time from t0, RTN dv) of the solution with impulses summed (at their dv-weighted
    time) where they are within MERGE_S or their centred burns would come within MERGE_S of
    each other; tiny ones dropped."""
    out: list[tuple[float, NDArray]] = []
    for t, dv in zip(sol.times_s, sol.dv_rtn_mps, strict=True):
        dv = np.array(dv, float)
        if out:
            t_prev, dv_prev = out[-1]
            m0, m1 = float(np.linalg.norm(dv_prev)), float(np.linalg.norm(dv))
            if t - t_prev < MERGE_S + (m0 + m1) / (2 * accel_max_mps2):
                tm = (t_prev * m0 + t * m1) / (m0 + m1) if m0 + m1 > 0 else t_prev
                out[-1] = (tm, dv_prev + dv)
                continue
        out.append((float(t), dv))
    return [(t, dv) for t, dv in out if np.linalg.norm(dv) >= MIN_DV_MPS]


def target_differences(
    spec_target: FormationSpec, chief_mean0: OrbitalElements, j2: float, re_m: float
) -> NDArray:
    """Desired mean differences [da, de, di, draan, dargp, dM] of a mean-element target:
    elements_delta as given, pco_elements by Sengupta 2003 Table 3.2 at the chief's mean
    elements at t0; PlanningError for targets given as LVLH states."""
    from formation_guidance.formation_design import TARGET_DIFFERENCES, pco_element_differences

    if spec_target.type == "elements_delta":
        return np.array([spec_target.params.get(k, 0.0) for k in TARGET_DIFFERENCES])
    if spec_target.type == "pco_elements":
        p = spec_target.params
        return pco_element_differences(chief_mean0, p["radius_m"], p["phase_rad"], j2, re_m)
    raise PlanningError(
        f"vadali_multi_impulse: needs a mean-element target (elements_delta, pco_elements), "
        f"got {spec_target.type!r}"
    )


def plan_vadali(spec: GuidanceSpec, chief0: NDArray, deputy0: NDArray, t0_s: float = 0.0) -> Plan:
    """The ``vadali_multi_impulse`` plan (``planning.Plan``) of a guidance task from the chief
    and deputy ECI states at t0: the mean-element optimum (``solve_multi_impulse``), each
    impulse flown as a burn of the thruster's acceleration centred on its time, along the
    deputy's RTN direction of the impulse at that time (mean-element model), fixed in ECI."""
    from formation_guidance.formation_design import DesiredTrajectory, desired_initial
    from formation_guidance.frames import dcm_lvlh_eci, relative_state
    from formation_guidance.gauss import dcm_rtn_eci
    from formation_guidance.mean_elements import eci_from_mean_elements, mean_elements_from_eci
    from formation_guidance.planning import PLAN_INTEGRATOR, plan_from_burns
    from formation_guidance.propagator import Burn, propagate
    from formation_guidance.two_impulse import TwoImpulseProblem

    g = spec.gravity
    mu, re_m, j2 = g.mu, g.re_m, g.zonals.get(2, 0.0)
    chief_m = mean_elements_from_eci(chief0[:3], chief0[3:], mu, j2, re_m)
    dep_m = mean_elements_from_eci(deputy0[:3], deputy0[3:], mu, j2, re_m)
    d = target_differences(spec.target, chief_m, j2, re_m)
    opts = spec.options
    rc = mean_rates(chief_m, mu, j2, re_m)
    rd = mean_rates(OrbitalElements(*(chief_m.as_array() + d)), mu, j2, re_m)
    problem = MultiImpulseProblem(
        chief_m,
        dep_m,
        d,
        spec.window_s(chief0),
        mu,
        j2,
        re_m,
        int(opts.get("impulses", N_IMPULSES)),
        spec.accel_max_mps2,
        target_rate=np.r_[0.0, 0.0, 0.0, np.subtract(rd, rc)],
    )
    sol = solve_multi_impulse(problem, starts=int(opts.get("starts", 3)))
    a_max = spec.accel_max_mps2

    def eci(el: NDArray) -> NDArray:
        return np.concatenate(eci_from_mean_elements(OrbitalElements(*el), mu, j2, re_m))

    burns = []
    el, t_prev = dep_m.as_array(), 0.0
    imps = merged_impulses(sol, a_max)
    for t, dv in imps:
        el = coast(el, t - t_prev, mu, j2, re_m)
        x_dep = eci(el)
        x_chief = eci(coast(chief_m.as_array(), t, mu, j2, re_m))
        mag = float(np.linalg.norm(dv))
        dir_eci = dcm_rtn_eci(x_dep[:3], x_dep[3:]).T @ (dv / mag)
        dv_lvlh = dcm_lvlh_eci(x_chief[:3], x_chief[3:]) @ (dir_eci * mag)
        dur = mag / a_max
        start = max(t0_s, t0_s + t - dur / 2)
        burns.append(Burn(1, start, dur, a_max * dir_eci, dv_lvlh))
        el, t_prev = impulse(el, dv, mu), t
    # The plan ends with the window, on the target's natural motion from t0 in the truth
    # model (``formation_design.desired_initial``, the continuous methods' and the demo's
    # translation of a mean-element target), which the mean-element solution reaches at t_f.
    t_end = max(problem.window_s, sol.tf_s)
    mean0, x0_des = desired_initial(np.asarray(chief0, float), spec.target, t0_s, g)
    x_des = DesiredTrajectory(mean0, t0_s, g, "truth", x0_des).state(t0_s + t_end)
    chief_f = propagate(np.asarray(chief0, float), t0_s, t0_s + t_end, g).final[0]
    x_target = relative_state(chief_f, x_des, g)
    n = chief_m.mean_motion(mu)
    tp = TwoImpulseProblem(
        chief0=np.asarray(chief0, float),
        deputy0=np.asarray(deputy0, float),
        x0_lvlh=relative_state(chief0, deputy0, g),
        x_target=x_target,
        t0_s=t0_s,
        tf_s=t0_s + t_end,
        n=n,
        accel_max_mps2=a_max,
        model=g,
        pos_tol_m=spec.pos_tol_m,
        vel_tol_mps=spec.vel_tol_mps,
        settings=PLAN_INTEGRATOR,
    )
    info = {
        "vadali": {
            "impulse_times_s": [t for t, _ in imps],
            "dv_rtn_mps": [list(map(float, dv)) for _, dv in imps],
            "tf_s": sol.tf_s,
            "dv_total_mean_model_mps": sol.dv_total_mps,
            "mean_residual_km": sol.residual_km,
            "target_mean_differences": list(map(float, d)),
            "starts": sol.starts,
            "iterations": sol.iterations,
            "wall_s": sol.wall_s,
        }
    }
    if opts.get("correct", True) and burns:
        burns, history = correct_burns(tp, burns)
        info["vadali"]["correction_Ex_m"] = history
    return plan_from_burns(tp, spec, "vadali_multi_impulse", burns, info)


def _burns_from(centres: NDArray, dvs: NDArray, a_max: float, t0_s: float, old: list) -> list:
    """Burns of ECI dv vectors centred on ``centres`` at the thruster's acceleration."""
    from formation_guidance.propagator import Burn

    out = []
    for c, dv, b in zip(centres, dvs, old, strict=True):
        mag = float(np.linalg.norm(dv))
        dur = mag / a_max
        dv_lvlh = np.asarray(b.dv_lvlh_mps) * (mag / max(np.linalg.norm(b.dv_lvlh_mps), 1e-300))
        out.append(Burn(1, max(t0_s, c - dur / 2), dur, a_max * dv / mag, dv_lvlh))
    return out


def correct_burns(
    problem: TwoImpulseProblem, burns: list, tol_m: float = 0.1, max_iter: int = 4
) -> tuple[list, list[float]]:
    """Beyond Vadali 1999: the burns' ECI dv vectors (centres kept) corrected by minimum-norm
    Newton steps against the nonlinear finite-burn model so the deputy's LVLH state at the
    window's end is the target's (the mean-element model's own error, tens of metres on a km
    orbit, removed). Finite-difference Jacobian, one ensemble propagation per iteration.
    Returns (burns, Ex history in m); the input burns when no step improves."""
    a = problem.accel_max_mps2
    centres = np.array([b.t_start_s + b.duration_s / 2 for b in burns])
    dvs = np.array([np.asarray(b.accel_eci_mps2) * b.duration_s for b in burns])
    # Velocity errors weighted as the position error they make in ~1/n.
    w = np.r_[np.ones(3), np.full(3, 1.0 / problem.n)]
    h = 1e-4
    best = burns
    ev = problem.evaluate([burns])[0]
    history = [ev.Ex_m]
    best_cost = float(np.linalg.norm(ev.err * w))
    for _ in range(max_iter):
        if history[-1] < tol_m:
            break
        flat = dvs.ravel()
        sets = [_burns_from(centres, dvs, a, problem.t0_s, burns)]
        for k in range(flat.size):
            x = flat.copy()
            x[k] += h
            sets.append(_burns_from(centres, x.reshape(dvs.shape), a, problem.t0_s, burns))
        evs = problem.evaluate(sets)
        e0 = evs[0].err * w
        J = np.column_stack([(e.err * w - e0) / h for e in evs[1:]])
        step = np.linalg.lstsq(J, -e0, rcond=None)[0]
        trial = (flat + step).reshape(dvs.shape)
        new = _burns_from(centres, trial, a, problem.t0_s, burns)
        if any(b0.t_end_s > b1.t_start_s for b0, b1 in itertools.pairwise(new)):
            break  # the corrected burns would overlap: keep the last valid set
        ev = problem.evaluate([new])[0]
        cost = float(np.linalg.norm(ev.err * w))
        if not cost < best_cost:
            break
        dvs, best, best_cost = trial, new, cost
        history.append(ev.Ex_m)
    return best, history
