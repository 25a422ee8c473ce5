"""Impulses -> finite burns -> nonlinear overshoot: the one layer every two-impulse planner uses.

Eyer & Damaren 2009 Sections 2-3: an LVLH impulse dv at t_i becomes a burn of constant
acceleration U_max along dv, fixed in ECI from the chief's LVLH frame at t_i, lasting
T_on = |dv| / U_max (Eq. 6), flown in the project's one propagator (J2-J6); the outcome is
the position and velocity overshoot x~, v~ (LVLH, 3 components each) at t_f (Eq. 7). Many
cases are flown in one ``propagate_ensemble`` call. Chief and deputy are integrated together
so both see the same adaptive steps: their integration errors cancel in the relative state,
which is why the search integrator can be loose (checked in test/formation_guidance/test_stm.py).
"""

from __future__ import annotations

from collections.abc import Generator, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from formation_guidance.elements import elements_from_eci
from formation_guidance.errors import PlanningError
from formation_guidance.frames import dcm_lvlh_eci, relative_state
from formation_guidance.gravity import GravityModel, gravity_accel
from formation_guidance.hcw import SINGULAR_CONDITION, hcw_stm
from formation_guidance.problem import GuidanceSpec, tolerance_excess, within_tolerance
from formation_guidance.propagator import Burn, IntegratorSettings, propagate, propagate_ensemble

# Every returned plan is flown with PLAN_INTEGRATOR; searches use SEARCH_INTEGRATOR (its
# relative-state error is ~1e-6 m against PLAN_INTEGRATOR for the CanX-4&5 cases).
PLAN_INTEGRATOR = IntegratorSettings(method="dop853", rtol=1e-12, atol=1e-6)
SEARCH_INTEGRATOR = IntegratorSettings(method="dop853", rtol=1e-9, atol=1e-3)
EPHEMERIS_STEP_S = 30.0


@dataclass(frozen=True)
class Evaluation:
    """Nonlinear outcome of a plan at t_final: relative state, errors vs target, dv."""

    rel_final: NDArray  # (6,) LVLH [r_m, v_mps]
    pos_err_m: NDArray
    vel_err_mps: NDArray
    dv_total_mps: float

    @property
    def err(self) -> NDArray:
        return np.concatenate([self.pos_err_m, self.vel_err_mps])

    @property
    def Ex_m(self) -> float:
        """Position overshoot error, Eyer & Damaren 2009 Eq. 7."""
        return float(np.linalg.norm(self.pos_err_m))

    @property
    def Ev_mps(self) -> float:
        """Velocity overshoot error (Eyer & Damaren 2009 note 1)."""
        return float(np.linalg.norm(self.vel_err_mps))

    def meets(self, pos_tol_m: float, vel_tol_mps: float) -> bool:
        """Every LVLH component within its tolerance (Eyer & Damaren 2009 Section 4)."""
        return within_tolerance(self.err, pos_tol_m, vel_tol_mps)


def dv_total(u: NDArray) -> NDArray:
    """|dv1| + |dv2| for u = [dv1; dv2] (..., 6)."""
    u = np.asarray(u)
    return np.linalg.norm(u[..., :3], axis=-1) + np.linalg.norm(u[..., 3:], axis=-1)


def rotation_about(axis: NDArray, angle_rad: float) -> NDArray:
    """Rotation matrix by angle about a unit axis (Rodrigues); models a pointing error."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle_rad) * K + (1 - np.cos(angle_rad)) * K @ K


@dataclass
class TwoImpulseProblem:
    """One deputy's reconfiguration from (chief0, deputy0) at t0 to x_target at tf.

    ``n`` is the HCW rate sqrt(mu / a^3) of the chief's osculating a at t0 (Eyer & Damaren
    2009 Eq. 1). ``propagations`` counts the nonlinear two-spacecraft propagations flown.
    """

    chief0: NDArray
    deputy0: NDArray
    x0_lvlh: NDArray
    x_target: NDArray
    t0_s: float
    tf_s: float
    n: float
    accel_max_mps2: float
    model: GravityModel
    pos_tol_m: float = 2.5
    vel_tol_mps: float = 0.1
    settings: IntegratorSettings = SEARCH_INTEGRATOR
    propagations: int = 0
    _ephemeris: tuple | None = field(default=None, repr=False)

    @classmethod
    def from_spec(
        cls,
        spec: GuidanceSpec,
        chief0: NDArray,
        deputy0: NDArray,
        t0_s: float = 0.0,
        settings: IntegratorSettings = SEARCH_INTEGRATOR,
    ) -> TwoImpulseProblem:
        """The problem of a guidance task from the chief and deputy ECI states at t0."""
        chief0, deputy0 = np.asarray(chief0, float), np.asarray(deputy0, float)
        mu = spec.gravity.mu
        n = elements_from_eci(chief0[:3], chief0[3:], mu).mean_motion(mu)
        tf = t0_s + spec.window_s(chief0)
        return cls(
            chief0=chief0,
            deputy0=deputy0,
            x0_lvlh=relative_state(chief0, deputy0, spec.gravity),
            x_target=spec.target.lvlh_state(n, tf),
            t0_s=t0_s,
            tf_s=tf,
            n=n,
            accel_max_mps2=spec.accel_max_mps2,
            model=spec.gravity,
            pos_tol_m=spec.pos_tol_m,
            vel_tol_mps=spec.vel_tol_mps,
            settings=settings,
        )

    @property
    def duration_s(self) -> float:
        return self.tf_s - self.t0_s

    # --- linear model (Eq. 14) -----------------------------------------------------------

    def hcw_inputs(self, t_imp: Sequence[float]) -> NDArray:
        """[B1 B2] (6, 6): final-state response to unit impulses at absolute times t_imp."""
        return self.hcw_inputs_grid(*([t] for t in t_imp))[0]

    def hcw_inputs_grid(self, *t_imp: Sequence[float]) -> NDArray:
        """[B1 B2 ...] (M, 6, 3K) for K sequences of M absolute impulse times."""
        phis = hcw_stm(self.n, self.tf_s - np.array(t_imp, float))[..., 3:]  # (K, M, 6, 3)
        return np.concatenate(list(phis), axis=-1)

    def free_response(self) -> NDArray:
        """x_T - Phi(tf, t0) x0: what the impulses must add (Eq. 14 right-hand side)."""
        return self.x_target - hcw_stm(self.n, self.duration_s) @ self.x0_lvlh

    def linear_impulses(self, t1_s: float, t2_s: float, target_shift: NDArray | None = None):
        """[dv1; dv2] (6,) LVLH at absolute t1, t2 (Eq. 14); NaN where [B1 B2] is singular.

        ``target_shift`` is added to the target (the corrected method aims the HCW solve at
        a shifted target so that the nonlinear flight hits the true one).
        """
        return self.linear_impulses_grid([t1_s], [t2_s], target_shift)[0]

    def linear_impulses_grid(
        self, t1_s: Sequence[float], t2_s: Sequence[float], target_shift: NDArray | None = None
    ) -> NDArray:
        """Eq. 14 for many (t1, t2) pairs (absolute s) at once: (M, 6), NaN where singular."""
        t1_s, t2_s = np.asarray(t1_s, float), np.asarray(t2_s, float)
        out = np.full((t1_s.size, 6), np.nan)
        rhs = self.free_response()
        if target_shift is not None:
            rhs = rhs + target_shift
        if t1_s.shape != t2_s.shape:
            raise PlanningError(f"{t1_s.size} first and {t2_s.size} second impulse times")
        B = self.hcw_inputs_grid(t1_s.ravel(), t2_s.ravel())
        ok = np.linalg.cond(B) < SINGULAR_CONDITION
        if ok.any():
            rhs_b = np.broadcast_to(rhs, (int(ok.sum()), 6))[..., None]
            out[ok] = np.linalg.solve(B[ok], rhs_b)[..., 0]
        return out

    # --- finite burns -----------------------------------------------------------------

    def dcms(self, times_s: Sequence[float]) -> NDArray:
        """ECI -> LVLH rotations (K, 3, 3) of the chief at absolute times in [t0, tf].

        The chief is propagated once (PLAN_INTEGRATOR) on a 30 s grid and interpolated by
        quintic Hermite in (r, v, a), a from the gravity model: errors ~h^6 n^6 r, direction
        errors < 1e-9 rad (test/formation_guidance/test_stm.py), for 1/30 of the steps of a 1 s
        grid.
        """
        if self._ephemeris is None:
            grid = np.unique(np.r_[np.arange(self.t0_s, self.tf_s, EPHEMERIS_STEP_S), self.tf_s])
            traj = propagate(
                self.chief0, self.t0_s, self.tf_s, self.model, (), PLAN_INTEGRATOR, t_eval=grid
            )
            x = traj.states[:, 0]
            self._ephemeris = (grid, x, gravity_accel(x[:, :3], self.model))
        grid, x, acc = self._ephemeris
        t = np.atleast_1d(np.asarray(times_s, float))
        if np.any(t < self.t0_s - 1e-9) or np.any(t > self.tf_s + 1e-9):
            raise PlanningError(f"burn time outside [{self.t0_s:.2f}, {self.tf_s:.2f}] s")
        k = np.clip(np.searchsorted(grid, t, side="right") - 1, 0, grid.size - 2)
        h = (grid[k + 1] - grid[k])[:, None]
        s = (t[:, None] - grid[k][:, None]) / h
        s2, s3, s4, s5 = s**2, s**3, s**4, s**5
        # Quintic Hermite basis on [0, 1] for (p0, h v0, h^2 a0, p1, h v1, h^2 a1), and d/ds.
        basis = (
            1 - 10 * s3 + 15 * s4 - 6 * s5,
            s - 6 * s3 + 8 * s4 - 3 * s5,
            0.5 * (s2 - 3 * s3 + 3 * s4 - s5),
            10 * s3 - 15 * s4 + 6 * s5,
            -4 * s3 + 7 * s4 - 3 * s5,
            0.5 * (s3 - 2 * s4 + s5),
        )
        d_basis = (
            -30 * s2 + 60 * s3 - 30 * s4,
            1 - 18 * s2 + 32 * s3 - 15 * s4,
            0.5 * (2 * s - 9 * s2 + 12 * s3 - 5 * s4),
            30 * s2 - 60 * s3 + 30 * s4,
            -12 * s2 + 28 * s3 - 15 * s4,
            0.5 * (3 * s2 - 8 * s3 + 5 * s4),
        )
        nodes = (
            x[k, :3], h * x[k, 3:], h * h * acc[k],
            x[k + 1, :3], h * x[k + 1, 3:], h * h * acc[k + 1],
        )  # fmt: skip
        r = sum(b * c for b, c in zip(basis, nodes, strict=True))
        v = sum(b * c for b, c in zip(d_basis, nodes, strict=True)) / h
        return dcm_lvlh_eci(r, v)

    def burns(
        self,
        impulses: Sequence[tuple[float, NDArray]],
        *,
        accel_scale: float = 1.0,
        rot: NDArray | None = None,
    ) -> list[Burn]:
        """Finite burns for LVLH impulses (t_i absolute, dv_i): Eyer & Damaren 2009 Eq. 6.

        T_on = |dv| / U_max along dv, fixed in ECI from the chief's LVLH at the burn start.
        ``accel_scale`` and ``rot`` (an LVLH rotation of the thrust direction) model thruster
        magnitude and pointing errors; T_on stays the commanded |dv| / U_max.
        """
        imps = [(float(t), np.asarray(dv, float)) for t, dv in impulses]
        imps = [(t, dv) for t, dv in imps if np.linalg.norm(dv) > 0.0]
        if not imps:
            return []
        out = []
        for (t, dv), C in zip(imps, self.dcms([t for t, _ in imps]), strict=True):
            mag = float(np.linalg.norm(dv))
            d = dv / mag if rot is None else rot @ (dv / mag)
            accel = accel_scale * self.accel_max_mps2 * (C.T @ d)
            out.append(Burn(1, t, mag / self.accel_max_mps2, accel, dv))
        return out

    def timing_margins(self, t_imp: NDArray, u: NDArray) -> NDArray:
        """[t1 - t0, t2 - (t1 + T_on1), tf - (t2 + T_on2)] (M, 3) s: all >= 0 when valid."""
        t_imp, u = np.atleast_2d(t_imp), np.atleast_2d(u)
        ton1 = np.linalg.norm(u[:, :3], axis=1) / self.accel_max_mps2
        ton2 = np.linalg.norm(u[:, 3:], axis=1) / self.accel_max_mps2
        return np.stack(
            [
                t_imp[:, 0] - self.t0_s,
                t_imp[:, 1] - t_imp[:, 0] - ton1,
                self.tf_s - t_imp[:, 1] - ton2,
            ],
            axis=1,
        )

    # --- nonlinear evaluation ---------------------------------------------------------

    def evaluate(
        self,
        burn_sets: Sequence[Sequence[Burn]],
        settings: IntegratorSettings | None = None,
    ) -> list[Evaluation]:
        """Fly each burn set from (chief0, deputy0) to tf, one ensemble: outcome vs target."""
        return run_steps(self.evaluate_steps(burn_sets, settings))

    def evaluate_steps(
        self,
        burn_sets: Sequence[Sequence[Burn]],
        settings: IntegratorSettings | None = None,
    ) -> Steps[list[Evaluation]]:
        """``evaluate`` as a step of a planner generator (``Flight``; ``run_steps``)."""
        if not burn_sets:
            return []
        sets = [[b.on(1) for b in bs] for bs in burn_sets]  # the deputy is row 1 here
        return (yield Flight(self, sets, settings or self.settings))

    def overshoot(self, cases: Sequence[tuple[Sequence[float], NDArray]], **burn_kw) -> NDArray:
        """[x~, v~] (M, 6) at tf for M cases (t_imp, u = [dv1; dv2]) flown as finite burns."""
        return run_steps(self.overshoot_steps(cases, **burn_kw))

    def overshoot_steps(
        self, cases: Sequence[tuple[Sequence[float], NDArray]], **burn_kw
    ) -> Steps[NDArray]:
        """``overshoot`` as a step of a planner generator (``Flight``; ``run_steps``)."""
        sets = [
            self.burns(list(zip(t, np.reshape(u, (-1, 3)), strict=True)), **burn_kw)
            for t, u in cases
        ]
        evals = yield from self.evaluate_steps(sets)
        return np.array([e.err for e in evals]).reshape(-1, 6)

    def violation(self, err: NDArray) -> NDArray:
        """Largest scaled constraint excess max_i(|x~_i| / tol_x, |v~_i| / tol_v) - 1 per case
        (<= 0: every component within its tolerance, Eyer & Damaren 2009 Section 4)."""
        return tolerance_excess(err, self.pos_tol_m, self.vel_tol_mps)


# --- flights: planners written as generators, flown one at a time or many in lockstep ----

T = TypeVar("T")


@dataclass
class Flight:
    """What a planner written as a generator asks for: ``burn_sets`` flown from its problem's
    (chief0, deputy0) at t0 to tf with ``settings``; it is sent back their Evaluations."""

    problem: TwoImpulseProblem
    burn_sets: list[list[Burn]]
    settings: IntegratorSettings


# A planner generator: yields Flights, is sent their Evaluations, returns its result.
Steps = Generator[Flight, list[Evaluation], T]


def run_steps(steps: Steps[T]) -> T:
    """Drive one planner generator, flying each Flight as it is asked for."""
    try:
        flight = next(steps)
        while True:
            flight = steps.send(fly([flight])[0])
    except StopIteration as stop:
        return stop.value


def run_steps_batched(all_steps: Sequence[Steps[Any]]) -> list[Any]:
    """Drive many planner generators in lockstep: each round the Flights of all of them are
    flown together (``fly``: one ensemble), so a campaign's samples share integrations. Each
    generator sees what ``run_steps`` would show it, to integration round-off.
    Returns their results in order; a generator that raises PlanningError gives the error."""
    out: list[Any] = [None] * len(all_steps)
    waiting: dict[int, Flight] = {}

    def advance(i: int, answer: list[Evaluation] | None) -> None:
        try:
            gen = all_steps[i]
            waiting[i] = next(gen) if answer is None else gen.send(answer)
        except StopIteration as stop:
            out[i] = stop.value
            waiting.pop(i, None)
        except PlanningError as exc:
            out[i] = exc
            waiting.pop(i, None)

    for i in range(len(all_steps)):
        advance(i, None)
    while waiting:
        ids = list(waiting)
        for i, answer in zip(ids, fly([waiting[i] for i in ids]), strict=True):
            advance(i, answer)
    return out


def fly(flights: Sequence[Flight]) -> list[list[Evaluation]]:
    """Fly the burn sets of several flights, those with the same t0, model and settings in one
    ensemble (``fly_relative``), each case to its own problem's tf: Evaluations against each
    problem's target (Eyer & Damaren 2009 Eq. 7); counts ``propagations``."""
    out: list[list[Evaluation] | None] = [None] * len(flights)
    groups: list[list[int]] = []
    for i, f in enumerate(flights):
        for g in groups:
            h = flights[g[0]]
            if (h.settings, h.problem.t0_s, h.problem.model) == (
                f.settings, f.problem.t0_s, f.problem.model
            ):  # fmt: skip
                g.append(i)
                break
        else:
            groups.append([i])
    for g in groups:
        probs = [flights[i].problem for i in g for _ in flights[i].burn_sets]
        sets = [bs for i in g for bs in flights[i].burn_sets]
        if not sets:
            for i in g:
                out[i] = []
            continue
        states0 = np.array([[p.chief0, p.deputy0] for p in probs])
        tf = np.array([p.tf_s for p in probs])
        rel = fly_relative(
            states0, probs[0].t0_s, tf, probs[0].model, sets, flights[g[0]].settings
        )
        evals = []
        for r, p, bs in zip(rel, probs, sets, strict=True):
            e = r - p.x_target
            evals.append(Evaluation(r, e[:3], e[3:], float(sum(b.dv_mps for b in bs))))
        k = 0
        for i in g:
            n = len(flights[i].burn_sets)
            out[i] = evals[k : k + n]
            flights[i].problem.propagations += n
            k += n
    return out  # type: ignore[return-value]


def fly_relative(
    states0: NDArray,
    t0_s: float,
    tf_s: float | NDArray,
    model: GravityModel,
    burn_sets: Sequence[Sequence[Burn]],
    settings: IntegratorSettings | None = None,
) -> NDArray:
    """Deputy LVLH states (M, 6) at tf of M cases (chief, deputy) ``states0`` (M, 2, 6) flown
    from t0 with their burns in one ``propagate_ensemble``: ``tf_s`` one time or one per case
    (the ensemble stops at the earliest; the cases whose tf is later, by the milliseconds a
    navigation error moves the period, finish in one more ensemble per tf)."""
    tf = np.broadcast_to(np.asarray(tf_s, float), (len(burn_sets),))
    t_min = float(tf.min())
    final = propagate_ensemble(states0, t0_s, t_min, model, burn_sets, settings)
    for t_end in np.unique(tf[tf > t_min]):
        k = np.flatnonzero(tf == t_end)
        final[k] = propagate_ensemble(
            final[k], t_min, float(t_end), model, [burn_sets[j] for j in k], settings
        )
    return relative_state(final[:, 0], final[:, 1], model)


def prepare_ephemerides(problems: Sequence[TwoImpulseProblem]) -> None:
    """The chief ephemerides of ``TwoImpulseProblem.dcms`` for many problems of one t0 and
    model at once: their chiefs flown together in one ``propagate`` (PLAN_INTEGRATOR) onto
    every problem's 30 s grid (to the integrator's tolerance the same as one by one)."""
    todo = [p for p in problems if p._ephemeris is None]
    if not todo:
        return
    t0, model = todo[0].t0_s, todo[0].model
    if any(p.t0_s != t0 or p.model != model for p in todo):
        raise PlanningError("prepare_ephemerides: the problems must share t0 and the model")
    grids = [np.unique(np.r_[np.arange(p.t0_s, p.tf_s, EPHEMERIS_STEP_S), p.tf_s]) for p in todo]
    t_all = np.unique(np.concatenate(grids))
    traj = propagate(
        np.array([p.chief0 for p in todo]), t0, float(t_all[-1]), model, (), PLAN_INTEGRATOR,
        t_eval=t_all,
    )  # fmt: skip
    for k, (p, grid) in enumerate(zip(todo, grids, strict=True)):
        x = traj.states[np.searchsorted(t_all, grid), k]
        p._ephemeris = (grid, x, gravity_accel(x[:, :3], model))
