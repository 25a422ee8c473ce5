"""A stand-in planner for mission tests: no burns, the target the coasted state at t_f (so a
flight through every phase costs propagations only, not optimisations)."""

from __future__ import annotations

import numpy as np

from formation_guidance.frames import relative_state
from formation_guidance.planning import PLAN_INTEGRATOR, Plan
from formation_guidance.propagator import propagate
from formation_guidance.two_impulse import Evaluation


def coast_planner(offset_m: dict[str, float] | None = None):
    """A planner (plan_maneuver's signature) without burns whose target is the coasted
    relative state at t_f, displaced along x by ``offset_m[phase scenario]`` (a missed
    target)."""
    offset_m = offset_m or {}

    def plan(spec, chief0, deputy0, t0_s):
        tf = t0_s + spec.window_s(chief0)
        end = propagate(np.array([chief0, deputy0]), t0_s, tf, spec.gravity, (), PLAN_INTEGRATOR)
        target = relative_state(end.final[0], end.final[1], spec.gravity)
        target[0] += offset_m.get(spec.name, 0.0)
        err = np.zeros(6)
        return Plan(spec.name, spec.method, spec.deputy, t0_s, tf, chief0, deputy0, [], target,
                    Evaluation(target, err[:3], err[3:], 0.0), spec.gravity)  # fmt: skip

    return plan
