"""Plans: impulses -> finite burns -> nonlinear evaluation, and the plan JSON of DESIGN.md.

Eyer & Damaren 2009 Sections 2-3: an impulse dv (LVLH) at t_i becomes a burn of constant
acceleration U_max along dv, fixed in ECI from the chief's LVLH frame at t_i, lasting
T_on = |dv| / U_max (Eq. 6); the burns are evaluated with the project's propagator.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from formation_guidance.errors import PlanningError
from formation_guidance.frames import dcm_lvlh_eci, lvlh_from_eci
from formation_guidance.gravity import GravityModel, gravity_accel
from formation_guidance.hcw import solve_two_impulse
from formation_guidance.scenario import Scenario
from formation_sim.propagator import Burn, IntegratorSettings, propagate

PLAN_INTEGRATOR = IntegratorSettings()  # the default: Chebyshev-Picard, ~1e-7 m per orbit


@dataclass(frozen=True)
class PlannedBurn:
    """One burn of a plan: constant ECI acceleration over [t_start, t_start + duration]."""

    t_start_s: float
    duration_s: float
    accel_eci_mps2: NDArray
    dv_lvlh_mps: NDArray

    @property
    def dv_mps(self) -> float:
        return float(np.linalg.norm(self.accel_eci_mps2)) * self.duration_s


@dataclass(frozen=True)
class Evaluation:
    """Nonlinear outcome of a plan at t_final: relative state, errors vs target, dv."""

    rel_final: NDArray  # (6,) LVLH [r_m, v_mps]
    pos_err_m: NDArray
    vel_err_mps: NDArray
    dv_total_mps: float
    rhs_evals: int = 0

    @property
    def Ex_m(self) -> float:
        """Position overshoot error, Eyer & Damaren 2009 Eq. 7."""
        return float(np.linalg.norm(self.pos_err_m))

    def meets(self, pos_tol_m: float, vel_tol_mps: float) -> bool:
        """Every LVLH component within its tolerance (Eyer & Damaren 2009 Section 4)."""
        return bool(
            np.all(np.abs(self.pos_err_m) <= pos_tol_m)
            and np.all(np.abs(self.vel_err_mps) <= vel_tol_mps)
        )


@dataclass
class Plan:
    """A deputy's plan (DESIGN.md plan JSON)."""

    scenario: str
    method: str
    deputy: str
    t0_s: float
    t_final_s: float
    chief0: NDArray
    deputy0: NDArray
    burns: list[PlannedBurn]
    target_lvlh_final: NDArray
    predicted: Evaluation
    model: GravityModel
    integrator: IntegratorSettings = PLAN_INTEGRATOR
    extra: dict[str, Any] = field(default_factory=dict)

    def propagator_burns(self, index: int = 1) -> list[Burn]:
        return [
            Burn(index, b.t_start_s, b.duration_s, tuple(b.accel_eci_mps2)) for b in self.burns
        ]

    def to_dict(self) -> dict[str, Any]:
        p = self.predicted
        return {
            "scenario": self.scenario,
            "method": self.method,
            "deputy": self.deputy,
            "t0_s": self.t0_s,
            "t_final_s": self.t_final_s,
            "chief0": _state_dict(self.chief0),
            "deputy0": _state_dict(self.deputy0),
            "burns": [
                {
                    "t_start_s": b.t_start_s,
                    "duration_s": b.duration_s,
                    "accel_eci_mps2": list(map(float, b.accel_eci_mps2)),
                    "dv_lvlh_mps": list(map(float, b.dv_lvlh_mps)),
                }
                for b in self.burns
            ],
            "target_lvlh_final": {
                "r_m": list(map(float, self.target_lvlh_final[:3])),
                "v_mps": list(map(float, self.target_lvlh_final[3:])),
            },
            "predicted": {
                "dv_total_mps": p.dv_total_mps,
                "pos_err_m": list(map(float, p.pos_err_m)),
                "vel_err_mps": list(map(float, p.vel_err_mps)),
                "Ex_m": p.Ex_m,
            },
            "model": {
                "mu": self.model.mu,
                "re_m": self.model.re_m,
                "zonals": {f"J{n}": j for n, j in sorted(self.model.zonals.items())},
                "integrator": self.integrator.describe(),
            },
            **({"extra": self.extra} if self.extra else {}),
        }

    def write(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")


def _state_dict(x: NDArray) -> dict[str, list[float]]:
    return {"r_eci_m": list(map(float, x[:3])), "v_eci_mps": list(map(float, x[3:]))}


def plan_from_dict(d: dict[str, Any]) -> Plan:
    """Read a plan JSON mapping back (the inverse of Plan.to_dict)."""

    def state(s: dict) -> NDArray:
        return np.concatenate([s["r_eci_m"], s["v_eci_mps"]]).astype(float)

    zonals = {int(k.lstrip("J")): float(v) for k, v in d["model"]["zonals"].items()}
    model = GravityModel(mu=d["model"]["mu"], re_m=d["model"]["re_m"], zonals=zonals)
    tgt = np.concatenate([d["target_lvlh_final"]["r_m"], d["target_lvlh_final"]["v_mps"]])
    pr = d["predicted"]
    return Plan(
        scenario=d["scenario"],
        method=d["method"],
        deputy=d["deputy"],
        t0_s=float(d["t0_s"]),
        t_final_s=float(d["t_final_s"]),
        chief0=state(d["chief0"]),
        deputy0=state(d["deputy0"]),
        burns=[
            PlannedBurn(
                float(b["t_start_s"]),
                float(b["duration_s"]),
                np.array(b["accel_eci_mps2"], dtype=float),
                np.array(b["dv_lvlh_mps"], dtype=float),
            )
            for b in d["burns"]
        ],
        target_lvlh_final=tgt.astype(float),
        predicted=Evaluation(
            np.full(6, np.nan),
            np.array(pr["pos_err_m"]),
            np.array(pr["vel_err_mps"]),
            float(pr["dv_total_mps"]),
        ),
        model=model,
        extra=d.get("extra", {}),
    )


def relative_state(chief: NDArray, deputy: NDArray, model: GravityModel) -> NDArray:
    """Deputy LVLH state [r_m, v_mps] (6,) from ECI states, Sengupta 2003 Eqs 3.3-3.4."""
    a_c = gravity_accel(chief[:3], model)
    rho, rho_dot = lvlh_from_eci(chief[:3], chief[3:], deputy[:3], deputy[3:], a_c)
    return np.concatenate([rho, rho_dot])


def impulses_to_burns(
    chief0: NDArray,
    t0_s: float,
    impulses: list[tuple[float, NDArray]],
    accel_max_mps2: float,
    model: GravityModel,
    settings: IntegratorSettings = PLAN_INTEGRATOR,
) -> list[PlannedBurn]:
    """Finite burns for LVLH impulses (t_i, dv_i): T_on = |dv| / U_max (Eyer & Damaren Eq. 6).

    The thrust direction is fixed in ECI from the chief's LVLH frame at the burn start.
    """
    times = np.array(sorted({t for t, _ in impulses}))
    chief_at = propagate(chief0, t0_s, float(times[-1]), model, (), settings, t_eval=times)
    lookup = {float(t): s[0] for t, s in zip(chief_at.t_s, chief_at.states, strict=True)}
    burns = []
    for t_i, dv in impulses:
        dv = np.asarray(dv, dtype=float)
        mag = float(np.linalg.norm(dv))
        if mag == 0.0:
            continue
        c = lookup[float(t_i)]
        C = dcm_lvlh_eci(c[:3], c[3:])
        accel = accel_max_mps2 * (C.T @ (dv / mag))
        burns.append(PlannedBurn(float(t_i), mag / accel_max_mps2, accel, dv))
    return burns


def evaluate_burns(
    chief0: NDArray,
    deputy0: NDArray,
    t0_s: float,
    tf_s: float,
    burns: list[PlannedBurn],
    target_lvlh: NDArray,
    model: GravityModel,
    settings: IntegratorSettings = PLAN_INTEGRATOR,
) -> Evaluation:
    """Fly the burns in the nonlinear model and compare the final LVLH state with the target."""
    prop_burns = [Burn(1, b.t_start_s, b.duration_s, tuple(b.accel_eci_mps2)) for b in burns]
    traj = propagate(np.array([chief0, deputy0]), t0_s, tf_s, model, prop_burns, settings)
    rel = relative_state(traj.final[0], traj.final[1], model)
    err = rel - target_lvlh
    dv = float(sum(b.dv_mps for b in burns))
    return Evaluation(rel, err[:3], err[3:], dv, traj.rhs_evals)


def plan_two_impulse(
    scenario: Scenario,
    deputy: str,
    t1_s: float,
    t2_s: float,
    *,
    states0: NDArray | None = None,
    t0_s: float = 0.0,
    method: str = "stm",
    settings: IntegratorSettings = PLAN_INTEGRATOR,
) -> Plan:
    """HCW two-impulse plan for given impulse times (relative to t0), flown as finite burns.

    Eyer & Damaren 2009 Eq. 14 with the HCW rate n = sqrt(mu / a^3) of the chief at t0.
    ``states0`` is the (1 + N, 6) ECI stack at t0 (default: the scenario's initial states).
    """
    spec = scenario.deputy(deputy)
    if spec.target is None:
        raise PlanningError(f"deputy '{deputy}' has no target")
    states0 = scenario.initial_states() if states0 is None else np.asarray(states0, dtype=float)
    idx = scenario.deputy_index(deputy)
    chief0, deputy0 = states0[0], states0[idx]
    from formation_guidance.elements import elements_from_eci

    n = elements_from_eci(chief0[:3], chief0[3:], scenario.gravity.mu).mean_motion(
        scenario.gravity.mu
    )
    duration = scenario.t_final_s
    tf = t0_s + duration
    if not 0.0 <= t1_s < t2_s <= duration:
        raise PlanningError(f"need 0 <= t1 < t2 <= {duration:.2f}s, got t1={t1_s}, t2={t2_s}")
    x0 = relative_state(chief0, deputy0, scenario.gravity)
    x_target = spec.target.lvlh_state(n, tf)
    dv1, dv2 = solve_two_impulse(n, x0, x_target, t0_s, t0_s + t1_s, t0_s + t2_s, tf)
    burns = impulses_to_burns(
        chief0,
        t0_s,
        [(t0_s + t1_s, dv1), (t0_s + t2_s, dv2)],
        spec.thruster.accel_max_mps2,
        scenario.gravity,
        settings,
    )
    if burns and burns[-1].t_start_s + burns[-1].duration_s > tf + 1e-9:
        raise PlanningError(
            f"the second burn ends at {burns[-1].t_start_s + burns[-1].duration_s - t0_s:.2f}s, "
            f"after the manoeuvre end {duration:.2f}s"
        )
    if len(burns) == 2 and burns[0].t_start_s + burns[0].duration_s > burns[1].t_start_s:
        raise PlanningError("the two burns overlap")
    ev = evaluate_burns(chief0, deputy0, t0_s, tf, burns, x_target, scenario.gravity, settings)
    return Plan(
        scenario=scenario.name,
        method=method,
        deputy=deputy,
        t0_s=t0_s,
        t_final_s=tf,
        chief0=chief0,
        deputy0=deputy0,
        burns=burns,
        target_lvlh_final=x_target,
        predicted=ev,
        model=scenario.gravity,
        integrator=settings,
        extra={"t1_s": t1_s, "t2_s": t2_s, "hcw_rate_radps": n},
    )


def correct_two_impulse(
    plan: Plan,
    scenario: Scenario,
    *,
    tol_m: float = 1e-3,
    max_iter: int = 8,
    settings: IntegratorSettings = PLAN_INTEGRATOR,
) -> Plan:
    """Chord correction of the six impulse components against the nonlinear finite-burn model.

    Beyond Eyer & Damaren 2009: u <- u - [B1 B2]^-1 (x(tf; u) - x_T), reusing the HCW
    [B1 B2] of Eq. 14 as a fixed Jacobian, until Ex < tol_m (or max_iter propagations).
    """
    from formation_guidance.hcw import hcw_stm

    spec = scenario.deputy(plan.deputy)
    n = float(plan.extra["hcw_rate_radps"])
    t_imp = [b.t_start_s for b in plan.burns]
    if len(t_imp) != 2:
        raise PlanningError("the chord correction needs a plan of exactly two burns")
    tf = plan.t_final_s
    B = np.hstack([hcw_stm(n, tf - t)[:, 3:] for t in t_imp])
    u = np.concatenate([b.dv_lvlh_mps for b in plan.burns])
    ev = plan.predicted
    history = [ev.Ex_m]
    burns = plan.burns
    for _ in range(max_iter):
        if ev.Ex_m < tol_m:
            break
        err = np.concatenate([ev.pos_err_m, ev.vel_err_mps])
        u = u - np.linalg.solve(B, err)
        burns = impulses_to_burns(
            plan.chief0,
            plan.t0_s,
            [(t_imp[0], u[:3]), (t_imp[1], u[3:])],
            spec.thruster.accel_max_mps2,
            plan.model,
            settings,
        )
        ev = evaluate_burns(
            plan.chief0,
            plan.deputy0,
            plan.t0_s,
            tf,
            burns,
            plan.target_lvlh_final,
            plan.model,
            settings,
        )
        history.append(ev.Ex_m)
    if burns[-1].t_start_s + burns[-1].duration_s > tf + 1e-9:
        raise PlanningError("the corrected second burn ends after the manoeuvre end")
    extra = dict(
        plan.extra, correction={"Ex_history_m": history, "propagations": len(history) - 1}
    )
    return Plan(
        scenario=plan.scenario,
        method=plan.method + "_corrected"
        if not plan.method.endswith("_corrected")
        else plan.method,
        deputy=plan.deputy,
        t0_s=plan.t0_s,
        t_final_s=tf,
        chief0=plan.chief0,
        deputy0=plan.deputy0,
        burns=burns,
        target_lvlh_final=plan.target_lvlh_final,
        predicted=ev,
        model=plan.model,
        integrator=settings,
        extra=extra,
    )


DEFAULT_IMPULSE_FRACTIONS = (0.001, 0.8)  # (t1, t2) as fractions of the manoeuvre time


def plan_maneuver(
    scenario: Scenario,
    deputy: str,
    *,
    states0: NDArray | None = None,
    t0_s: float = 0.0,
    method: str | None = None,
) -> Plan:
    """Plan one deputy's manoeuvre with the scenario's method (or ``method``).

    ``stm``: Eyer & Damaren 2009 Eq. 14 at the scenario's impulse times (maneuver keys
    ``t1_s``, ``t2_s``, relative to t0); ``stm_corrected``: the same, then the chord
    correction of the impulses against the nonlinear model.
    """
    method = method or scenario.maneuver.method
    opts = scenario.maneuver.options
    T = scenario.t_final_s
    t1 = float(opts.get("t1_s", DEFAULT_IMPULSE_FRACTIONS[0] * T))
    t2 = float(opts.get("t2_s", DEFAULT_IMPULSE_FRACTIONS[1] * T))
    if method == "stm":
        return plan_two_impulse(scenario, deputy, t1, t2, states0=states0, t0_s=t0_s)
    if method == "stm_corrected":
        plan = plan_two_impulse(scenario, deputy, t1, t2, states0=states0, t0_s=t0_s)
        return correct_two_impulse(plan, scenario)
    raise PlanningError(f"method '{method}' has no planner (known: stm, stm_corrected)")
