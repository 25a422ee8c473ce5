"""Plans: impulses -> finite burns -> nonlinear evaluation, and the plan JSON of DESIGN.md.

Eyer & Damaren 2009 Sections 2-3: an impulse dv (LVLH) at t_i becomes a burn of constant
acceleration U_max along dv, fixed in ECI from the chief's LVLH frame at t_i, lasting
T_on = |dv| / U_max (Eq. 6); the burns are evaluated with the project's propagator.
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from formation_guidance import methods
from formation_guidance.errors import PlanningError
from formation_guidance.frames import relative_state
from formation_guidance.gravity import GravityModel
from formation_guidance.problem import GuidanceSpec
from formation_guidance.propagator import Burn, IntegratorSettings
from formation_guidance.two_impulse import (
    PLAN_INTEGRATOR,
    SEARCH_INTEGRATOR,
    Evaluation,
    Steps,
    TwoImpulseProblem,
    prepare_ephemerides,
    run_steps,
    run_steps_batched,
)

__all__ = [
    "PLANNERS",
    "PLAN_INTEGRATOR",
    "Evaluation",
    "Plan",
    "correct_two_impulse",
    "plan_from_dict",
    "plan_maneuver",
    "plan_maneuvers",
    "plan_two_impulse",
]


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
    burns: list[Burn]
    target_lvlh_final: NDArray
    predicted: Evaluation
    model: GravityModel
    integrator: IntegratorSettings = PLAN_INTEGRATOR
    extra: dict[str, Any] = field(default_factory=dict)

    def burns_on(self, index: int) -> list[Burn]:
        """The plan's burns on row ``index`` of another state stack (a scenario's)."""
        return [b.on(index) for b in self.burns]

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
            Burn(
                1,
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


def _problem_from_plan(plan: Plan, spec: GuidanceSpec, settings: IntegratorSettings):
    return TwoImpulseProblem(
        chief0=plan.chief0,
        deputy0=plan.deputy0,
        x0_lvlh=relative_state(plan.chief0, plan.deputy0, plan.model),
        x_target=plan.target_lvlh_final,
        t0_s=plan.t0_s,
        tf_s=plan.t_final_s,
        n=float(plan.extra["hcw_rate_radps"]),
        accel_max_mps2=spec.accel_max_mps2,
        model=plan.model,
        pos_tol_m=spec.pos_tol_m,
        vel_tol_mps=spec.vel_tol_mps,
        settings=settings,
    )


def plan_from_impulses(
    problem: TwoImpulseProblem,
    spec: GuidanceSpec,
    method: str,
    impulses: list[tuple[float, NDArray]],
    extra: dict[str, Any],
    *,
    check_timing: bool = True,
) -> Plan:
    """A plan flying LVLH impulses (absolute t, dv) as finite burns, predicted with
    PLAN_INTEGRATOR (Eyer & Damaren 2009 Eq. 6 burns, Eq. 7 overshoot)."""
    return plan_from_burns(
        problem, spec, method, problem.burns(impulses), extra, check_timing=check_timing
    )


def plan_from_burns(
    problem: TwoImpulseProblem,
    spec: GuidanceSpec,
    method: str,
    burns: list[Burn],
    *args: Any,
    **kw: Any,
) -> Plan:
    """A plan flying ``burns`` (``plan_from_burns_steps``, same arguments), its prediction
    flown at once."""
    return run_steps(plan_from_burns_steps(problem, spec, method, burns, *args, **kw))


def plan_from_burns_steps(
    problem: TwoImpulseProblem,
    spec: GuidanceSpec,
    method: str,
    burns: list[Burn],
    extra: dict[str, Any],
    *,
    check_timing: bool = True,
) -> Steps[Plan]:
    """A plan flying ``burns`` (extra: the plan's ``extra``), predicted with PLAN_INTEGRATOR;
    with ``check_timing`` a PlanningError when a burn ends after the window or two overlap.
    A generator of flights (``two_impulse.Flight``)."""
    tf = problem.tf_s
    if check_timing:
        if burns and burns[-1].t_end_s > tf + 1e-9:
            raise PlanningError(
                f"the last burn ends at {burns[-1].t_end_s - problem.t0_s:.2f}s, after the "
                f"manoeuvre end {problem.duration_s:.2f}s"
            )
        for b0, b1 in itertools.pairwise(burns):
            if b0.t_end_s > b1.t_start_s + 1e-9:
                raise PlanningError("two burns overlap")
    ev = (yield from problem.evaluate_steps([burns], PLAN_INTEGRATOR))[0]
    return Plan(
        scenario=spec.name,
        method=method,
        deputy=spec.deputy,
        t0_s=problem.t0_s,
        t_final_s=tf,
        chief0=problem.chief0,
        deputy0=problem.deputy0,
        burns=burns,
        target_lvlh_final=problem.x_target,
        predicted=ev,
        model=problem.model,
        integrator=PLAN_INTEGRATOR,
        extra={**extra, "hcw_rate_radps": problem.n},
    )


def plan_two_impulse(
    spec: GuidanceSpec,
    chief0: NDArray,
    deputy0: NDArray,
    t1_s: float,
    t2_s: float,
    *,
    t0_s: float = 0.0,
    method: str = "stm",
    extra: dict[str, Any] | None = None,
) -> Plan:
    """HCW two-impulse plan for given impulse times (relative to t0), flown as finite burns.

    Eyer & Damaren 2009 Eq. 14 with the HCW rate n = sqrt(mu / a^3) of the chief at t0, from
    the chief and deputy ECI states ``chief0``, ``deputy0`` at t0.
    """
    problem = TwoImpulseProblem.from_spec(spec, chief0, deputy0, t0_s)
    duration = problem.duration_s
    if not 0.0 <= t1_s < t2_s <= duration:
        raise PlanningError(f"need 0 <= t1 < t2 <= {duration:.2f}s, got t1={t1_s}, t2={t2_s}")
    from formation_guidance.hcw import solve_two_impulse

    dv1, dv2 = solve_two_impulse(
        problem.n, problem.x0_lvlh, problem.x_target, t0_s, t0_s + t1_s, t0_s + t2_s,
        problem.tf_s,
    )  # fmt: skip
    return plan_from_impulses(
        problem,
        spec,
        method,
        [(t0_s + t1_s, dv1), (t0_s + t2_s, dv2)],
        {"t1_s": t1_s, "t2_s": t2_s, **(extra or {})},
    )


def correct_two_impulse(
    plan: Plan,
    spec: GuidanceSpec,
    *,
    tol_m: float = 1e-3,
    max_iter: int = 8,
    settings: IntegratorSettings = PLAN_INTEGRATOR,
) -> Plan:
    """Chord correction of the six impulse components against the nonlinear finite-burn model
    at the plan's burn times (beyond Eyer & Damaren 2009; ``stm_corrected.correct_impulses``),
    until Ex < tol_m or max_iter iterations."""
    from formation_guidance.stm_corrected import correct_impulses

    if len(plan.burns) != 2:
        raise PlanningError("the chord correction needs a plan of exactly two burns")
    problem = _problem_from_plan(plan, spec, settings)
    t_imp = (plan.burns[0].t_start_s, plan.burns[1].t_start_s)
    u0 = np.concatenate([b.dv_lvlh_mps for b in plan.burns])
    corr = correct_impulses(
        problem, t_imp, u0=u0, tol_m=tol_m, vel_tol_mps=np.inf, max_iter=max_iter
    )
    extra = dict(
        plan.extra,
        correction={"Ex_history_m": corr.Ex_history_m, "propagations": corr.propagations},
    )
    method = plan.method if plan.method.endswith("_corrected") else plan.method + "_corrected"
    impulses = [(t_imp[0], corr.u[:3]), (t_imp[1], corr.u[3:])]
    return plan_from_impulses(problem, spec, method, impulses, extra)


def _fixed_times(spec: GuidanceSpec) -> tuple[float, float] | None:
    opts = spec.options
    if ("t1_s" in opts) != ("t2_s" in opts):
        raise PlanningError("maneuver.t1_s and maneuver.t2_s: give both or neither")
    if "t1_s" not in opts:
        return None
    for key in ("t1_s", "t2_s"):
        v = opts[key]
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise PlanningError(f"maneuver.{key}: must be a number of seconds, got {v!r}")
    return float(opts["t1_s"]), float(opts["t2_s"])


def _plan_stm(spec: GuidanceSpec, chief0: NDArray, deputy0: NDArray, t0_s: float) -> Plan:
    """Eyer & Damaren 2009 Sections 4-5: the HCW impulses of Eq. 14 with (t1, t2) optimised
    by SQP against the nonlinear finite-burn model (or the fixed maneuver t1_s, t2_s)."""
    fixed = _fixed_times(spec)
    if fixed is not None and "robust" in spec.options:
        raise PlanningError("maneuver.robust: not with fixed t1_s, t2_s (it chooses them)")
    if fixed is not None:
        return plan_two_impulse(spec, chief0, deputy0, *fixed, t0_s=t0_s, method="stm")
    from formation_guidance.stm_paper import optimize_stm

    problem = TwoImpulseProblem.from_spec(spec, chief0, deputy0, t0_s, SEARCH_INTEGRATOR)
    sol = optimize_stm(problem)
    info = {
        "optimizer": {
            "feasible": sol.feasible,
            "propagations": sol.propagations,
            "wall_s": sol.wall_s,
            "starts_s": [list(x) for x in sol.starts],
        }
    }
    t1, t2 = sol.t1_s, sol.t2_s
    if "robust" in spec.options:
        t1, t2, info["robust"] = _robust_times(spec, problem, (t1, t2))
    return plan_two_impulse(spec, chief0, deputy0, t1, t2, t0_s=t0_s, extra=info)


def _robust_times(
    spec: GuidanceSpec, problem: TwoImpulseProblem, optimum: tuple[float, float]
) -> tuple[float, float, dict[str, Any]]:
    """maneuver.robust: the times with the least p95 of Ex under its dispersions
    (``dispersions.robust_times``), and the summary against the optimum's."""
    from formation_guidance.dispersions import robust_times

    opts = dict(spec.options["robust"])
    search = {
        k: int(opts.pop(k, d)) for k, d in (("samples", 100), ("candidates", 24), ("seed", 0))
    }
    rt = robust_times(problem, opts, optimum, **search)
    t1, t2 = (float(t) for t in rt.t_s[rt.best])
    return t1, t2, {**rt.summary(), "dispersions": opts}


def _plan_stm_corrected(
    spec: GuidanceSpec, chief0: NDArray, deputy0: NDArray, t0_s: float
) -> Plan:
    """The impulses corrected against the nonlinear model and (t1, t2) re-optimised with that
    correction (beyond Eyer & Damaren 2009); where that finds no plan meeting the tolerances,
    finite-burn targeting (``_plan_finite_burns``). Fixed t1_s, t2_s: the stm plan, corrected."""
    if "robust" in spec.options:
        raise PlanningError("maneuver.robust: only with method stm (the Eq. 14 impulses)")
    fixed = _fixed_times(spec)
    if fixed is not None:
        plan = plan_two_impulse(spec, chief0, deputy0, *fixed, t0_s=t0_s, method="stm")
        return correct_two_impulse(plan, spec)
    problem = TwoImpulseProblem.from_spec(spec, chief0, deputy0, t0_s, SEARCH_INTEGRATOR)
    return run_steps(_stm_corrected_steps(spec, problem))


def _stm_corrected_steps(spec: GuidanceSpec, problem: TwoImpulseProblem) -> Steps[Plan]:
    """``_plan_stm_corrected`` (times optimised) as a generator of flights, so that
    ``plan_maneuvers`` can fly many samples' planners in lockstep."""
    from formation_guidance.stm_corrected import optimize_corrected_steps

    t_start = time.perf_counter()
    try:
        sol = yield from optimize_corrected_steps(problem)
        t1, t2 = sol.correction.t_imp
        info = {
            "t1_s": sol.t1_s,
            "t2_s": sol.t2_s,
            "optimizer": {
                "propagations": sol.propagations,
                "wall_s": sol.wall_s,
                "outer_iterations": sol.outer_iterations,
            },
        }
        burns = problem.burns([(t1, sol.u[:3]), (t2, sol.u[3:])])
        plan = yield from plan_from_burns_steps(problem, spec, "stm_corrected", burns, info)
        if spec.meets(plan.predicted.err):
            return (yield from _cheaper_of(plan, problem, spec, time.perf_counter() - t_start))
        why = "the corrected impulses miss the tolerances as finite burns"
    except PlanningError as exc:
        why = str(exc)
    return _plan_finite_burns(problem, spec, why, time.perf_counter() - t_start)


# The corrected impulses can converge far from the impulsive optimum (a local optimum of
# the time re-optimisation); above this ratio the finite-burn targeting is tried as well.
COSTLY_RATIO = 1.25


def _cheaper_of(
    plan: Plan, problem: TwoImpulseProblem, spec: GuidanceSpec, spent_s: float
) -> Steps[Plan]:
    """``plan``, or the finite-burn plan when ``plan`` costs more than COSTLY_RATIO times the
    impulsive optimum (``finite_burn.linear_dv_estimate`` aimed at the coast miss) and the
    finite-burn plan is cheaper."""
    from formation_guidance.finite_burn import linear_dv_estimate

    # finite_burn.demand (the coast miss), its coast flown as a step of this generator.
    coast = yield from problem.evaluate_steps([[]])
    bound = linear_dv_estimate(problem, rhs=-coast[0].err)
    ratio = plan.predicted.dv_total_mps / bound
    if not ratio > COSTLY_RATIO:
        return plan
    why = f"the corrected impulses cost {ratio:.2f} times the impulsive optimum"
    try:
        other = _plan_finite_burns(problem, spec, why, spent_s)
    except PlanningError:
        return plan
    return other if other.predicted.dv_total_mps < plan.predicted.dv_total_mps else plan


def _plan_finite_burns(
    problem: TwoImpulseProblem, spec: GuidanceSpec, why: str, spent_s: float
) -> Plan:
    """Finite-burn targeting (``finite_burn``) where the impulsive correction failed: two
    burns centred on HCW impulse times, or N spread burns (a multi-burn plan) where two do
    not fit; the plan's ``extra.targeting`` says which. PlanningError with the physics when
    no start converges or the re-flown plan misses the tolerances."""
    from formation_guidance.finite_burn import refusal, solve_finite_burns

    t_start = time.perf_counter()
    sol = solve_finite_burns(problem)
    info = {
        "targeting": {
            "kind": "finite_burn",
            "burns": len(sol.burns),
            "multi_burn": len(sol.burns) > 2,
            "lvlh_held": sol.segments is not None,
            "segments_per_burn": None if sol.segments is None else sol.segments.tolist(),
            "centres_s": [float(c) for c in sol.centres_s],
            "iterations": sol.iterations,
            "starts_tried": sol.starts_tried,
            "propagations": sol.propagations,
            "wall_s": spent_s + time.perf_counter() - t_start,
            "impulsive_correction": why,
        }
    }
    plan = plan_from_burns(problem, spec, "stm_corrected", sol.burns, info)
    if not spec.meets(plan.predicted.err):
        raise refusal(problem, sol.starts_tried)
    return plan


def _plan_baseline(spec: GuidanceSpec, chief0: NDArray, deputy0: NDArray, t0_s: float) -> Plan:
    """Eyer & Damaren 2009 Table 1 between the task's initial and target formations."""
    from formation_guidance.baseline import baseline_maneuver, finite_burn_times

    problem = TwoImpulseProblem.from_spec(spec, chief0, deputy0, t0_s, PLAN_INTEGRATOR)
    periods = problem.duration_s * problem.n / (2 * np.pi)
    bl = baseline_maneuver(spec, problem.n, problem.x0_lvlh, problem.t0_s, problem.tf_s, periods)
    # The baseline is judged against where its impulses land in the HCW model.
    problem.x_target = bl.hcw_final
    impulses = finite_burn_times(bl.impulses, spec.accel_max_mps2, problem.tf_s)
    info = {"baseline": {"kind": bl.kind, "impulse_times_s": [t for t, _ in bl.impulses]}}
    return plan_from_impulses(problem, spec, "baseline", impulses, info)


def _plan_vadali(spec: GuidanceSpec, chief0: NDArray, deputy0: NDArray, t0_s: float) -> Plan:
    """Vadali 1999 multi-impulse establishment in mean elements (``vadali_impulsive``)."""
    from formation_guidance.vadali_impulsive import plan_vadali

    return plan_vadali(spec, chief0, deputy0, t0_s)


def _plan_gauss_impulsive(
    spec: GuidanceSpec, chief0: NDArray, deputy0: NDArray, t0_s: float
) -> Plan:
    """Sengupta 2003 Sec. 5.2: optimal impulses in mean elements (``gauss_impulsive.plan``)."""
    from formation_guidance.gauss_impulsive import plan

    return plan(spec, chief0, deputy0, t0_s)


def check_spec(spec: GuidanceSpec) -> None:
    """What a planner refuses before any state is known (the demo asks before it starts
    processes): ScenarioError naming the key. Only gauss_impulsive checks anything yet."""
    if spec.method == "gauss_impulsive":
        from formation_guidance.gauss_impulsive import check_spec as check

        check(spec)


# One planner per impulsive method of the registry (methods.py); test_planning checks that
# every impulsive registered method has one.
PLANNERS: dict[str, Callable[[GuidanceSpec, NDArray, NDArray, float], Plan]] = {
    "stm": _plan_stm,
    "stm_corrected": _plan_stm_corrected,
    "baseline": _plan_baseline,
    "vadali_multi_impulse": _plan_vadali,
    "gauss_impulsive": _plan_gauss_impulsive,
}


def plan_maneuver(
    spec: GuidanceSpec, chief0: NDArray, deputy0: NDArray, t0_s: float = 0.0
) -> Plan:
    """Plan one deputy's manoeuvre with ``spec.method`` from the chief and deputy ECI states
    at t0 (``PLANNERS``: stm, stm_corrected, baseline, vadali_multi_impulse,
    gauss_impulsive). With options ``t1_s`` and ``t2_s`` (relative to t0) stm and
    stm_corrected use those times instead of optimising them."""
    planner = PLANNERS.get(spec.method)
    if planner is None:
        known = ", ".join(methods.names("impulsive"))
        raise PlanningError(f"method '{spec.method}' has no planner (known: {known})")
    return planner(spec, np.asarray(chief0, float), np.asarray(deputy0, float), float(t0_s))


def plan_maneuvers(
    spec: GuidanceSpec, states0: NDArray, t0_s: float = 0.0
) -> list[Plan | PlanningError]:
    """``plan_maneuver`` for M (chief, deputy) ECI state pairs ``states0`` (M, 2, 6) at t0: a
    Plan or the PlanningError per pair. stm_corrected (times optimised) flies the M
    planners in lockstep, their flights in shared ensembles (``run_steps_batched``): the same
    method and answers (flights equal to round-off; a sample whose re-optimisation stop test
    round-off decides may take one outer iteration more, docs/campaign.md) in a fraction of
    the time. The other methods plan one pair after the other."""
    states0 = np.asarray(states0, float)
    try:
        batched = spec.method == "stm_corrected" and _fixed_times(spec) is None
    except PlanningError:
        batched = False  # each pair's plan_maneuver gives the error
    if not batched or "robust" in spec.options:
        out: list[Plan | PlanningError] = []
        for chief0, deputy0 in states0:
            try:
                out.append(plan_maneuver(spec, chief0, deputy0, t0_s))
            except PlanningError as exc:
                out.append(exc)
        return out
    problems = [
        TwoImpulseProblem.from_spec(spec, c, d, float(t0_s), SEARCH_INTEGRATOR) for c, d in states0
    ]
    prepare_ephemerides(problems)
    return run_steps_batched([_stm_corrected_steps(spec, p) for p in problems])
