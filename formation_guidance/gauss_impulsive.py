"""Optimal N-impulse formation reconfiguration in mean elements (Sengupta 2003 Secs 5.2.2-5.2.3).

The chief's mean true anomaly is the independent variable. Unknowns: the N impulses' RTN
components dv_k (in the deputy's own r, theta, h axes), the anomalies phi_k at which they are
applied (measured from the chief's anomaly at the epoch, f_C = f_C0 + phi) and the end of a
terminal coast phi_f, 4N + 1 in all. Both spacecraft coast on the secular J2 rates (Eqs 2.15,
``mean_elements.propagate_mean``); each impulse jumps the deputy's mean elements by Gauss's
equations (Eq. 2.21, ``gauss.apply_impulse_mean``) or exactly (IMPULSE_MODELS). Cost
J = sum W_k |dv_k| (Eq. 5.1); six equality constraints e_D(f_f) - e_C(f_f) =
delta_e(rho_f, alpha0_f) (Eq. 5.2) with delta_e of Table 3.2
(``formation_design.pco_element_differences``) at the chief's elements at f_f.

The constraints are imposed in metres, as the nonsingular combinations a [da / a, de, di,
sin i dRAAN, dargp + dM + cos i dRAAN, e dM] of the element errors (an invertible map for
e > 0, sin i > 0), which keeps the 1 / e of the argp and M rows out of the solver's scaling.
SLSQP (scipy; the thesis used NPOPT) from the best starts of a grid of impulse anomalies, each
start's dv the minimum-norm solution of the constraints linearised in dv; the cost gradient is
analytic, the constraint Jacobian forward differences (cheap: one evaluation is ~0.2 ms).

Then execution in the truth model: the thesis's impulse scheme (``apply_impulse_thesis``,
``fly_thesis_impulses``), finite burns (``impulse_burns``), the PCO read back from a flight
(``fit_pco``), and the planner of method gauss_impulsive (``plan``).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from formation_guidance.constants import MU_EARTH, R_EARTH
from formation_guidance.elements import OrbitalElements, eci_from_elements, elements_from_eci
from formation_guidance.errors import PlanningError, ScenarioError
from formation_guidance.formation_design import pco_element_differences, pco_mean_elements
from formation_guidance.frames import dcm_lvlh_eci, relative_state
from formation_guidance.gauss import (
    apply_impulse_kepler,
    apply_impulse_mean,
    apply_impulse_osculating,
    dcm_rtn_eci,
)
from formation_guidance.gravity import GravityModel
from formation_guidance.kepler import mean_from_true, true_from_mean
from formation_guidance.mean_elements import (
    J2_EARTH,
    eci_from_mean_elements,
    mean_elements_from_eci,
    mean_rates,
    propagate_mean,
)
from formation_guidance.mean_oe_feedback import element_error
from formation_guidance.problem import GuidanceSpec
from formation_guidance.propagator import Burn, propagate
from formation_guidance.relative_orbits import FormationSpec
from formation_guidance.two_impulse import PLAN_INTEGRATOR

# Grid of first-impulse anomalies tried per orbit, and the starts refined by SLSQP.
SEED_ANOMALIES = 16
N_STARTS = 4
# Seeds space the impulses by these fractions of one orbit / N (Sengupta's impulses are ~180
# deg apart at low e, ~45 deg apart about apogee at e = 0.82).
SEED_SPREADS = (1.0, 0.5, 0.25)
COASTS = ("free", "none", "window")
# How an impulse jumps the mean elements: Eq. 2.21 (first order; the thesis's model), or the
# exact two-body velocity change of the mean state (Sec. 5.2.3's execution): at e = 0.005 the
# first-order error is ~|dv / v|^2 / e in e, ~20 m of a 2 km PCO for 1.3 m/s impulses.
# "osculating": the physical impulse (Brouwer osculating state + dv -> mean elements).
IMPULSE_MODELS = ("gauss", "kepler", "osculating")
# Constraint residual accepted as met (m, each nonsingular combination).
FEASIBLE_M = 1e-3
SLSQP_FTOL = 1e-8  # cost change (m/s) at convergence: tighter only spends iterations
# SLSQP stops once the summed constraint violation is below ftol too: in km, the residual's
# rounding noise (~1e-7 m at a = 42000 km) stays below it.
RESIDUAL_UNIT_M = 1e3
_DV_SMOOTH = 1e-9  # m/s: |dv| is smoothed as sqrt(|dv|^2 + s^2) so the gradient exists at 0


@dataclass(frozen=True)
class ImpulsiveSolution:
    """An optimal N-impulse reconfiguration: anomalies (rad from the chief's epoch anomaly),
    times (s after the epoch), RTN impulses (m/s), terminal coast end, constraint residual (m)."""

    phi_rad: NDArray  # (N,)
    t_s: NDArray  # (N,)
    dv_rtn_mps: NDArray  # (N, 3)
    phi_final_rad: float
    t_final_s: float
    dv_total_mps: float
    cost: float
    residual_m: NDArray  # (6,)
    f0_rad: float  # the chief's mean true anomaly at the epoch
    deputy_final: OrbitalElements  # planned mean elements at t_final_s
    wall_s: float
    cpu_s: float  # process time of the solve (wall time is noisy on a shared machine)
    starts: int
    iterations: int
    deputies_before: tuple[OrbitalElements, ...] = field(default=())  # mean, at each impulse

    @property
    def feasible(self) -> bool:
        return bool(np.max(np.abs(self.residual_m)) <= FEASIBLE_M)

    @property
    def f_chief_rad(self) -> NDArray:
        """The chief's mean true anomalies of the impulses (Table 5.1's f_C), in [0, 2 pi)."""
        return np.mod(self.f0_rad + self.phi_rad, 2 * np.pi)


@dataclass(frozen=True)
class ReconfigurationProblem:
    """Sengupta 2003 Sec. 5.2.3: from the deputy's mean elements to the PCO (radius_m,
    phase_rad) about the chief, both given as mean elements at the epoch (t = 0).

    ``span_rad`` bounds every anomaly: phi_min <= phi_1 <= ... <= phi_N <= phi_f <= span_rad.
    ``weights`` are the W_k of Eq. 5.1 (default all 1). ``coast``: "free" (the thesis's
    terminal coast, phi_f an unknown), "none" (phi_f = phi_N) or "window" (phi_f = span_rad:
    on the target at the window's end, what a guidance task asks).
    """

    chief0: OrbitalElements
    deputy0: OrbitalElements
    radius_m: float
    phase_rad: float
    n_impulses: int = 2
    span_rad: float = 2 * math.pi
    weights: tuple[float, ...] | None = None
    coast: str = "free"  # free | none | window
    impulse: str = "gauss"  # gauss (Eq. 2.21) | kepler (exact two-body) | osculating
    phi_min_rad: float = 0.0  # earliest impulse anomaly (room for a centred finite burn)
    mu: float = MU_EARTH
    j2: float = J2_EARTH
    re_m: float = R_EARTH

    def __post_init__(self) -> None:
        c = self.chief0
        object.__setattr__(self, "_f0", float(true_from_mean(c.M_rad, c.e)))
        object.__setattr__(self, "_M_dot", mean_rates(c, self.mu, self.j2, self.re_m)[2])
        object.__setattr__(self, "_M0", float(mean_from_true(self._f0, c.e)))
        w = self.weights or (1.0,) * self.n_impulses
        if len(w) != self.n_impulses:
            raise ValueError(f"weights: need {self.n_impulses} values, got {len(w)}")
        if self.impulse not in IMPULSE_MODELS:
            raise ValueError(f"impulse: must be one of {', '.join(IMPULSE_MODELS)}")
        if self.coast not in COASTS:
            raise ValueError(f"coast: must be one of {', '.join(COASTS)}, got {self.coast!r}")
        object.__setattr__(self, "_w", np.asarray(w, float))

    @property
    def n_vars(self) -> int:
        return 4 * self.n_impulses + 1

    @property
    def f0_rad(self) -> float:
        return self._f0

    def times_of(self, phi_rad: NDArray) -> NDArray:
        """Seconds after the epoch at which the chief's mean true anomaly has advanced by phi
        (its mean anomaly runs at the secular rate of Eq. 2.15c); vectorised."""
        M = mean_from_true(self._f0 + np.asarray(phi_rad, float), self.chief0.e)
        return (M - self._M0) / self._M_dot

    def time_of(self, phi_rad: float) -> float:
        return float(self.times_of(phi_rad))

    def phi_of(self, t_s: float) -> float:
        """Inverse of ``time_of``."""
        c = self.chief0
        return float(true_from_mean(self._M0 + self._M_dot * t_s, c.e)) - self._f0

    # --- the decision vector x = [phi_1..phi_N, dv_1 (3) .. dv_N (3), phi_f] ------------------

    def unpack(self, x: NDArray) -> tuple[NDArray, NDArray, float]:
        n = self.n_impulses
        return x[:n], x[n : 4 * n].reshape(n, 3), float(x[4 * n])

    def pack(self, phi: NDArray, dv: NDArray, phi_f: float) -> NDArray:
        return np.concatenate([np.asarray(phi, float), np.ravel(dv), [phi_f]])

    def fly(self, x: NDArray) -> tuple[OrbitalElements, OrbitalElements, list[OrbitalElements]]:
        """(deputy, chief) mean elements at phi_f and the deputy's just before each impulse."""
        phi, dv, phi_f = self.unpack(x)
        times = self.times_of(np.r_[phi, phi_f]).tolist()
        dep, t_prev, before = self.deputy0, 0.0, []
        for t, d in zip(times[:-1], dv, strict=True):
            dep = propagate_mean(dep, t - t_prev, self.mu, self.j2, self.re_m)
            before.append(dep)
            if self.impulse == "gauss":
                dep = apply_impulse_mean(dep, d, self.mu)
            elif self.impulse == "kepler":
                dep = apply_impulse_kepler(dep, d, self.mu)
            else:
                dep = apply_impulse_osculating(dep, d, self.mu, self.j2, self.re_m)
            t_prev = t
        t_f = times[-1]
        dep = propagate_mean(dep, t_f - t_prev, self.mu, self.j2, self.re_m)
        chief = propagate_mean(self.chief0, t_f, self.mu, self.j2, self.re_m)
        return dep, chief, before

    def residual(self, x: NDArray) -> NDArray:
        """Eq. 5.2 as six lengths (m): the nonsingular combinations of the element error."""
        dep, chief, _ = self.fly(x)
        d = element_error(dep, chief) - pco_element_differences(
            chief, self.radius_m, self.phase_rad, self.j2, self.re_m
        )
        return metres(chief, d)

    def residual_jacobian(self, x: NDArray) -> NDArray:
        """d residual / dx (6, 4N + 1), forward differences (the residual is nearly linear in
        dv; along the anomalies the truncation error is ~1e-3 of the entries)."""
        J = np.empty((6, x.size))
        r0 = self.residual(x)
        for k in range(x.size):
            h = 1e-6 if k < self.n_impulses or k == x.size - 1 else 1e-5
            e = np.zeros_like(x)
            e[k] = h
            J[:, k] = (self.residual(x + e) - r0) / h
        return J

    def cost(self, x: NDArray) -> float:
        """J = sum W_k |dv_k| (Eq. 5.1), smoothed at dv = 0."""
        _, dv, _ = self.unpack(x)
        return float(self._w @ np.sqrt(np.sum(dv * dv, axis=1) + _DV_SMOOTH**2))

    def cost_gradient(self, x: NDArray) -> NDArray:
        _, dv, _ = self.unpack(x)
        g = np.zeros_like(x)
        norms = np.sqrt(np.sum(dv * dv, axis=1) + _DV_SMOOTH**2)
        n = self.n_impulses
        g[n : 4 * n] = (self._w[:, None] * dv / norms[:, None]).ravel()
        return g

    def min_norm_dv(self, phi: NDArray, phi_f: float) -> NDArray:
        """The minimum-norm impulses (N, 3) meeting the constraints linearised in dv about
        dv = 0 at fixed anomalies (a start for SLSQP; the map is affine in dv to first order)."""
        x0 = self.pack(phi, np.zeros((self.n_impulses, 3)), phi_f)
        r0 = self.residual(x0)
        n = self.n_impulses
        h = 1e-3  # m/s
        J = np.empty((6, 3 * n))
        for k in range(3 * n):
            e = np.zeros_like(x0)
            e[n + k] = h
            J[:, k] = (self.residual(x0 + e) - r0) / h
        return (-np.linalg.pinv(J) @ r0).reshape(n, 3)

    def seeds(self) -> list[NDArray]:
        """Starts x0: the first impulse at SEED_ANOMALIES anomalies per orbit, the others
        equally spaced after it (Sec. 5.2.3; spacings SEED_SPREADS), the coast ending at the
        last impulse or the window end; dv from ``min_norm_dv``; sorted by cost."""
        n, span = self.n_impulses, self.span_rad
        orbit = min(span, 2 * math.pi)
        out = []
        lo = self.phi_min_rad
        firsts = np.linspace(lo, span, max(2, int(SEED_ANOMALIES * (span - lo) / orbit)) + 1)
        ends = {"free": (False, True), "none": (False,), "window": (True,)}[self.coast]
        for p1, spread, end in itertools.product(firsts, SEED_SPREADS, ends):
            phi = p1 + spread * orbit * np.arange(n) / n
            if phi[-1] > span:
                continue
            # Table 3.2's de moves with M_C (Sec. 5.4.2): where the coast ends matters at high
            # e, so both ends are seeded: right after the last impulse, and the window end.
            phi_f = span if end else float(phi[-1])
            dv = self.min_norm_dv(phi, phi_f)
            out.append(self.pack(phi, dv, phi_f))
        return sorted(out, key=self.cost)

    def bounds(self) -> list[tuple[float, float]]:
        n = self.n_impulses
        box = (self.phi_min_rad, self.span_rad)
        end = (self.span_rad, self.span_rad) if self.coast == "window" else box
        return [box] * n + [(None, None)] * (3 * n) + [end]

    def ordering(self) -> tuple[NDArray, NDArray]:
        """(A, b) of A x - b >= 0: phi_1 <= phi_2 <= ... <= phi_N <= phi_f."""
        n = self.n_impulses
        A = np.zeros((n, self.n_vars))
        idx = [*range(n), 4 * n]
        for row, (i, j) in enumerate(itertools.pairwise(idx)):
            A[row, i], A[row, j] = -1.0, 1.0
        return A, np.zeros(n)

    def refine(self, x0: NDArray, maxiter: int = 200):
        """SLSQP from x0 (scipy OptimizeResult)."""
        A, b = self.ordering()
        cons = [
            {
                "type": "eq",
                "fun": lambda x: self.residual(x) / RESIDUAL_UNIT_M,
                "jac": lambda x: self.residual_jacobian(x) / RESIDUAL_UNIT_M,
            },
            {"type": "ineq", "fun": lambda x: A @ x - b, "jac": lambda x: A},
        ]
        if self.coast == "none":
            cons.append({"type": "eq", "fun": lambda x: A[-1] @ x, "jac": lambda x: A[-1:]})
        return minimize(
            self.cost,
            x0,
            jac=self.cost_gradient,
            bounds=self.bounds(),
            constraints=cons,
            method="SLSQP",
            options={"maxiter": maxiter, "ftol": SLSQP_FTOL},
        )

    def solution(self, x: NDArray, wall_s: float, cpu_s: float, starts: int, iterations: int):
        phi, dv, phi_f = self.unpack(x)
        dep, _, before = self.fly(x)
        norms = np.linalg.norm(dv, axis=1)
        return ImpulsiveSolution(
            phi_rad=phi.copy(),
            t_s=self.times_of(phi),
            dv_rtn_mps=dv.copy(),
            phi_final_rad=phi_f,
            t_final_s=self.time_of(phi_f),
            dv_total_mps=float(norms.sum()),
            cost=float(self._w @ norms),
            residual_m=self.residual(x),
            f0_rad=self._f0,
            deputy_final=dep,
            wall_s=wall_s,
            cpu_s=cpu_s,
            starts=starts,
            iterations=iterations,
            deputies_before=tuple(before),
        )

    def solve(self, n_starts: int = N_STARTS) -> ImpulsiveSolution:
        """The best feasible SLSQP solution from the ``n_starts`` cheapest seeds (the least
        infeasible one when none is feasible). With another impulse model than Eq. 2.21 the
        starts are searched with Eq. 2.21 (3x-20x cheaper) and the best one refined."""
        t_start, cpu_start = time.perf_counter(), time.process_time()
        if self.impulse != "gauss":
            first = dataclasses.replace(self, impulse="gauss").solve(n_starts)
            seeds = [self.pack(first.phi_rad, first.dv_rtn_mps, first.phi_final_rad)]
            iters = first.iterations
        else:
            seeds, iters = self.seeds()[:n_starts], 0
        best, best_key = None, None
        for x0 in seeds:
            res = self.refine(x0)
            iters += int(res.nit)
            viol = float(np.max(np.abs(self.residual(res.x))))
            key = (viol > FEASIBLE_M, self.cost(res.x) if viol <= FEASIBLE_M else viol)
            if best_key is None or key < best_key:
                best, best_key = res.x, key
        return self.solution(
            best,
            time.perf_counter() - t_start,
            time.process_time() - cpu_start,
            len(seeds),
            iters,
        )


def metres(chief: OrbitalElements, d: NDArray) -> NDArray:
    """a [da / a, de, di, sin i dRAAN, dargp + dM + cos i dRAAN, e dM] (m) of element
    differences d = [da, de, di, dRAAN, dargp, dM] about ``chief``: lengths of the relative
    orbit (Sengupta Eqs 3.21-3.22: radial, along-track and cross-track amplitudes)."""
    a, e, i = chief.a_m, chief.e, chief.i_rad
    return a * np.array(
        [
            d[0] / a,
            d[1],
            d[2],
            math.sin(i) * d[3],
            d[4] + d[5] + math.cos(i) * d[3],
            e * d[5],
        ]
    )


# --- execution: the thesis's impulses in the truth model, and finite burns -------------------

# A finite burn is split into segments of at most this much of the chief's orbit, each fixed
# in ECI along the impulse's direction in the deputy's RTN axes at the segment's midpoint.
MAX_SEGMENT_RAD = math.radians(2.0)
PCO_TARGET = "pco_elements"
# Table 3.2's dM = rho / (2 a e) cos(argp + alpha0) is a small-angle result (Sec. 3.4): refuse
# chiefs so circular that it is not small.
MAX_DM_RAD = 0.2


def _model_j2(model: GravityModel) -> float:
    return model.zonals.get(2, 0.0)


def apply_impulse_thesis(x_eci: NDArray, dv_rtn_mps: NDArray, model: GravityModel) -> NDArray:
    """Sengupta 2003 Sec. 5.2.3 (last paragraph): osculating state -> mean elements -> the
    mean position and velocity, dv added in that state's RTN axes, -> mean elements ->
    osculating state. Returns the deputy's new ECI state (6,)."""
    mu, j2, re_m = model.mu, _model_j2(model), model.re_m
    mean = mean_elements_from_eci(x_eci[:3], x_eci[3:], mu, j2, re_m)
    r, v = eci_from_elements(mean, mu)
    new = elements_from_eci(r, v + dcm_rtn_eci(r, v).T @ np.asarray(dv_rtn_mps, float), mu)
    return np.concatenate(eci_from_mean_elements(new, mu, j2, re_m))


def fly_thesis_impulses(
    states0: NDArray,
    t0_s: float,
    impulses: list[tuple[float, NDArray]],
    t_end_s: float,
    model: GravityModel,
    t_eval: NDArray | None = None,
):
    """Fly [chief, deputy] from t0 to t_end in the truth model with the RTN impulses (t_s
    absolute, dv) applied as the thesis does (``apply_impulse_thesis``); the Trajectory of the
    last arc (from the last impulse, sampled at the ``t_eval`` inside it)."""
    x, t = np.array(states0, float), t0_s
    for t_k, dv in impulses:
        if t_k > t:
            x = propagate(x, t, t_k, model, (), PLAN_INTEGRATOR).final.copy()
        x[1] = apply_impulse_thesis(x[1], dv, model)
        t = max(t, t_k)
    grid = None if t_eval is None else np.asarray(t_eval, float)
    if grid is not None:
        grid = grid[(grid >= t) & (grid <= t_end_s)]
    return propagate(x, t, t_end_s, model, (), PLAN_INTEGRATOR, t_eval=grid)


def impulse_burns(
    problem: ReconfigurationProblem,
    sol: ImpulsiveSolution,
    accel_max_mps2: float,
    t0_s: float,
    window_s: float,
) -> list[Burn]:
    """Finite burns (the one Burn type) for the solution's RTN impulses: each centred on its
    impulse time (moved inside [0, window] where it would stick out) at accel_max, split into
    segments of at most MAX_SEGMENT_RAD of the chief's orbit, each fixed in ECI along dv in
    the deputy's RTN axes at its midpoint (from the planned mean elements: the burn's own
    effect on those axes is second order). ``dv_lvlh_mps`` is each segment's dv in the chief's
    LVLH axes (mean elements likewise)."""
    mu, j2, re_m = problem.mu, problem.j2, problem.re_m
    n = problem.chief0.mean_motion(mu)
    out: list[Burn] = []
    for t_k, dv, dep_k in zip(sol.t_s, sol.dv_rtn_mps, sol.deputies_before, strict=True):
        mag = float(np.linalg.norm(dv))
        if mag == 0.0:
            continue
        T = mag / accel_max_mps2
        start = min(max(t_k - T / 2, 0.0), max(window_s - T, 0.0))
        m = max(1, math.ceil(n * T / MAX_SEGMENT_RAD))
        h = T / m
        for j in range(m):
            t_mid = start + (j + 0.5) * h
            dep = propagate_mean(dep_k, t_mid - t_k, mu, j2, re_m)
            r, v = eci_from_mean_elements(dep, mu, j2, re_m)
            accel = accel_max_mps2 * (dcm_rtn_eci(r, v).T @ (dv / mag))
            chief = propagate_mean(problem.chief0, t_mid, mu, j2, re_m)
            C = dcm_lvlh_eci(*eci_from_mean_elements(chief, mu, j2, re_m))
            out.append(Burn(1, t0_s + start + j * h, h, accel, C @ accel * h))
    return out


@dataclass(frozen=True)
class PcoFit:
    """A relative orbit read as a PCO: (y + i z) a_C / r_C ~ rho exp(i (theta_C + alpha0))
    (Sengupta 2003 Eqs 3.12, 3.30), least squares over the samples."""

    radius_m: float
    phase_rad: float
    rms_m: float  # residual of the fit

    @property
    def phase_deg(self) -> float:
        return math.degrees(self.phase_rad)


def fit_pco(states: NDArray, model: GravityModel, a_chief_m: float) -> PcoFit:
    """PCO radius and phase of [chief, deputy] ECI samples (K, 2, 6): theta_C is the chief's
    osculating argument of latitude, (y, z) the deputy's LVLH position scaled by a_C / r_C."""
    w = []
    phase = []
    for x in states:
        rel = relative_state(x[0], x[1], model)
        el = elements_from_eci(x[0, :3], x[0, 3:], model.mu)
        theta = el.argp_rad + el.nu_rad
        s = a_chief_m / float(np.linalg.norm(x[0, :3]))
        w.append(complex(rel[1], rel[2]) * s)
        phase.append(np.exp(-1j * theta))
    w_arr, e_arr = np.array(w), np.array(phase)
    c = complex(np.mean(w_arr * e_arr))
    rms = float(np.sqrt(np.mean(np.abs(w_arr - c / e_arr) ** 2)))
    return PcoFit(abs(c), math.atan2(c.imag, c.real), rms)


# --- the planner of method gauss_impulsive -----------------------------------------------------


def check_spec(spec: GuidanceSpec) -> None:
    """ScenarioError naming the key unless the task's target is a PCO in mean elements."""
    if spec.target.type != PCO_TARGET:
        hint = " (the same radius_m, phase_deg)" if spec.target.type == "pco" else ""
        raise ScenarioError(
            f"target.type: method gauss_impulsive reconfigures to a PCO in mean elements, "
            f"type {PCO_TARGET} with radius_m and phase_deg{hint}; deputy '{spec.deputy}' "
            f"has a '{spec.target.type}' target"
        )


def pco_target_lvlh(chief_x: NDArray, target: FormationSpec, model: GravityModel) -> NDArray:
    """LVLH state of the deputy on a pco_elements target about the chief's ECI state
    ``chief_x``: the chief's mean elements plus Table 3.2 (``pco_mean_elements``), mapped to
    ECI. What the plan's ``target_lvlh_final`` is and what the demo judges against."""
    j2 = _model_j2(model)
    dep = pco_mean_elements(chief_x[:3], chief_x[3:], target.params, model.mu, j2, model.re_m)
    x_d = np.concatenate(eci_from_mean_elements(dep, model.mu, j2, model.re_m))
    return relative_state(chief_x, x_d, model)


def problem_from_states(
    spec: GuidanceSpec, chief0: NDArray, deputy0: NDArray, n_impulses: int = 2
) -> ReconfigurationProblem:
    """The mean-element problem of a guidance task from the chief and deputy ECI states at
    the plan epoch: both states' Brouwer mean elements, the target PCO reached at the window's
    end (coast "window"), the impulses anywhere in the window."""
    check_spec(spec)
    g = spec.gravity
    mu, j2, re_m = g.mu, _model_j2(g), g.re_m
    chief = mean_elements_from_eci(chief0[:3], chief0[3:], mu, j2, re_m)
    dep = mean_elements_from_eci(deputy0[:3], deputy0[3:], mu, j2, re_m)
    p = spec.target.params
    small = float(p["radius_m"]) / (2 * chief.a_m * max(chief.e, 1e-300))
    if small > MAX_DM_RAD:
        raise PlanningError(
            f"gauss_impulsive: Table 3.2 needs rho / (2 a e) << 1 (Sengupta 2003 Sec. 3.4; "
            f"its dM); the chief's mean e = {chief.e:.3g} makes it {small:.3g} for a "
            f"{p['radius_m']:g} m PCO"
        )
    prob = ReconfigurationProblem(
        chief, dep, float(p["radius_m"]), float(p["phase_rad"]), n_impulses,
        coast="window", impulse="osculating", mu=mu, j2=j2, re_m=re_m,
    )  # fmt: skip
    return dataclasses.replace(prob, span_rad=prob.phi_of(spec.window_s(chief0)))


def plan(spec: GuidanceSpec, chief0: NDArray, deputy0: NDArray, t0_s: float):
    """The gauss_impulsive plan (``planning.Plan``): the optimal impulses of the mean-element
    problem flown as finite burns (``impulse_burns``), predicted in the truth model against
    the target PCO about the chief's predicted state at t_f (``pco_target_lvlh``).
    PlanningError when the optimiser finds no impulses meeting Eq. 5.2 or the burns do not
    fit the window."""
    from formation_guidance.planning import plan_from_burns
    from formation_guidance.two_impulse import TwoImpulseProblem

    prob = problem_from_states(spec, chief0, deputy0)
    window = spec.window_s(chief0)
    sol = prob.solve()
    half = np.linalg.norm(sol.dv_rtn_mps, axis=1) / (2 * spec.accel_max_mps2)
    if sol.t_s[0] < half[0] or sol.t_s[-1] + half[-1] > window:
        # A centred burn would stick out of the window: keep every impulse half the longest
        # burn inside it and solve again (moving a burn instead would misplace its dv).
        margin = 1.05 * float(half.max())
        if 2 * margin >= window:
            raise PlanningError(
                f"gauss_impulsive: burns of {2 * margin:.0f} s do not fit the "
                f"{window:.0f} s window (thruster.accel_max_mps2 too small)"
            )
        prob = dataclasses.replace(
            prob, phi_min_rad=prob.phi_of(margin), span_rad=prob.phi_of(window - margin)
        )
        sol = prob.solve()
    if not sol.feasible:
        raise PlanningError(
            f"gauss_impulsive: no {prob.n_impulses}-impulse solution meets the PCO constraints "
            f"(Sengupta Eq. 5.2) within the window: residual "
            f"{np.max(np.abs(sol.residual_m)):.3g} m"
        )
    burns = impulse_burns(prob, sol, spec.accel_max_mps2, t0_s, window)
    g = spec.gravity
    chief_f = propagate(chief0, t0_s, t0_s + window, g, (), PLAN_INTEGRATOR).final[0]
    two = TwoImpulseProblem(
        chief0=chief0,
        deputy0=deputy0,
        x0_lvlh=relative_state(chief0, deputy0, g),
        x_target=pco_target_lvlh(chief_f, spec.target, g),
        t0_s=t0_s,
        tf_s=t0_s + window,
        n=prob.chief0.mean_motion(g.mu),
        accel_max_mps2=spec.accel_max_mps2,
        model=g,
        pos_tol_m=spec.pos_tol_m,
        vel_tol_mps=spec.vel_tol_mps,
        settings=PLAN_INTEGRATOR,
    )
    info = {
        "gauss_impulsive": {
            "f_chief_deg": np.degrees(sol.f_chief_rad).tolist(),
            "t_impulse_s": (t0_s + sol.t_s).tolist(),
            "dv_rtn_mps": sol.dv_rtn_mps.tolist(),
            "dv_impulsive_mps": sol.dv_total_mps,
            "residual_m": sol.residual_m.tolist(),
            "starts": sol.starts,
            "iterations": sol.iterations,
            "wall_s": sol.wall_s,
            "cpu_s": sol.cpu_s,
        }
    }
    return plan_from_burns(two, spec, "gauss_impulsive", burns, info)
