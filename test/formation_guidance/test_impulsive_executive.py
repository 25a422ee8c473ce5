"""The two-impulse guidance executive (no ROS): start requests, refusals, burn stages, holds,
the achieved errors at t_f judged from states flown by the simulator core."""

from __future__ import annotations

import numpy as np
import pytest
from sample_scenarios import DEPUTY, SCENARIO

from formation_guidance.errors import PlanningError
from formation_guidance.impulsive_executive import GuidanceExecutive, plan_epoch_states
from formation_guidance.planning import PLAN_INTEGRATOR, plan_maneuver
from formation_guidance.propagator import propagate
from formation_guidance.scenario import load_scenario
from formation_sim.simulator import SimSettings, Simulator


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SCENARIO)


@pytest.fixture(scope="module")
def plan0(scenario):
    """The plan from the scenario's initial states at t = 0 (computed once)."""
    x = scenario.initial_states()
    return plan_maneuver(scenario.guidance_spec(DEPUTY), x[0], x[1], 0.0)


def _feed(core: GuidanceExecutive, t: float, states: np.ndarray) -> None:
    core.on_clock(t)
    core.on_state("chief", t, states[0])
    core.on_state(DEPUTY, t, states[1])


def _executing(scenario, plan) -> GuidanceExecutive:
    core = GuidanceExecutive(
        scenario.guidance_spec(DEPUTY, "stm_corrected"), planner=lambda *a, **k: plan
    )
    _feed(core, 0.0, scenario.initial_states())
    d = core.request_start()
    assert d.accepted, d.message
    assert core.plan_ready(core.compute_plan(d.t0_s, d.states0)).execute
    return core


def test_start_refused_without_states_and_pending_with_wait(scenario) -> None:
    core = GuidanceExecutive(scenario.guidance_spec(DEPUTY, "stm"))
    d = core.request_start()
    assert not d.accepted and d.message == "start refused: no state of chief received yet"
    assert core.phase == "idle" and not core.start_pending
    core.on_state("chief", 0.0, scenario.initial_states()[0])
    d = core.request_start(wait=True)
    assert not d.accepted and "no state of deputy1" in d.message and core.start_pending
    assert core.status().message.endswith("(start pending)")


def test_start_needs_synchronized_stamps(scenario) -> None:
    core = GuidanceExecutive(scenario.guidance_spec(DEPUTY, "stm"))
    x = scenario.initial_states()
    core.on_state("chief", 10.0, x[0])
    core.on_state(DEPUTY, 0.0, x[1])
    d = core.request_start()
    assert not d.accepted and "share a stamp" in d.message


def test_accepted_start_plans_from_the_latest_states(scenario) -> None:
    core = GuidanceExecutive(scenario.guidance_spec(DEPUTY, "stm"))
    x = scenario.initial_states()
    _feed(core, 0.0, x + 1.0)
    _feed(core, 20.0, x)
    d = core.request_start()
    assert d.accepted and d.t0_s == 20.0
    np.testing.assert_array_equal(d.states0, x)
    assert core.phase == "planning" and core.status().values["stage"] == "planning"
    again = core.request_start()
    assert not again.accepted and again.message == "start refused: already planning (stm)"


def test_plan_epoch_states_coast_the_lead(scenario) -> None:
    x = scenario.initial_states()
    t0, x0 = plan_epoch_states(x, 100.0, 30.0, scenario.gravity)
    truth = propagate(x, 100.0, 130.0, scenario.gravity, (), PLAN_INTEGRATOR).final
    assert t0 == 130.0
    np.testing.assert_allclose(x0, truth, rtol=0, atol=1e-9)
    t0, same = plan_epoch_states(x, 100.0, 0.0, scenario.gravity)
    assert t0 == 100.0 and np.array_equal(same, x)


def test_planner_gets_current_states_and_method(scenario, plan0) -> None:
    seen = {}

    def planner(spec, chief0, deputy0, t0_s):
        seen.update(deputy=spec.deputy, t0_s=t0_s, method=spec.method, states0=(chief0, deputy0))
        return plan0

    core = GuidanceExecutive(scenario.guidance_spec(DEPUTY, "stm"), planner=planner)
    _feed(core, 0.0, scenario.initial_states())
    d = core.request_start()
    assert core.compute_plan(d.t0_s, d.states0) is plan0
    assert seen["deputy"] == DEPUTY and seen["t0_s"] == 0.0 and seen["method"] == "stm"


def test_stages_follow_the_burns_and_replanning_is_refused(scenario, plan0) -> None:
    core = _executing(scenario, plan0)
    (b1, b2) = plan0.burns
    expect = [
        (0.0, "waiting_for_burn", f"waiting for burn 1 of 2 at t={b1.t_start_s:.1f}s"),
        (b1.t_start_s + 1, "burning", "burning 1 of 2 until"),
        (b1.t_start_s + b1.duration_s + 1, "waiting_for_burn", "waiting for burn 2 of 2"),
        (b2.t_start_s + 1, "burning", "burning 2 of 2"),
        (b2.t_start_s + b2.duration_s + 1, "coasting", "coasting to t_f=1500.0s"),
    ]
    x = scenario.initial_states()
    for t, stage, msg in expect:
        _feed(core, t, x)  # states only need to be fresh for the stage logic
        status, cancel = core.on_time(t)
        assert not cancel
        assert status.values["stage"] == stage and status.message.startswith(msg), status
        d = core.request_start()
        assert not d.accepted
        assert d.message.startswith("start refused: a plan is executing (")
        assert "no replanning until it completes" in d.message
    assert core.phase == "executing"


def test_nan_state_while_executing_cancels_and_holds(scenario, plan0) -> None:
    core = _executing(scenario, plan0)
    x = scenario.initial_states()
    bad = x.copy()
    bad[1, 2] = np.nan
    core.on_clock(10.0)
    core.on_state("chief", 10.0, x[0])
    core.on_state(DEPUTY, 10.0, bad[1])
    assert core.check() is True
    assert core.phase == "holding"
    status = core.status()
    assert status.level == "error"
    assert status.message == "holding zero thrust: state of deputy1 is not finite"
    assert core.check() is False  # cancelled once
    assert not core.request_start().accepted  # still not finite
    _feed(core, 20.0, x)
    assert core.request_start().accepted  # a new start replans from good states


def test_stale_states_refuse_start_and_cancel_execution(scenario, plan0) -> None:
    core = GuidanceExecutive(scenario.guidance_spec(DEPUTY, "stm"), stale_after_s=60.0)
    _feed(core, 0.0, scenario.initial_states())
    core.on_clock(61.0)
    d = core.request_start()
    assert not d.accepted and "state of chief is stale (61.0 s old)" in d.message
    assert core.status().level == "warn" and "holding zero thrust" in core.status().message
    core = _executing(scenario, plan0)
    status, cancel = core.on_time(60.0)
    assert not cancel
    status, cancel = core.on_time(60.5)
    assert cancel and core.phase == "holding" and "stale" in status.message


def test_bad_states_during_planning_keep_the_plan_from_executing(scenario, plan0) -> None:
    core = GuidanceExecutive(scenario.guidance_spec(DEPUTY, "stm"), planner=lambda *a, **k: plan0)
    x = scenario.initial_states()
    _feed(core, 0.0, x)
    d = core.request_start()
    bad = x.copy()
    bad[0, 0] = np.inf
    core.on_state("chief", 0.0, bad[0])
    assert core.status().level == "warn"  # planning; the status already says why
    e = core.plan_ready(core.compute_plan(d.t0_s, d.states0))
    assert not e.execute and "holding zero thrust: state of chief is not finite" in e.message
    assert core.phase == "holding" and core.plan is None


def test_late_plan_is_not_executed(scenario, plan0) -> None:
    core = GuidanceExecutive(scenario.guidance_spec(DEPUTY, "stm"), planner=lambda *a, **k: plan0)
    x = scenario.initial_states()
    _feed(core, 0.0, x)
    d = core.request_start()
    _feed(core, 20.0, x)  # the sim ran past the first burn (t = 10 s) while planning
    e = core.plan_ready(core.compute_plan(d.t0_s, d.states0))
    assert not e.execute and e.message.startswith("plan late: ready at t=20.0s")
    assert core.phase == "failed" and core.status().level == "error"
    assert core.request_start().accepted  # may be retried


def test_planning_failure_is_reported(scenario) -> None:
    def planner(*_a, **_k):
        raise PlanningError("the two burns overlap")

    core = GuidanceExecutive(scenario.guidance_spec(DEPUTY, "stm"), planner=planner)
    _feed(core, 0.0, scenario.initial_states())
    d = core.request_start()
    with pytest.raises(PlanningError) as exc:
        core.compute_plan(d.t0_s, d.states0)
    core.plan_failed(str(exc.value))
    status = core.status()
    assert status.level == "error" and status.message == "failed: the two burns overlap"


def _fly(scenario, core: GuidanceExecutive, plan, step_s: float, t_end: float) -> Simulator:
    """The sim core executes the schedule; the executive sees every step's states."""
    sim = Simulator(scenario, SimSettings(step_s=step_s, cmd_timeout_s=2 * step_s))
    sim.set_schedule(DEPUTY, plan.burns)
    while sim.t_s < t_end - 1e-9 and core.phase == "executing":
        sim.step(min(step_s, t_end - sim.t_s))
        _feed(core, sim.t_s, sim.states)
        assert not core.check()
    return sim


def test_complete_with_achieved_errors_from_received_states(scenario, plan0) -> None:
    core = _executing(scenario, plan0)
    sim = _fly(scenario, core, plan0, 10.0, plan0.t_final_s)
    assert core.phase == "complete" and sim.t_s == pytest.approx(plan0.t_final_s)
    a = core.achieved
    assert a["evaluated"] == "received state at t_f"
    from formation_guidance.frames import relative_state

    err = relative_state(sim.states[0], sim.states[1], scenario.gravity) - plan0.target_lvlh_final
    assert a["achieved_Ex_m"] == pytest.approx(np.linalg.norm(err[:3]), rel=1e-12)
    assert a["pos_err_y_m"] == pytest.approx(err[1], rel=1e-12, abs=1e-12)
    # The sim flies what the plan predicted (same propagator and model).
    assert a["achieved_Ex_m"] == pytest.approx(plan0.predicted.Ex_m, abs=1e-3)
    assert a["constraints_met"] is True
    status = core.status()
    assert status.level == "ok" and status.message.startswith("complete: Ex ")
    assert status.message.endswith("constraints met")
    assert core.request_start().accepted  # complete: a new start may plan again


def test_off_grid_final_time_is_judged_by_propagating_the_last_state(scenario) -> None:
    """Plan epoch 5 s after the states (plan_lead_s), so t_f = 1505 s falls between steps."""
    core = GuidanceExecutive(scenario.guidance_spec(DEPUTY, "stm_corrected"), plan_lead_s=5.0)
    _feed(core, 0.0, scenario.initial_states())
    d = core.request_start()
    assert d.t0_s == 5.0
    plan = core.compute_plan(d.t0_s, d.states0)
    assert plan.t_final_s == pytest.approx(1505.0)
    assert core.plan_ready(plan).execute
    _fly(scenario, core, plan, 10.0, 1510.0)
    a = core.achieved
    assert core.phase == "complete" and a["evaluated"].startswith("received state at t=1500.0s")
    assert a["achieved_Ex_m"] == pytest.approx(plan.predicted.Ex_m, abs=1e-3)
    assert a["constraints_met"] is True


def test_late_plan_may_be_executed_when_allowed(scenario, plan0) -> None:
    core = GuidanceExecutive(scenario.guidance_spec(DEPUTY, "stm"), planner=lambda *a, **k: plan0)
    x = scenario.initial_states()
    _feed(core, 0.0, x)
    d = core.request_start()
    _feed(core, 20.0, x)
    e = core.plan_ready(core.compute_plan(d.t0_s, d.states0), allow_late=True)
    assert e.execute and "plan late: ready at t=20.0s" in e.message
    status = core.status()
    assert core.phase == "executing" and status.level == "warn" and "plan late" in status.message
