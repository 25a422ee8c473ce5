"""Offline flight of plans (no ROS): a scenario's plans flown in the truth model, result JSON."""

from __future__ import annotations

from typing import Any

import numpy as np

from formation_guidance.frames import relative_state
from formation_guidance.planning import PLAN_INTEGRATOR, Plan
from formation_guidance.propagator import propagate
from formation_guidance.scenario import Scenario


def simulate_scenario(scenario: Scenario, plans: list[Plan]) -> dict[str, Any]:
    """Fly the plans' burns from the scenario's initial states to the end: result JSON."""
    states0 = scenario.initial_states()
    burns = []
    for p in plans:
        burns += p.burns_on(scenario.deputy_index(p.deputy))
    t_final = max([scenario.t_final_s, *(p.t_final_s for p in plans)])
    traj = propagate(states0, 0.0, t_final, scenario.gravity, burns, PLAN_INTEGRATOR)
    final = traj.final
    names = scenario.spacecraft_names
    result: dict[str, Any] = {
        "scenario": scenario.name,
        "t_final_s": t_final,
        "final": {
            n: {"r_eci_m": final[k, :3].tolist(), "v_eci_mps": final[k, 3:].tolist()}
            for k, n in enumerate(names)
        },
        "relative_lvlh_final": {},
        "dv_used_mps": {},
        "errors_vs_target": {},
    }
    by_deputy = {p.deputy: p for p in plans}
    for d in scenario.deputies:
        k = scenario.deputy_index(d.name)
        rel = relative_state(final[0], final[k], scenario.gravity)
        result["relative_lvlh_final"][d.name] = {
            "r_m": rel[:3].tolist(),
            "v_mps": rel[3:].tolist(),
        }
        plan = by_deputy.get(d.name)
        result["dv_used_mps"][d.name] = float(sum(b.dv_mps for b in plan.burns)) if plan else 0.0
        if plan is not None:
            err = rel - plan.target_lvlh_final
        elif d.target is not None:
            err = rel - d.target.lvlh_state(scenario.mean_motion, t_final)
        else:
            continue
        result["errors_vs_target"][d.name] = {
            "pos_err_m": err[:3].tolist(),
            "vel_err_mps": err[3:].tolist(),
            "Ex_m": float(np.linalg.norm(err[:3])),
        }
    return result
