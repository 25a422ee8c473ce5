"""The state gate refuses states that are no orbit (issue 16 item 1): a chief at r = 0 is
refused at planning (no ZeroDivisionError from the planner) and, while executing, cancels the
schedule with the reason; a chief without angular momentum has no LVLH frame."""

from __future__ import annotations

import numpy as np
import pytest
from sample_scenarios import DEPUTY, SCENARIO

from formation_guidance.impulsive_executive import GuidanceExecutive
from formation_guidance.planning import plan_maneuver
from formation_guidance.scenario import load_scenario
from formation_guidance.state_gate import StateGate


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SCENARIO)


def _at_centre(x: np.ndarray) -> np.ndarray:
    bad = np.array(x, dtype=float)
    bad[:3] = 0.0
    return bad


def test_gate_names_states_at_the_centre_and_without_angular_momentum(scenario) -> None:
    x = scenario.initial_states()
    gate = StateGate(("chief", DEPUTY))
    gate.on_state("chief", 0.0, x[0])
    gate.on_state(DEPUTY, 0.0, x[1])
    assert gate.problem(0.0) is None
    gate.on_state("chief", 0.0, _at_centre(x[0]))
    assert gate.problem(0.0) == "state of chief is at r = 0 m (the centre of the central body)"
    radial = x[0].copy()
    radial[3:] = radial[:3] * 1e-3  # v parallel to r
    gate.on_state("chief", 0.0, radial)
    assert "no angular momentum" in gate.problem(0.0)
    gate.on_state("chief", 0.0, x[0])
    gate.on_state(DEPUTY, 0.0, _at_centre(x[1]))
    assert gate.problem(0.0).startswith(f"state of {DEPUTY} is at r = 0 m")


def test_chief_at_centre_refuses_the_start(scenario) -> None:
    core = GuidanceExecutive(scenario.guidance_spec(DEPUTY, "stm"))
    x = scenario.initial_states()
    core.on_clock(0.0)
    core.on_state("chief", 0.0, _at_centre(x[0]))
    core.on_state(DEPUTY, 0.0, x[1])
    d = core.request_start()
    assert not d.accepted and "chief is at r = 0 m" in d.message
    assert core.phase == "idle"


def test_chief_at_centre_while_executing_cancels_the_schedule(scenario) -> None:
    x = scenario.initial_states()
    plan = plan_maneuver(scenario.guidance_spec(DEPUTY), x[0], x[1], 0.0)
    core = GuidanceExecutive(
        scenario.guidance_spec(DEPUTY, "stm_corrected"), planner=lambda *a, **k: plan
    )
    core.on_clock(0.0)
    core.on_state("chief", 0.0, x[0])
    core.on_state(DEPUTY, 0.0, x[1])
    d = core.request_start()
    assert core.plan_ready(core.compute_plan(d.t0_s, d.states0)).execute
    assert not core.check()
    core.on_state("chief", 10.0, _at_centre(x[0]))
    core.on_state(DEPUTY, 10.0, x[1])
    assert core.check() and core.phase == "holding"
    assert "chief is at r = 0 m" in core.status().message
