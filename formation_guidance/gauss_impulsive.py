"""Optimal N-impulse formation reconfiguration in mean elements (Sengupta 2003 Secs 5.2.2-5.2.3).

The chief's mean true anomaly is the independent variable. Unknowns: the N impulses' RTN
components dv_k (in the deputy's own r, theta, h axes), the anomalies phi_k at which they are
applied (measured from the chief's anomaly at the epoch, f_C = f_C0 + phi) and the end of a
terminal coast phi_f, 4N + 1 in all. Both spacecraft coast on the secular J2 rates (Eqs 2.15,
``mean_elements.propagate_mean``); each impulse jumps the deputy's mean elements by Gauss's
equations (Eq. 2.21, ``gauss.apply_impulse_mean``). Cost J = sum W_k |dv_k| (Eq. 5.1); six
equality constraints e_D(f_f) - e_C(f_f) = delta_e(rho_f, alpha0_f) (Eq. 5.2) with delta_e of
Table 3.2 (``formation_design.pco_element_differences``) at the chief's elements at f_f.

The constraints are imposed in metres, as the nonsingular combinations a [da / a, de, di,
sin i dRAAN, dargp + dM + cos i dRAAN, e dM] of the element errors (an invertible map for
e > 0, sin i > 0), which keeps the 1 / e of the argp and M rows out of the solver's scaling.
SLSQP (scipy; the thesis used NPOPT) from the best starts of a grid of impulse anomalies, each
start's dv the minimum-norm solution of the constraints linearised in dv; the cost gradient is
analytic, the constraint Jacobian central differences (cheap: one evaluation is ~0.2 ms).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from formation_guidance.constants import MU_EARTH, R_EARTH
from formation_guidance.elements import OrbitalElements
from formation_guidance.formation_design import pco_element_differences
from formation_guidance.gauss import apply_impulse_mean
from formation_guidance.kepler import mean_from_true, true_from_mean
from formation_guidance.mean_elements import J2_EARTH, mean_rates, propagate_mean
from formation_guidance.mean_oe_feedback import element_error

# Grid of first-impulse anomalies tried per orbit, and the starts refined by SLSQP.
SEED_ANOMALIES = 16
N_STARTS = 4
# Seeds space the impulses by these fractions of one orbit / N (Sengupta's impulses are ~180
# deg apart at low e, ~45 deg apart about apogee at e = 0.82).
SEED_SPREADS = (1.0, 0.5, 0.25)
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

    ``span_rad`` bounds every anomaly: 0 <= phi_1 <= ... <= phi_N <= phi_f <= span_rad.
    ``weights`` are the W_k of Eq. 5.1 (default all 1). Without ``free_coast`` the terminal
    coast is dropped (phi_f = phi_N).
    """

    chief0: OrbitalElements
    deputy0: OrbitalElements
    radius_m: float
    phase_rad: float
    n_impulses: int = 2
    span_rad: float = 2 * math.pi
    weights: tuple[float, ...] | None = None
    free_coast: bool = True  # False: the constraints hold right at the last impulse
    mu: float = MU_EARTH
    j2: float = J2_EARTH
    re_m: float = R_EARTH

    def __post_init__(self) -> None:
        c = self.chief0
        object.__setattr__(self, "_f0", float(true_from_mean(c.M_rad, c.e)))
        object.__setattr__(self, "_M_dot", mean_rates(c, self.mu, self.j2, self.re_m)[2])
        w = self.weights or (1.0,) * self.n_impulses
        if len(w) != self.n_impulses:
            raise ValueError(f"weights: need {self.n_impulses} values, got {len(w)}")
        object.__setattr__(self, "_w", np.asarray(w, float))

    @property
    def n_vars(self) -> int:
        return 4 * self.n_impulses + 1

    @property
    def f0_rad(self) -> float:
        return self._f0

    def time_of(self, phi_rad: float) -> float:
        """Seconds after the epoch at which the chief's mean true anomaly has advanced by phi
        (its mean anomaly runs at the secular rate of Eq. 2.15c)."""
        c = self.chief0
        M = float(mean_from_true(self._f0 + phi_rad, c.e))
        M0 = float(mean_from_true(self._f0, c.e))
        return (M - M0) / self._M_dot

    def phi_of(self, t_s: float) -> float:
        """Inverse of ``time_of``."""
        c = self.chief0
        M0 = float(mean_from_true(self._f0, c.e))
        return float(true_from_mean(M0 + self._M_dot * t_s, c.e)) - self._f0

    # --- the decision vector x = [phi_1..phi_N, dv_1 (3) .. dv_N (3), phi_f] ------------------

    def unpack(self, x: NDArray) -> tuple[NDArray, NDArray, float]:
        n = self.n_impulses
        return x[:n], x[n : 4 * n].reshape(n, 3), float(x[4 * n])

    def pack(self, phi: NDArray, dv: NDArray, phi_f: float) -> NDArray:
        return np.concatenate([np.asarray(phi, float), np.ravel(dv), [phi_f]])

    def fly(self, x: NDArray) -> tuple[OrbitalElements, OrbitalElements, list[OrbitalElements]]:
        """(deputy, chief) mean elements at phi_f and the deputy's just before each impulse."""
        phi, dv, phi_f = self.unpack(x)
        dep, t_prev, before = self.deputy0, 0.0, []
        for p, d in zip(phi, dv, strict=True):
            t = self.time_of(float(p))
            dep = propagate_mean(dep, t - t_prev, self.mu, self.j2, self.re_m)
            before.append(dep)
            dep = apply_impulse_mean(dep, d, self.mu)
            t_prev = t
        t_f = self.time_of(phi_f)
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
        """d residual / dx (6, 4N + 1), central differences."""
        J = np.empty((6, x.size))
        for k in range(x.size):
            h = 1e-6 if k < self.n_impulses or k == x.size - 1 else 1e-5
            e = np.zeros_like(x)
            e[k] = h
            J[:, k] = (self.residual(x + e) - self.residual(x - e)) / (2 * h)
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
        firsts = np.linspace(0.0, span, max(2, int(SEED_ANOMALIES * span / orbit)) + 1)
        ends = (False, True) if self.free_coast else (False,)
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
        return [(0.0, self.span_rad)] * n + [(None, None)] * (3 * n) + [(0.0, self.span_rad)]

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
        if not self.free_coast:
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

    def solution(self, x: NDArray, wall_s: float, starts: int, iterations: int):
        phi, dv, phi_f = self.unpack(x)
        dep, _, before = self.fly(x)
        norms = np.linalg.norm(dv, axis=1)
        return ImpulsiveSolution(
            phi_rad=phi.copy(),
            t_s=np.array([self.time_of(float(p)) for p in phi]),
            dv_rtn_mps=dv.copy(),
            phi_final_rad=phi_f,
            t_final_s=self.time_of(phi_f),
            dv_total_mps=float(norms.sum()),
            cost=float(self._w @ norms),
            residual_m=self.residual(x),
            f0_rad=self._f0,
            deputy_final=dep,
            wall_s=wall_s,
            starts=starts,
            iterations=iterations,
            deputies_before=tuple(before),
        )

    def solve(self, n_starts: int = N_STARTS) -> ImpulsiveSolution:
        """The best feasible SLSQP solution from the ``n_starts`` cheapest seeds (the least
        infeasible one when none is feasible)."""
        t_start = time.perf_counter()
        seeds = self.seeds()[:n_starts]
        best, best_key, iters = None, None, 0
        for x0 in seeds:
            res = self.refine(x0)
            iters += int(res.nit)
            viol = float(np.max(np.abs(self.residual(res.x))))
            key = (viol > FEASIBLE_M, self.cost(res.x) if viol <= FEASIBLE_M else viol)
            if best_key is None or key < best_key:
                best, best_key = res.x, key
        return self.solution(best, time.perf_counter() - t_start, len(seeds), iters)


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
