"""Collocation (Lim & Bang 2008) for a scenario: the problem, the plans, the executive.

A scenario with ``formation_target`` and method ``collocation`` is one NLP over all its
deputies (``collocation.solve``); the chief is the reference orbit (the paper's LVLH origin):
collision avoidance is between deputies, and a deputy may start at the origin (Case I).
Each deputy's plan flies its linearly interpolated control (Eq. 6, LVLH, u(t) = omega^2
u(tau)) as piecewise-constant burns of ``BURN_STEP_S`` (the segment mean of a linear control
is its midpoint value), each fixed in ECI from the chief's LVLH frame at the segment middle:
the propagator's one burn type. The plan's ``extra.collocation`` keeps the node times and
LVLH controls, from which ``CollocationExecutive`` answers the command for any sim time
(``CollocationGuidanceExecutive``: the same behind the state gate, for the guidance node).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation_guidance.collocation import (
    CollocationProblem,
    CollocationSolution,
    solve,
    with_weights,
)
from formation_guidance.continuous_guidance import ControlStep
from formation_guidance.errors import PlanningError
from formation_guidance.frames import dcm_lvlh_eci, relative_state
from formation_guidance.guidance_status import GuidanceStatus
from formation_guidance.planning import PLAN_INTEGRATOR, Evaluation, Plan
from formation_guidance.propagator import Burn, propagate
from formation_guidance.scenario import SECTIONS, Scenario
from formation_guidance.state_gate import StateGate, same_time

MAX_VIOLATION = 1e-6  # largest constraint residual accepted, in radii (scaled)
BURN_STEP_S = 20.0  # piecewise-constant segments approximating the continuous control
METHOD = "collocation"


def _option(scenario: Scenario, name: str):
    default = SECTIONS["maneuver"].key(name).default
    return scenario.maneuver.options.get(name, default)


def scaled_state(rel_lvlh: NDArray, omega: float) -> NDArray:
    """LVLH [r_m, v_mps] -> the scaled state [r_m, v / omega] of Lim & Bang Eq. 2."""
    x = np.array(rel_lvlh, dtype=float)
    x[..., 3:] /= omega
    return x


def si_state(x_scaled: NDArray, omega: float) -> NDArray:
    x = np.array(x_scaled, dtype=float)
    x[..., 3:] *= omega
    return x


def problem_from_scenario(
    scenario: Scenario,
    states_eci: NDArray | None = None,
    t0_s: float = 0.0,
    n_intervals: int | None = None,
) -> CollocationProblem:
    """The NLP of a scenario from ECI states (1 + S, 6) at ``t0_s`` (default: the initial
    states at 0) to the end of its window; omega is the chief's mean motion at t = 0."""
    ft = scenario.formation_target
    if ft is None:
        raise PlanningError(f"method {METHOD}: the scenario has no formation_target")
    omega = scenario.mean_motion
    states = scenario.initial_states() if states_eci is None else np.asarray(states_eci)
    x0 = np.array([scaled_state(relative_state(states[0], s, scenario.gravity), omega)
                   for s in states[1:]])  # fmt: skip
    accel = min(d.thruster.accel_max_mps2 for d in scenario.deputies)
    nodes = int(_option(scenario, "collocation_nodes"))
    return CollocationProblem(
        x0=x0,
        omega=omega,
        n_intervals=n_intervals or nodes - 1,
        tau_f=omega * (scenario.t_final_s - t0_s),
        radius_m=ft.radius_m,
        keep_out_m=float(_option(scenario, "keep_out_m")),
        u_max=accel / omega**2,
        mu_weight=float(_option(scenario, "fuel_weight")),
        lambdas=tuple(d.fuel_ratio for d in scenario.deputies),
        sign=ft.sign,
        final=ft.constraints,
    )


def solve_scenario(prob: CollocationProblem) -> CollocationSolution:
    """mu = 0 first; with mu > 0 that solution is the warm start (Lim & Bang Tables 2-4)."""
    base = solve(with_weights(prob, 0.0))
    if prob.mu_weight <= 0:
        return base
    return solve(prob, warm=base)


def chief_track(scenario: Scenario, chief0: NDArray, t0_s: float, times_s: NDArray) -> NDArray:
    """The chief's ECI states at ``times_s`` (the propagator, the scenario's model)."""
    t1 = float(times_s[-1])
    traj = propagate(chief0, t0_s, t1, scenario.gravity, (), PLAN_INTEGRATOR, t_eval=times_s)
    return traj.states[:, 0]


def burns_for(
    sol: CollocationSolution,
    p: int,
    index: int,
    t0_s: float,
    chief_mid: NDArray,
    edges_s: NDArray,
) -> list[Burn]:
    """Satellite p's control as burns on row ``index``: one per [edges_s[k], edges_s[k+1]]
    at the control of the segment middle, rotated to ECI by the chief's frame there."""
    omega = sol.prob.omega
    out = []
    for k in range(len(edges_s) - 1):
        t_mid = 0.5 * (edges_s[k] + edges_s[k + 1])
        u = sol.control_at(omega * (t_mid - t0_s))[p] * omega**2  # m/s^2, LVLH
        if not np.any(u):
            continue
        C = dcm_lvlh_eci(chief_mid[k, :3], chief_mid[k, 3:])
        dt = edges_s[k + 1] - edges_s[k]
        out.append(Burn(index, edges_s[k], dt, C.T @ u, u * dt))
    return out


def plan_collocation(
    scenario: Scenario,
    states_eci: NDArray | None = None,
    t0_s: float = 0.0,
    n_intervals: int | None = None,
) -> tuple[list[Plan], CollocationSolution]:
    """One plan per deputy from one collocation solve (from ``states_eci`` at ``t0_s``, by
    default the initial states), the burns flown together in the scenario's model to
    predict each deputy's final errors against the planned final state."""
    prob = problem_from_scenario(scenario, states_eci, t0_s, n_intervals)
    sol = solve_scenario(prob)
    if not sol.success or sol.max_violation > MAX_VIOLATION:
        worst = max(sol.residuals, key=sol.residuals.get)
        raise PlanningError(
            f"collocation found no feasible plan ({sol.message}; worst residual {worst} = "
            f"{sol.residuals[worst]:.3g} of the radius)"
        )
    states = scenario.initial_states() if states_eci is None else np.asarray(states_eci)
    t1 = scenario.t_final_s
    n_seg = max(1, math.ceil((t1 - t0_s) / BURN_STEP_S))
    edges = np.linspace(t0_s, t1, n_seg + 1)
    chief_mid = chief_track(scenario, states[0], t0_s, 0.5 * (edges[:-1] + edges[1:]))
    omega = prob.omega
    t_nodes = t0_s + prob.tau / omega
    per_deputy = [burns_for(sol, p, 1 + p, t0_s, chief_mid, edges) for p in range(prob.n_sat)]
    flown = propagate(
        states, t0_s, t1, scenario.gravity, [b for bs in per_deputy for b in bs], PLAN_INTEGRATOR
    ).final
    plans = []
    summary = solution_summary(sol)
    for p, d in enumerate(scenario.deputies):
        target = si_state(sol.X[p, -1], omega)
        rel = relative_state(flown[0], flown[1 + p], scenario.gravity)
        err = rel - target
        ev = Evaluation(rel, err[:3], err[3:], float(sum(b.dv_mps for b in per_deputy[p])))
        extra = {
            "collocation": {
                "t_nodes_s": t_nodes.tolist(),
                "u_lvlh_mps2": (sol.U[p] * omega**2).tolist(),
                "x_lvlh_nodes": [si_state(x, omega).tolist() for x in sol.X[p]],
                "fuel_m2ps3": float(sol.fuel_si[p]),
                "fuel_scaled": float(sol.fuel_scaled[p]),
                "burn_step_s": BURN_STEP_S,
                **({"solve": summary} if p == 0 else {}),
            }
        }
        plans.append(
            Plan(
                scenario=scenario.name,
                method=METHOD,
                deputy=d.name,
                t0_s=t0_s,
                t_final_s=t1,
                chief0=states[0],
                deputy0=states[1 + p],
                burns=[b.on(1) for b in per_deputy[p]],
                target_lvlh_final=target,
                predicted=ev,
                model=scenario.gravity,
                integrator=PLAN_INTEGRATOR,
                extra=extra,
            )
        )
    return plans, sol


def solution_summary(sol: CollocationSolution) -> dict:
    """What a plan JSON records of the solve (plan_json.md, ``extra.collocation.solve``)."""
    return {
        "success": sol.success,
        "message": sol.message,
        "iterations": sol.iterations,
        "wall_s": sol.wall_s,
        "nodes": sol.prob.n_intervals + 1,
        "fuel_total_m2ps3": float(sol.fuel_si.sum()),
        "residuals_scaled": sol.residuals,
        "min_node_separation_m": sol.min_node_separation_m,
        "min_interpolated_separation_m": sol.min_interp_separation_m,
        "keep_out_m": sol.prob.keep_out_m,
    }


@dataclass(frozen=True)
class CollocationExecutive:
    """Flies collocation plans: the LVLH control of each deputy at sim time t, linear between
    the plan's nodes (Lim & Bang Eq. 6), zero outside the window; ``command`` rotates it to
    ECI with the chief's current frame (the guidance node's acceleration command)."""

    t_nodes_s: dict[str, NDArray]
    u_lvlh_mps2: dict[str, NDArray]

    @classmethod
    def from_plans(cls, plans: list[Plan]) -> CollocationExecutive:
        t, u = {}, {}
        for p in plans:
            c = p.extra["collocation"]
            t[p.deputy] = np.asarray(c["t_nodes_s"], dtype=float)
            u[p.deputy] = np.asarray(c["u_lvlh_mps2"], dtype=float)
        return cls(t, u)

    def control_lvlh(self, deputy: str, t_s: float) -> NDArray:
        t, u = self.t_nodes_s[deputy], self.u_lvlh_mps2[deputy]
        if not t[0] <= t_s <= t[-1]:
            return np.zeros(3)
        return np.array([np.interp(t_s, t, u[:, k]) for k in range(3)])

    def command(self, deputy: str, t_s: float, chief_eci: NDArray) -> NDArray:
        """ECI acceleration (m/s^2) for ``deputy`` at ``t_s``, chief state ``chief_eci``."""
        C = dcm_lvlh_eci(chief_eci[:3], chief_eci[3:])
        return C.T @ self.control_lvlh(deputy, t_s)


@dataclass(frozen=True)
class ExecutiveTiming:
    """What the node's timing reads of an executive's config (as ContinuousConfig's)."""

    control_period_s: float
    stale_after_s: float


class CollocationGuidanceExecutive:
    """One deputy's share of a collocation plan, for the guidance node (the continuous
    executive's interface: ``on_state``, ``synchronized``, ``step`` -> ControlStep): the
    plan's interpolated LVLH control at the states' sim time, rotated to ECI by the chief's
    frame from the latest synchronized states (``state_gate``); zero thrust, and a status
    saying why, when the states cannot be used."""

    def __init__(
        self,
        plans: list[Plan],
        deputy: str,
        chief: str = "chief",
        stale_after_s: float = 60.0,
        control_period_s: float = 10.0,
    ) -> None:
        self.plans = CollocationExecutive.from_plans(plans)
        if deputy not in self.plans.t_nodes_s:
            raise PlanningError(f"deputy '{deputy}' has no collocation plan")
        self.deputy = deputy
        self.gate = StateGate((chief, deputy), stale_after_s)
        self.config = ExecutiveTiming(control_period_s, stale_after_s)

    def on_state(self, name: str, t_s: float, x: NDArray) -> None:
        self.gate.on_state(name, t_s, x)

    def synchronized(self, t_s: float) -> bool:
        sync = self.gate.synchronized()
        return sync is not None and same_time(sync[0], t_s)

    def step(self, now_s: float) -> ControlStep:
        problem = self.gate.problem(now_s)
        sync = self.gate.synchronized() if problem is None else None
        if sync is None:
            why = problem or "chief and deputy states differ in time"
            level = "warn" if problem is None or self.gate.missing() else "error"
            status = GuidanceStatus(level, f"holding zero thrust: {why}", {}, "holding", True)
            return ControlStep(now_s, np.zeros(3), status)
        t, (xc, _) = sync
        u = self.plans.command(self.deputy, t, xc)
        t_nodes = self.plans.t_nodes_s[self.deputy]
        stage = "waiting" if t < t_nodes[0] else "flying" if t <= t_nodes[-1] else "done"
        values = {"u_mps2": float(np.linalg.norm(u)), "t_to_end_s": float(t_nodes[-1] - t)}
        return ControlStep(t, u, GuidanceStatus("ok", f"{METHOD}: {stage}", values, stage))


def formation_errors(prob: CollocationProblem, rel_lvlh: NDArray) -> dict[str, float]:
    """How far LVLH states (S, 6, SI) are from the final PCO polygon, in metres: the largest
    |radius - rho| in the horizontal plane (Eq. 16), the largest periodicity residual of
    Eqs 20-21 (velocities / omega), and the largest error of a side from the regular polygon's."""
    x = scaled_state(rel_lvlh, prob.omega)
    sg, rho, S = prob.sign, prob.radius_m, prob.n_sat
    radius = np.hypot(x[:, 1], x[:, 2])
    per = np.concatenate(
        [x[:, 4] + sg * x[:, 2], x[:, 5] - sg * x[:, 1], 2 * x[:, 3] - sg * x[:, 5],
         2 * x[:, 0] + x[:, 4]]
    )  # fmt: skip
    pts = x[np.argsort(np.arctan2(x[:, 2], x[:, 1])), 1:3]
    sides = np.linalg.norm(pts - np.roll(pts, -1, axis=0), axis=1)
    side = rho * math.sqrt(2 - 2 * math.cos(2 * math.pi / S))
    return {
        "radius_err_m": float(np.abs(radius - rho).max()),
        "periodicity_err_m": float(np.abs(per).max()),
        "side_err_m": float(np.abs(sides - side).max()),
    }
