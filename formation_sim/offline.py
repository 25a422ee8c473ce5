"""Offline flight of a scenario (no ROS), every method kind, and the result JSON.

The same cores the nodes use: impulsive plans (``formation plan``'s) are flown as burns by
the one propagator; continuous methods run closed loop (``closed_loop.fly_continuous``: the
guidance node's executive against the sim node's Simulator core), one run per guided deputy;
``none`` coasts. Spacecraft do not interact in the force model, so each deputy's final state
is its own run's (the chief and coasting deputies are the same in every run).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from formation_guidance import methods
from formation_guidance.frames import relative_state
from formation_guidance.planning import PLAN_INTEGRATOR, Plan
from formation_guidance.propagator import IntegratorSettings, propagate
from formation_guidance.scenario import Scenario


def simulate_scenario(
    scenario: Scenario,
    plans: list[Plan] | None = None,
    method: str | None = None,
    integrator: IntegratorSettings | None = None,
) -> dict[str, Any]:
    """Fly the scenario to the end and return the result JSON (docs/result_json.md).

    With ``plans`` their burns are flown; otherwise ``method`` (default: the scenario's) is
    planned now (impulsive, ``formation_guidance.offline.plan_scenario``), flown closed loop
    (continuous) or not at all (coast). ``integrator`` (default PLAN_INTEGRATOR, with which
    plans predict) flies impulsive plans and coasts, e.g. the compiled ``taylor`` kernel."""
    name = methods.method(method or scenario.maneuver.method, "method").name
    kind = methods.METHODS[name].kind
    if plans is None and kind == "continuous":
        return _fly_continuous(scenario, name)
    if plans is None and kind in ("impulsive", "formation"):
        from formation_guidance.offline import plan_scenario

        plans = plan_scenario(scenario, name)
    plans = plans or []
    flown = plans[0].method if plans else name
    states0 = scenario.initial_states()
    burns = []
    for p in plans:
        burns += p.burns_on(scenario.deputy_index(p.deputy))
    t_final = max([scenario.t_final_s, *(p.t_final_s for p in plans)])
    settings = integrator or PLAN_INTEGRATOR
    traj = propagate(states0, 0.0, t_final, scenario.gravity, burns, settings)
    final = traj.final
    result = _result(scenario, flown, t_final, final)
    by_deputy = {p.deputy: p for p in plans}
    for d in scenario.deputies:
        rel = relative_state(final[0], final[scenario.deputy_index(d.name)], scenario.gravity)
        plan = by_deputy.get(d.name)
        dv = float(sum(b.dv_mps for b in plan.burns)) if plan else 0.0
        if plan is not None:
            target = plan.target_lvlh_final
        elif d.target is not None:
            target = d.target.lvlh_state(scenario.mean_motion, t_final)
        else:
            target = None
        _add_deputy(result, d.name, rel, dv, target)
    return result


def _fly_continuous(scenario: Scenario, method: str) -> dict[str, Any]:
    """Each guided deputy closed loop (fly_continuous); errors against the desired motion
    the executive tracks (its target, propagated in the truth model), as the demo judges."""
    # Deferred: the continuous executives' modules are not needed to coast or fly burns.
    from formation_sim.closed_loop import fly_continuous

    guided = [d for d in scenario.deputies if d.target is not None]
    runs = {d.name: fly_continuous(scenario, d.name, method=method) for d in guided}
    first = next(iter(runs.values()))
    final = first.states_eci[-1].copy()
    for dep, run in runs.items():
        k = scenario.deputy_index(dep)
        final[k] = run.states_eci[-1][k]
    result = _result(scenario, method, float(first.t_s[-1]), final)
    for d in scenario.deputies:
        rel = relative_state(final[0], final[scenario.deputy_index(d.name)], scenario.gravity)
        run = runs.get(d.name)
        if run is None:
            _add_deputy(result, d.name, rel, 0.0, None)
            continue
        # The run's own LVLH pair (same frame for both): deputy minus desired, at the end.
        err = run.rel_deputy_lvlh[-1] - run.rel_desired_lvlh[-1]
        _add_deputy(result, d.name, rel, float(run.dv_used_mps), rel - err)
    return result


def _result(scenario: Scenario, method: str, t_final: float, final: NDArray) -> dict[str, Any]:
    return {
        "scenario": scenario.name,
        "method": method,
        "t_final_s": t_final,
        "final": {
            n: {"r_eci_m": final[k, :3].tolist(), "v_eci_mps": final[k, 3:].tolist()}
            for k, n in enumerate(scenario.spacecraft_names)
        },
        "relative_lvlh_final": {},
        "dv_used_mps": {},
        "errors_vs_target": {},
    }


def _add_deputy(
    result: dict[str, Any], name: str, rel: NDArray, dv_mps: float, target: NDArray | None
) -> None:
    result["relative_lvlh_final"][name] = {"r_m": rel[:3].tolist(), "v_mps": rel[3:].tolist()}
    result["dv_used_mps"][name] = dv_mps
    if target is None:
        return
    err = rel - target
    result["errors_vs_target"][name] = {
        "pos_err_m": err[:3].tolist(),
        "vel_err_mps": err[3:].tolist(),
        "Ex_m": float(np.linalg.norm(err[:3])),
    }
