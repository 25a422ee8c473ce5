"""One envelope case (formation_guidance.envelope) planned and re-flown in the truth model.

Shared by test/formation_guidance/test_envelope.py and benchmarks/bench_envelope.py: the
planner's plan is flown again from the scenario's initial states (``simulate_scenario``) and
judged with the one tolerance check; a PlanningError is a refusal, judged by its message.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from formation_guidance.envelope import case_kind, impulsive_dv_reference, names_physical_reason
from formation_guidance.errors import FormationError, PlanningError
from formation_guidance.offline import plan_scenario
from formation_guidance.problem import within_tolerance
from formation_guidance.scenario import load_scenario
from formation_guidance.two_impulse import TwoImpulseProblem
from formation_sim.offline import simulate_scenario

# Outcome of a case: met (re-simulated within tolerances), missed (a plan that misses them),
# refused (PlanningError naming physics), unphysical (PlanningError that does not), error
# (any other exception).
OUTCOMES = ("met", "missed", "refused", "unphysical", "error")


@dataclass(frozen=True)
class CaseResult:
    """What happened to one envelope case (SI units; dv and plan time NaN when refused)."""

    name: str
    kind: str
    accel_mps2: float
    periods: float
    outcome: str
    message: str
    dv_mps: float
    dv_ref_mps: float
    plan_s: float  # wall time of plan_scenario alone, measured where it ran
    pos_err_m: float  # largest |LVLH position error component| in the re-simulation
    vel_err_mps: float

    @property
    def ok(self) -> bool:
        """Met its tolerances or refused for a physical reason (the envelope test's rule)."""
        return self.outcome in ("met", "refused")


def run_case(mapping: dict[str, Any], method: str | None = None) -> CaseResult:
    """Plan an envelope mapping (its own method unless ``method``), fly the plan again with
    ``simulate_scenario`` and classify the outcome (``OUTCOMES``)."""
    scenario = load_scenario(mapping)
    spec = scenario.guidance_spec("deputy1", method)
    x0 = scenario.initial_states()
    dv_ref = impulsive_dv_reference(TwoImpulseProblem.from_spec(spec, x0[0], x0[1]))
    common = {
        "name": scenario.name,
        "kind": case_kind(mapping),
        "accel_mps2": spec.accel_max_mps2,
        "periods": float(mapping["maneuver"]["periods"]),
        "dv_ref_mps": dv_ref,
    }
    nan = float("nan")
    t0 = time.perf_counter()
    try:
        plans = plan_scenario(scenario, method)
    except PlanningError as exc:
        plan_s = time.perf_counter() - t0
        outcome = "refused" if names_physical_reason(str(exc)) else "unphysical"
        return CaseResult(**common, outcome=outcome, message=str(exc), dv_mps=nan,
                          plan_s=plan_s, pos_err_m=nan, vel_err_mps=nan)  # fmt: skip
    except (FormationError, ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        return CaseResult(**common, outcome="error", message=f"{type(exc).__name__}: {exc}",
                          dv_mps=nan, plan_s=time.perf_counter() - t0, pos_err_m=nan,
                          vel_err_mps=nan)  # fmt: skip
    plan_s = time.perf_counter() - t0
    result = simulate_scenario(scenario, plans)
    errs = result["errors_vs_target"]["deputy1"]
    err = np.r_[errs["pos_err_m"], errs["vel_err_mps"]]
    met = within_tolerance(err, scenario.maneuver.pos_tol_m, scenario.maneuver.vel_tol_mps)
    return CaseResult(
        **common,
        outcome="met" if met else "missed",
        message="" if met else f"re-simulated errors {np.round(err, 4).tolist()}",
        dv_mps=float(result["dv_used_mps"]["deputy1"]),
        plan_s=plan_s,
        pos_err_m=float(np.max(np.abs(err[:3]))),
        vel_err_mps=float(np.max(np.abs(err[3:]))),
    )
