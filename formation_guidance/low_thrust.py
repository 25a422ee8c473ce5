"""Vadali 1999 power-limited, variable-Isp low-thrust control (Eqs 29-41).

State r, v, m and costates lambda_r, lambda_v, lambda_m under gravity (the task's zonal model;
the paper's is J2 only) and the thrust acceleration 2 eps P u / (m g) (Eq. 30), with
m' = -2 eps P |u|^2 / g^2 (Eq. 31) and |u| = 1 / Isp within [1 / Isp_max, 1 / Isp_min]
(Eq. 32). The Hamiltonian of Eq. 34 gives lambda_r' = -(d grav / d r)^T lambda_v,
lambda_v' = -lambda_r (Eqs 35-36) and lambda_m' = 2 eps P lambda_v . u / (m^2 g). Control
(Eqs 37-40): u along -lambda_v; for lambda_m < 0 the unconstrained |u| = g |lambda_v| /
(2 m |lambda_m|) clipped to the Isp bounds, for lambda_m >= 0 the minimum Isp.

Direct shooting as in the paper: SLSQP over the seven initial costates and t_f, cost -m(t_f)
(Eq. 33), equality constraints on the deputy's Brouwer mean elements at t_f (the chief's plus
the desired differences, da and de rate matched: Vadali Eqs 19-21) and lambda_m(t_f) = -1
(Eq. 41). The costate and state equations are integrated together with scipy's DOP853 (the
project's propagator carries no costates); the gravity gradient is a central difference of
``gravity.gravity_accel``.

What the paper leaves unspecified, and what is chosen here: the mass (77 kg, its Techsat-21
estimate), the efficiency eps (0.5: with P = 1 kW and Isp = 1200 s it gives the paper's
0.085 N peak thrust), g = 9.80665 m/s^2, and the start: the linearised energy-optimal
control for the needed mean-element change (Gauss's equations, the costate transition along
the coast), then least squares on the costates and t_f (``_guess``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from formation_guidance.errors import PlanningError
from formation_guidance.gauss import dcm_rtn_eci, gauss_matrix_classical
from formation_guidance.gravity import GravityModel, gravity_accel
from formation_guidance.mean_elements import mean_elements_from_eci
from formation_guidance.vadali_impulsive import wrap

if TYPE_CHECKING:
    from formation_guidance.problem import GuidanceSpec

G0_MPS2 = 9.80665
GRAD_STEP_M = 1.0  # central-difference step of the gravity gradient
FEASIBLE_KM = 1e-3  # terminal mean-element conditions met: every length within 1 m


@dataclass(frozen=True)
class LowThrustConfig:
    """Thruster of Vadali 1999's low-thrust section: Isp bounds (s), power (W), efficiency,
    initial mass (kg)."""

    mass_kg: float = 77.0
    isp_min_s: float = 1200.0
    isp_max_s: float = 2500.0
    power_w: float = 1000.0
    efficiency: float = 0.5

    @property
    def k(self) -> float:
        """2 eps P / g (N s): thrust = k |u|, accel = k |u| / m."""
        return 2.0 * self.efficiency * self.power_w / G0_MPS2

    def accel_max_mps2(self, mass_kg: float | None = None) -> float:
        """Thrust acceleration at Isp_min (the largest)."""
        return self.k / (self.isp_min_s * (mass_kg or self.mass_kg))

    def control(self, lam_v: NDArray, lam_m: float, m: float) -> NDArray:
        """u (s^-1 in |u| = 1 / Isp) of Eqs 37-40."""
        nv = float(np.linalg.norm(lam_v))
        if nv == 0.0:
            return np.zeros(3)
        if lam_m < 0.0:
            mag = G0_MPS2 * nv / (2.0 * m * -lam_m)
            mag = min(max(mag, 1.0 / self.isp_max_s), 1.0 / self.isp_min_s)
        else:
            mag = 1.0 / self.isp_min_s
        return -mag * lam_v / nv


def _gravity_gradient(r: NDArray, model: GravityModel) -> NDArray:
    """d grav / d r (3 x 3) by central differences (one batched call)."""
    pts = r + GRAD_STEP_M * np.vstack([np.eye(3), -np.eye(3)])
    acc = gravity_accel(pts, model)
    return ((acc[:3] - acc[3:]) / (2 * GRAD_STEP_M)).T


def _rhs(cfg: LowThrustConfig, model: GravityModel):
    k = cfg.k

    def f(_t: float, y: NDArray) -> NDArray:
        # y = [chief r, v (6), deputy r, v (6), m, lam_r (3), lam_v (3), lam_m]
        rc, vc, r, v, m = y[0:3], y[3:6], y[6:9], y[9:12], y[12]
        lam_r, lam_v, lam_m = y[13:16], y[16:19], y[19]
        u = cfg.control(lam_v, lam_m, m)
        acc = gravity_accel(np.array([rc, r]), model)
        out = np.empty(20)
        out[0:3], out[3:6] = vc, acc[0]
        out[6:9], out[9:12] = v, acc[1] + k * u / m
        out[12] = -k / G0_MPS2 * float(u @ u)
        out[13:16] = -_gravity_gradient(r, model).T @ lam_v
        out[16:19] = -lam_r
        out[19] = k * float(lam_v @ u) / m**2
        return out

    return f


@dataclass(frozen=True)
class LowThrustProblem:
    """Chief and deputy ECI states at t0, desired mean differences at t_f, thruster, model."""

    chief0: NDArray
    deputy0: NDArray
    target: NDArray  # [da_m, de, di, draan, dargp, dM]
    config: LowThrustConfig
    model: GravityModel
    # Tight: SLSQP and the least-squares start difference the flown arc, and the adaptive
    # steps' noise must stay far below what a 1e-4 change of the unknowns does.
    rtol: float = 1e-12
    atol: float = 1e-6

    def fly(self, lam0: NDArray, tf_s: float, dense: bool = False):
        """Integrate state and costates from t0 (= 0) to tf_s; solve_ivp's result."""
        from scipy.integrate import solve_ivp  # deferred: 0.4 s to import (issue 14)

        y0 = np.concatenate([self.chief0, self.deputy0, [self.config.mass_kg], lam0])
        return solve_ivp(
            _rhs(self.config, self.model),
            (0.0, tf_s),
            y0,
            method="DOP853",
            rtol=self.rtol,
            atol=self.atol,
            dense_output=dense,
        )

    def mean_residual(self, y_f: NDArray) -> NDArray:
        """Deputy minus chief minus target mean differences at t_f (angles wrapped)."""
        g = self.model
        j2 = g.zonals.get(2, 0.0)
        c = mean_elements_from_eci(y_f[0:3], y_f[3:6], g.mu, j2, g.re_m).as_array()
        d = mean_elements_from_eci(y_f[6:9], y_f[9:12], g.mu, j2, g.re_m).as_array()
        res = d - c - self.target
        res[3:] = wrap(res[3:])
        return res

    def lengths_km(self, res: NDArray) -> NDArray:
        """A residual (or the columns of a 6 x k matrix) as lengths (km): da, a de, a di,
        a sin i draan, a e dargp and a (dargp + dM) (the along-track angle; argp and M alone
        carry 1 / e)."""
        return self._length_matrix @ res / 1e3

    @functools.cached_property
    def _length_matrix(self) -> NDArray:
        el = mean_elements_from_eci(self.chief0[:3], self.chief0[3:], self.model.mu)
        a, e, si = el.a_m, el.e, math.sin(el.i_rad)
        L = np.diag([1.0, a, a, a * si, a * e, a])
        L[5, 4] = a
        return L


@dataclass(frozen=True)
class LowThrustSolution:
    """Initial costates, t_f (s from t0), fuel, peak acceleration, and the flown arc."""

    lam0: NDArray
    tf_s: float
    fuel_kg: float
    peak_accel_mps2: float
    isp_range_s: tuple[float, float]
    residual: NDArray  # mean differences at t_f minus target
    residual_km: float
    lam_m_final: float
    success: bool
    iterations: int
    wall_s: float
    arc: object = field(repr=False)  # solve_ivp dense solution
    config: LowThrustConfig = field(repr=False, default_factory=LowThrustConfig)

    def control(self, t_s: float) -> NDArray:
        """u (1 / Isp units) along the solved arc at t_s from t0 (zero after t_f)."""
        if not 0.0 <= t_s <= self.tf_s:
            return np.zeros(3)
        y = self.arc.sol(t_s)
        return self.config.control(y[16:19], float(y[19]), float(y[12]))

    def accel_eci_mps2(self, t_s: float) -> NDArray:
        """Thrust acceleration (ECI, m/s^2) of the solved arc at t_s from t0."""
        if not 0.0 <= t_s <= self.tf_s:
            return np.zeros(3)
        y = self.arc.sol(t_s)
        return self.config.k * self.control(t_s) / float(y[12])


def _coast_with_adjoint(problem: LowThrustProblem, t_max_s: float):
    """Chief and deputy coasting, with the costate transition Psi (6 x 6, d[lambda_r,
    lambda_v](t) / d[lambda_r, lambda_v](0) of Eqs 35-36 along the deputy's coast): dense."""
    g = problem.model

    def f(_t: float, y: NDArray) -> NDArray:
        rc, vc, r, v = y[0:3], y[3:6], y[6:9], y[9:12]
        psi = y[12:].reshape(6, 6)
        acc = gravity_accel(np.array([rc, r]), g)
        G = _gravity_gradient(r, g)
        dpsi = np.vstack([-G.T @ psi[3:], -psi[:3]])
        return np.concatenate([vc, acc[0], v, acc[1], dpsi.ravel()])

    from scipy.integrate import solve_ivp  # deferred: 0.4 s to import (issue 14)

    y0 = np.concatenate([problem.chief0, problem.deputy0, np.eye(6).ravel()])
    return solve_ivp(f, (0.0, t_max_s), y0, method="DOP853", rtol=1e-10, atol=1e-9,
                     dense_output=True)  # fmt: skip


def _energy_optimal(problem: LowThrustProblem, arc, T: float) -> tuple[NDArray, float]:
    """Initial [lambda_r, lambda_v] of the unconstrained control (Eq. 37, lambda_m = -1:
    accel = -lambda_v / s, s = 2 m^2 / (k g)) meeting the six mean-element conditions at T to
    first order (Gauss's equations along the coast, trapezoid rule), and its peak
    acceleration."""
    g = problem.model
    j2 = g.zonals.get(2, 0.0)
    cfg = problem.config
    s = 2 * cfg.mass_kg**2 / (cfg.k * G0_MPS2)
    ts = np.linspace(0.0, T, 25)
    ys = arc.sol(ts).T
    yf = np.concatenate([ys[-1, :12], [0.0], np.zeros(7)])
    need = -problem.lengths_km(problem.mean_residual(yf))
    w = np.full(len(ts), T / (len(ts) - 1))
    w[[0, -1]] /= 2
    A = np.zeros((6, 6))
    for wk, y in zip(w, ys, strict=True):
        r, v = y[6:9], y[9:12]
        el = mean_elements_from_eci(r, v, g.mu, j2, g.re_m)
        B = problem.lengths_km(gauss_matrix_classical(el, g.mu) @ dcm_rtn_eci(r, v))
        A += wk * B @ (-y[12:].reshape(6, 6)[3:] / s)
    lam = np.linalg.solve(A, need)
    peak = max(float(np.linalg.norm(y[12:].reshape(6, 6)[3:] @ lam)) / s for y in ys)
    return lam, peak


def _guess(problem: LowThrustProblem, fill: float = 0.9, n_grid: int = 40, tries: int = 4):
    """A start: the shortest t_f on a grid (up to one chief orbit) whose linearised
    energy-optimal control (``_energy_optimal``) peaks below ``fill`` of the Isp_min
    acceleration (then the next ``tries`` - 1 grid values while the least squares stall);
    trust-region least squares on (lambda_r0, lambda_v0, t_f) with the full control law
    (Eqs 37-40) for the six conditions; lambda_m0 from lambda_m(t_f) = -1.
    Returns (lambda0, t_f)."""
    from scipy.optimize import least_squares

    cfg = problem.config
    el = mean_elements_from_eci(problem.chief0[:3], problem.chief0[3:], problem.model.mu)
    period = el.period_s(problem.model.mu)
    arc = _coast_with_adjoint(problem, period)
    cap = fill * cfg.accel_max_mps2()
    grid = [
        (lam, float(T), peak)
        for T in np.linspace(period / n_grid, period, n_grid)
        for lam, peak in [_energy_optimal(problem, arc, float(T))]
    ]
    ok = [g for g in grid if g[2] <= cap]
    # The shortest admissible t_f first, then the next ones: at the Isp bounds the least
    # squares can stall a few metres short (the control sits on its Isp_max floor).
    candidates = ok[:tries] if ok else sorted(grid, key=lambda g: g[2])[:1]
    best: tuple[float, NDArray, float] | None = None
    for lam6, T, _ in candidates:
        scale = float(np.linalg.norm(lam6[3:]))

        def full(z: NDArray, T: float = T, scale: float = scale) -> NDArray:
            return np.concatenate([z[:3] * scale / T, z[3:6] * scale, [-1.0]])

        def f(z: NDArray, T: float = T, full=full) -> NDArray:
            y = problem.fly(full(z), z[6] * T).y[:, -1]
            return problem.lengths_km(problem.mean_residual(y))

        # Seven unknowns for six conditions (t_f free: at Isp_min the control only has the
        # five degrees of freedom of its direction): trust-region least squares.
        z0 = np.concatenate([lam6[:3] * T / scale, lam6[3:] / scale, [1.0]])
        sol = least_squares(
            f, z0, method="trf", bounds=(np.r_[[-np.inf] * 6, 0.1], np.r_[[np.inf] * 6, 10.0]),
            xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=60, diff_step=1e-4, x_scale="jac",
        )  # fmt: skip
        miss = float(np.max(np.abs(sol.fun)))
        if best is None or miss < best[0]:
            lam, tf = full(sol.x), float(sol.x[6] * T)
            lam[6] -= problem.fly(lam, tf).y[19, -1] + 1.0
            best = (miss, lam, tf)
        if miss < FEASIBLE_KM:
            break
    return best[1], best[2]


def solve_low_thrust(problem: LowThrustProblem, maxiter: int = 40) -> LowThrustSolution:
    """Direct shooting on (lambda_r0, lambda_v0, lambda_m0, t_f) by SLSQP (Vadali 1999: NPOPT):
    minimise -m(t_f) subject to the six mean-element conditions and lambda_m(t_f) = -1.
    PlanningError when the constraints are not met."""
    from scipy.optimize import minimize  # deferred: heavy import, only for this method

    t_start = time.perf_counter()
    lam0, T = _guess(problem)
    m0 = problem.config.mass_kg
    # Unknowns scaled to order one: costates by their start, t_f by the guess.
    sc = np.concatenate([np.maximum(np.abs(lam0[:6]), 1e-3 * np.max(np.abs(lam0[:6]))), [1.0]])
    memo: dict[bytes, NDArray] = {}

    def run(z: NDArray) -> NDArray:
        key = z.tobytes()
        if key not in memo:
            sol = problem.fly(z[:7] * sc, z[7] * T)
            memo.clear()
            memo[key] = sol.y[:, -1]
        return memo[key]

    def cost(z: NDArray) -> float:
        return (m0 - run(z)[12]) / 1e-3  # fuel in g

    feasible: list[tuple[float, NDArray]] = []  # (fuel, z) of every point meeting them

    def cons(z: NDArray) -> NDArray:
        y = run(z)
        c = np.concatenate([problem.lengths_km(problem.mean_residual(y)), [y[19] + 1.0]])
        if np.max(np.abs(c[:6])) < FEASIBLE_KM and abs(c[6]) < 1e-4:
            feasible.append((m0 - y[12], z.copy()))
        return c

    z0 = np.concatenate([lam0 / sc, [1.0]])
    cons(z0)
    res = minimize(
        cost,
        z0,
        method="SLSQP",
        bounds=[(None, None)] * 7 + [(0.05, 5.0)],
        constraints=[{"type": "eq", "fun": cons}],
        options={"maxiter": maxiter, "ftol": 1e-9, "eps": 1e-4},
    )
    # SLSQP's last iterate can end just outside the constraints: keep the cheapest point
    # seen that meets them (the start does, when its least squares converged).
    cons(res.x)
    z = min(feasible, key=lambda fz: fz[0])[1] if feasible else res.x
    lam, tf = z[:7] * sc, float(z[7] * T)
    arc = problem.fly(lam, tf, dense=True)
    y = arc.y[:, -1]
    r = problem.mean_residual(y)
    r_km = float(np.max(np.abs(problem.lengths_km(r))))
    ok = r_km < FEASIBLE_KM and abs(y[19] + 1.0) < 1e-4
    sol = LowThrustSolution(
        lam0=lam,
        tf_s=tf,
        fuel_kg=float(m0 - y[12]),
        peak_accel_mps2=0.0,
        isp_range_s=(0.0, 0.0),
        residual=r,
        residual_km=r_km,
        lam_m_final=float(y[19]),
        success=ok,
        iterations=int(res.nit),
        wall_s=0.0,
        arc=arc,
        config=problem.config,
    )
    ts = np.linspace(0.0, tf, 201)
    acc = np.array([np.linalg.norm(sol.accel_eci_mps2(t)) for t in ts])
    isp = np.array([1.0 / np.linalg.norm(sol.control(t)) for t in ts])
    sol = dataclasses.replace(
        sol,
        peak_accel_mps2=float(acc.max()),
        isp_range_s=(float(isp.min()), float(isp.max())),
        wall_s=time.perf_counter() - t_start,
    )
    if not ok:
        raise PlanningError(
            f"low_thrust: shooting did not meet the terminal conditions (mean residual "
            f"{r_km * 1e3:.3g} m, lambda_m(t_f) = {y[19]:.4g}) after {res.nit} iterations"
        )
    return sol


def example_problem(
    model: GravityModel | None = None, pos_m: float = 100.0, vel_mps: float = 0.1
) -> LowThrustProblem:
    """Vadali 1999's low-thrust example: the chief of Example 1 (r0 = [5883.7397, 2274.2509,
    2524.0672] km, v0 = [-3.9273, 4.5469, 5.0533] km/s: the printed v0 has no minus sign on
    its first component, which with these r0 gives i ~ 0.84 rad and e ~ 0.05 only with it);
    desired mean differences di = 0.00057, draan = dargp = 0.01, dM = -0.01 (rad) with da, de
    rate matched (Eqs 19-21); the deputy at those mean elements disturbed by 100 m and 0.1 m/s
    along each ECI axis (``pos_m``, ``vel_mps``). J2 only, as the paper's Eqs 5-6."""
    from formation_guidance.constants import J_ZONAL, MU_EARTH, R_EARTH
    from formation_guidance.mean_elements import eci_from_mean_elements
    from formation_guidance.vadali_design import GeometricDifferences, method1_mean_elements

    g = model or GravityModel(mu=MU_EARTH, re_m=R_EARTH, zonals={2: J_ZONAL[2]})
    j2 = g.zonals.get(2, 0.0)
    chief0 = np.array([5883.7397e3, 2274.2509e3, 2524.0672e3, -3.9273e3, 4.5469e3, 5.0533e3])
    chief_m = mean_elements_from_eci(chief0[:3], chief0[3:], g.mu, j2, g.re_m)
    # The desired deputy: method 1 (Eqs 20-21) for the geometric differences.
    dep_m = method1_mean_elements(chief_m, GeometricDifferences(0.00057, 0.01, 0.01, -0.01), g)
    target = dep_m.as_array() - chief_m.as_array()
    # About the chief's true state by the difference of the two mean-to-osculating maps.
    x_dep = np.concatenate(eci_from_mean_elements(dep_m, g.mu, j2, g.re_m))
    x_chief = np.concatenate(eci_from_mean_elements(chief_m, g.mu, j2, g.re_m))
    deputy0 = chief0 + (x_dep - x_chief) + np.r_[np.full(3, pos_m), np.full(3, vel_mps)]
    return LowThrustProblem(chief0, deputy0, target, LowThrustConfig(), g)


# maneuver options of the low_thrust method and their defaults (Vadali 1999's Techsat-21 values)
OPTION_DEFAULTS = {"isp_min_s": 1200.0, "isp_max_s": 2500.0, "power_w": 1000.0, "efficiency": 0.5}


def config_from_spec(spec: GuidanceSpec) -> LowThrustConfig:
    """The low_thrust thruster of a guidance task: mass from ``thruster.mass_kg``, the Isp
    bounds, power and efficiency from the maneuver options. ScenarioError naming the key."""
    from formation_guidance.errors import ScenarioError

    if spec.target.type not in ("elements_delta", "pco_elements"):
        raise ScenarioError(
            f"{spec.deputy}.target.type: low_thrust needs a mean-element target "
            f"(elements_delta, pco_elements), got {spec.target.type!r}"
        )
    mass = spec.thruster.mass_kg
    if mass is None:
        raise ScenarioError(f"{spec.deputy}.thruster.mass_kg: low_thrust needs the wet mass")
    vals = {}
    for key, default in OPTION_DEFAULTS.items():
        v = spec.options.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
            raise ScenarioError(f"maneuver.{key}: must be a number > 0, got {v!r}")
        vals[key] = float(v)
    if vals["isp_min_s"] > vals["isp_max_s"]:
        raise ScenarioError("maneuver.isp_min_s: must not exceed maneuver.isp_max_s")
    if vals["efficiency"] > 1.0:
        raise ScenarioError("maneuver.efficiency: must be <= 1")
    cfg = LowThrustConfig(mass_kg=float(mass), **vals)
    if spec.accel_max_mps2 < cfg.accel_max_mps2() * (1 - 1e-9):
        raise ScenarioError(
            f"{spec.deputy}.thruster.accel_max_mps2: low_thrust needs at least "
            f"{cfg.accel_max_mps2():.6g} m/s^2 (2 eps P / (m g Isp_min))"
        )
    return cfg


@dataclass
class LowThrustGuidance:
    """The low_thrust method onboard: at the first synchronized states the shooting problem
    is solved (the deputy's target as mean differences at t_f), then the command at each
    control step is the solved arc's acceleration at that time (open loop), zero after t_f."""

    spec: GuidanceSpec
    config: LowThrustConfig
    solution: LowThrustSolution | None = None
    t0_s: float = 0.0
    failure: str = ""

    def problem(self, chief0: NDArray, deputy0: NDArray) -> LowThrustProblem:
        from formation_guidance.vadali_impulsive import target_differences

        g = self.spec.gravity
        j2 = g.zonals.get(2, 0.0)
        chief_m = mean_elements_from_eci(chief0[:3], chief0[3:], g.mu, j2, g.re_m)
        d = target_differences(self.spec.target, chief_m, j2, g.re_m)
        return LowThrustProblem(np.asarray(chief0), np.asarray(deputy0), d, self.config, g)

    def command(self, t_s: float, chief: NDArray, deputy: NDArray) -> tuple[NDArray, dict]:
        """ECI acceleration (m/s^2) to hold from t_s, and status values."""
        if self.solution is None and not self.failure:
            try:
                self.solution = solve_low_thrust(self.problem(chief, deputy))
                self.t0_s = t_s
            except PlanningError as exc:
                self.failure = str(exc)
        if self.solution is None:
            return np.zeros(3), {"failed": self.failure}
        sol, tau = self.solution, t_s - self.t0_s
        u = sol.control(tau)
        nu = float(np.linalg.norm(u))
        values: dict = {
            "tf_s": self.t0_s + sol.tf_s,
            "fuel_planned_kg": sol.fuel_kg,
            "isp_s": 1.0 / nu if nu > 0 else 0.0,
            "thrusting": 1.0 if nu > 0 else 0.0,
        }
        return sol.accel_eci_mps2(tau), values
