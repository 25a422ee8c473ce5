"""Offline planning (no ROS): plan every deputy of a scenario; the plan JSON of several.

The deputies are planned one by one (each its own ``GuidanceSpec``), then flown together
once to find the closest approach of every pair of spacecraft, chief included; a pair
closer than ``maneuver.keep_out_m`` has one deputy's burns re-timed (shifted within the
window and re-planned), or the plans are refused with the pair, the time and the distance.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from formation_guidance import methods
from formation_guidance.errors import PlanningError
from formation_guidance.planning import PLAN_INTEGRATOR, Plan, plan_maneuver
from formation_guidance.scenario import SECTIONS, Scenario
from formation_guidance.separation import Approach, min_separations

# Methods whose plan can be re-timed: they take fixed impulse times (maneuver.t1_s, t2_s).
RETIMABLE = ("stm", "stm_corrected")
# Shifts of one impulse time tried, in fractions of the window, nearest first.
RETIME_SHIFTS = (1 / 16, -1 / 16, 1 / 8, -1 / 8)


def _retimings(t1_s: float, t2_s: float, window_s: float) -> list[tuple[float, float]]:
    """Impulse times (relative to the plan start) near (t1, t2): one of them shifted by each
    of RETIME_SHIFTS, kept in order inside the window."""
    out = []
    for frac in RETIME_SHIFTS:
        s = frac * window_s
        for n1, n2 in ((t1_s + s, t2_s), (t1_s, t2_s + s)):
            if 0.0 <= n1 < n2 <= window_s:
                out.append((n1, n2))
    return out


def keep_out_m(scenario: Scenario) -> float:
    """``maneuver.keep_out_m``, or its declared default."""
    default = SECTIONS["maneuver"].key("keep_out_m").default
    return float(scenario.maneuver.options.get("keep_out_m", default))


def plan_separations(scenario: Scenario, plans: list[Plan]) -> list[Approach]:
    """Closest approach of every pair of the scenario's spacecraft with all ``plans`` flown
    together from the initial states (PLAN_INTEGRATOR), closest first."""
    burns = [b for p in plans for b in p.burns_on(scenario.deputy_index(p.deputy))]
    t1 = max([scenario.t_final_s, *(p.t_final_s for p in plans)])
    return min_separations(
        scenario.spacecraft_names,
        scenario.initial_states(),
        0.0,
        t1,
        scenario.gravity,
        burns,
        PLAN_INTEGRATOR,
    )


def plan_scenario(scenario: Scenario, method: str | None = None) -> list[Plan]:
    """One plan per deputy that has a target, from the scenario's initial states (the
    scenario is translated here, at the edge: one ``GuidanceSpec`` per deputy), checked
    together against ``maneuver.keep_out_m``; each plan's ``extra["separation"]`` holds the
    closest approach of every pair. PlanningError when no re-timing clears the keep-out.

    Method collocation (a ``formation`` method) plans every deputy in one solve
    (``collocation_plan.plan_collocation``), collision avoidance included; its separations
    are recorded, not re-timed (the chief is its reference orbit, not an obstacle)."""
    name = method or scenario.maneuver.method
    together = name in methods.METHODS and methods.METHODS[name].kind == "formation"
    if scenario.formation_target is not None and not together:
        raise PlanningError(
            f"method {name}: the scenario has a formation_target (the deputies have no targets "
            f"of their own); plan it with {', '.join(methods.names('formation'))}"
        )
    if together:
        from formation_guidance.collocation_plan import plan_collocation

        plans, _ = plan_collocation(scenario)
        table = [a.to_dict() for a in plan_separations(scenario, plans)]
        for p in plans:
            p.extra["separation"] = {"keep_out_m": keep_out_m(scenario), "pairs": table}
        return plans
    states0 = scenario.initial_states()
    plans = [
        plan_maneuver(scenario.guidance_spec(d.name, method), states0[0], states0[k])
        for k, d in enumerate(scenario.deputies, start=1)
        if d.target is not None
    ]
    keep_out = keep_out_m(scenario)
    approaches = plan_separations(scenario, plans)
    if approaches and approaches[0].distance_m < keep_out:
        plans, approaches = _retime(scenario, plans, approaches[0], keep_out)
    table = [a.to_dict() for a in approaches]
    for p in plans:
        p.extra["separation"] = {"keep_out_m": keep_out, "pairs": table}
    return plans


def _retime(
    scenario: Scenario, plans: list[Plan], close: Approach, keep_out: float
) -> tuple[list[Plan], list[Approach]]:
    """Shift one deputy's impulse times (the later of the pair that has a re-timable plan)
    until every pair clears ``keep_out`` with that deputy still within its tolerances."""
    by_name = {p.deputy: k for k, p in enumerate(plans)}
    movable = [n for n in (close.b, close.a) if n in by_name]
    movable = [n for n in movable if plans[by_name[n]].method in RETIMABLE]
    tried = []
    for name in movable:
        k = by_name[name]
        old = plans[k]
        t1, t2 = old.extra.get("t1_s"), old.extra.get("t2_s")
        if t1 is None or t2 is None:
            continue
        spec = scenario.guidance_spec(name, old.method)
        window = old.t_final_s - old.t0_s
        for n1, n2 in _retimings(t1, t2, window):
            timed = dataclasses.replace(spec, options={**spec.options, "t1_s": n1, "t2_s": n2})
            tried.append(f"{name} ({n1:.0f}, {n2:.0f}) s")
            try:
                new = plan_maneuver(timed, old.chief0, old.deputy0, old.t0_s)
            except PlanningError:
                continue
            if not new.predicted.meets(spec.pos_tol_m, spec.vel_tol_mps):
                continue
            trial = [*plans[:k], new, *plans[k + 1 :]]
            approaches = plan_separations(scenario, trial)
            if approaches[0].distance_m >= keep_out:
                new.extra["retimed"] = {"from_s": [t1, t2], "because": close.to_dict()}
                return trial, approaches
    how = f"; re-timing ({', '.join(tried)}) did not clear it" if tried else ""
    raise PlanningError(
        f"{close.a} and {close.b} would come within {close.distance_m:.2f} m of each other at "
        f"t = {close.t_s:.1f} s, inside maneuver.keep_out_m = {keep_out:g} m{how}"
    )


def plans_json(plans: list[Plan]) -> dict[str, Any]:
    """Plan JSON of DESIGN.md: the plan itself for one deputy, {"plans": [...]} for several."""
    if len(plans) == 1:
        return plans[0].to_dict()
    return {"plans": [p.to_dict() for p in plans]}
