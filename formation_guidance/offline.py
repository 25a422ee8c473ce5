"""Offline planning (no ROS): plan every deputy of a scenario; the plan JSON of several."""

from __future__ import annotations

from typing import Any

from formation_guidance.planning import Plan, plan_maneuver
from formation_guidance.scenario import Scenario


def plan_scenario(scenario: Scenario, method: str | None = None) -> list[Plan]:
    """One plan per deputy that has a target, from the scenario's initial states (the
    scenario is translated here, at the edge: one ``GuidanceSpec`` per deputy)."""
    states0 = scenario.initial_states()
    return [
        plan_maneuver(scenario.guidance_spec(d.name, method), states0[0], states0[k])
        for k, d in enumerate(scenario.deputies, start=1)
        if d.target is not None
    ]


def plans_json(plans: list[Plan]) -> dict[str, Any]:
    """Plan JSON of DESIGN.md: the plan itself for one deputy, {"plans": [...]} for several."""
    if len(plans) == 1:
        return plans[0].to_dict()
    return {"plans": [p.to_dict() for p in plans]}
