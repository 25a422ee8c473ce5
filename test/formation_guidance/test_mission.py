"""The mission scenario key and the mission executive (formation_guidance/mission.py), fast:
a planner that schedules no burn (its target is the coasted state) stands in for the STM
planner, so each case flies the executive through every phase in a fraction of a second.
The real planner over the whole campaign: test/integration/test_mission_dds.py (over DDS)."""

from __future__ import annotations

import pytest
from mission_helpers import coast_planner

from formation_guidance.errors import ScenarioError
from formation_guidance.mission import PHASE_LEAD_S, MissionExecutive, mission_tasks, with_coasts
from formation_guidance.planning import PLAN_INTEGRATOR
from formation_guidance.propagator import propagate
from formation_guidance.scenario import load_scenario

CAMPAIGN = "canx45_campaign"
STEP_S = 120.0


def fly(ex: MissionExecutive, sc, t_end_s: float, on_step=None, t0_s: float = 0.0) -> None:
    """Step the truth (coasting: the stand-in plans no burns) and feed the executive as the
    guidance node in lockstep from ``t0_s``: states, then a start when due, planned at once."""
    x, t = sc.initial_states(), 0.0
    if t0_s > 0.0:  # a node started late: the states it first hears
        x, t = propagate(x, 0.0, t0_s, sc.gravity, (), PLAN_INTEGRATOR).final, t0_s
    while True:
        ex.on_clock(t)
        ex.on_state(sc.chief_name, t, x[0])
        ex.on_state("deputy1", t, x[1])
        if on_step is not None:
            on_step(t)
        if ex.start_pending:
            d = ex.request_start(wait=True)
            if d.accepted:
                assert ex.plan_ready(ex.compute_plan(d.t0_s, d.states0)).execute
        if t >= t_end_s - 1e-9:
            return
        t1 = min(t + STEP_S, t_end_s)
        x, t = propagate(x, t, t1, sc.gravity, (), PLAN_INTEGRATOR).final, t1


@pytest.fixture(scope="module")
def short():
    return load_scenario(with_coasts(load_scenario(CAMPAIGN), 0.25))


def executive(sc, offsets=None) -> MissionExecutive:
    tasks = mission_tasks(sc, "deputy1")
    return MissionExecutive(tasks[0].spec, planner=coast_planner(offsets), phases=tasks)


def test_campaign_timeline_is_fixed_at_t0() -> None:
    sc = load_scenario(CAMPAIGN)
    P = sc.period_s
    phases = sc.mission.phases
    assert [p.name for p in phases] == [
        "canx45_ato1000_ato500", "canx45_ato500_pco50", "canx45_pco50_pco100",
    ]  # fmt: skip
    assert [p.window_s / P for p in phases] == pytest.approx([1.0, 1.0, 0.5])
    assert [p.t_start_s / P for p in phases] == pytest.approx([50.0, 101.0, 152.0])
    assert sc.t_final_s / P == pytest.approx(202.5)  # the run covers every phase and coast
    assert sc.deputies[0].target == phases[-1].scenario.deputies[0].target
    with pytest.raises(ScenarioError, match="is a mission of 3 reconfigurations"):
        sc.guidance_spec("deputy1")  # one window to the last target would be wrong
    spec = sc.phase_spec(1, "deputy1")
    assert spec.target.type == "pco" and spec.duration_s == pytest.approx(P)
    assert spec.thruster == sc.deputies[0].thruster and spec.initial is None


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.update(maneuver={"method": "stm"}), r"^maneuver: not with mission"),
        (
            lambda d: d["deputies"][0].update(target={"type": "ato", "separation_m": 5}),
            r"^deputies\[0\]\.target: not with mission",
        ),
        (lambda d: d["mission"].update(phases=[]), r"^mission\.phases: must be a non-empty"),
        (lambda d: d["mission"].update(extra=1), r"^mission\.extra: unknown key"),
        (
            lambda d: d["mission"]["phases"][1].update(scenario="nowhere"),
            r"^mission\.phases\[1\]\.scenario: scenario 'nowhere' is neither",
        ),
        (
            lambda d: d["mission"]["phases"][0].update(
                scenario="sengupta_lowe_pco1000_pco2000_a0_j2j6"
            ),
            r"^mission\.phases\[0\]\.scenario: .* method 'lyapunov'",
        ),
        (
            lambda d: d["mission"]["phases"][2].update(coast_periods=-1),
            r"^mission\.phases\[2\]\.coast_periods: must be >= 0",
        ),
        (
            lambda d: d["deputies"][0].update(name="other"),
            r"^mission\.phases\[0\]\.scenario: .* no target for deputy 'other'",
        ),
    ],
)
def test_bad_mission_keys_are_named(change, message) -> None:
    import copy

    data = copy.deepcopy(load_scenario(CAMPAIGN).source)
    change(data)
    with pytest.raises(ScenarioError, match=message):
        load_scenario(data)


def test_phases_are_planned_at_their_epochs_and_judged_in_turn(short) -> None:
    ex = executive(short, {"canx45_ato500_pco50": 10.0})  # phase 2 misses its target by 10 m
    ex.start_pending = True  # autostart
    statuses = []
    fly(ex, short, short.t_final_s, lambda t: statuses.append(ex.status().message))
    out = ex.outcomes
    assert [o.name for o in out] == [p.name for p in short.mission.phases]
    for o, p in zip(out, short.mission.phases, strict=True):
        # No 120 s step lands on a phase epoch: planned from states coasted to it.
        assert p.t_start_s % STEP_S > 1.0
        assert o.t0_s == pytest.approx(p.t_start_s, abs=1e-9)
        assert o.t_final_s == pytest.approx(p.t_final_s, abs=1e-9)
    assert [o.met for o in out] == [True, False, True]  # a miss does not stop the mission
    assert out[1].pos_err_m == pytest.approx(10.0, abs=1e-3) and out[0].pos_err_m < 1e-3
    st = ex.status()
    assert ex.phase == "complete" and st.level == "warn"
    assert st.message.startswith("mission complete: 2 of 3 reconfigurations met")
    assert st.values["phase2.constraints_met"] is False
    assert st.values["phase3.scenario"] == "canx45_pco50_pco100"
    assert any(m.startswith("phase 1 canx45_ato1000_ato500: Ex") and "coasting, phase 2/3" in m
               for m in statuses)  # fmt: skip
    assert not ex.start_pending and not ex.request_start().accepted


def test_a_start_before_the_phase_epoch_waits_and_a_hold_stops_the_mission(short) -> None:
    ex = executive(short)
    first = short.mission.phases[0]
    decisions = []

    def step(t: float) -> None:
        if t == 0.0:
            d = ex.request_start()  # a start request long before the epoch: not yet
            decisions.append(d)
            assert not ex.start_pending  # armed, but not due
        if ex.phase == "executing" and not decisions[1:]:
            decisions.append(t)
            assert ex.hold("deactivated")  # the schedule must be cancelled

    fly(ex, short, first.t_final_s + 10 * STEP_S, step)
    assert not decisions[0].accepted and "starts at t=" in decisions[0].message
    assert first.t_start_s - PHASE_LEAD_S <= decisions[1] < first.t_start_s
    assert ex.phase == "holding" and not ex.outcomes  # held: no phase judged, none armed
    assert ex.status().message.startswith("phase 1/3 (canx45_ato1000_ato500): holding")
    # A new start replans the held phase from now (its epoch is past): no lead.
    t_now = ex.now_s
    d = ex.request_start()
    assert d.accepted and d.t0_s == pytest.approx(t_now)


def test_method_parameter_applies_to_every_phase(short) -> None:
    assert {t.spec.method for t in mission_tasks(short, "deputy1", "stm")} == {"stm"}
    ex = executive(short)
    assert ex.method == "stm_corrected"
    ex.method = "stm"  # the node's method parameter, set while idle
    assert {p.spec.method for p in ex.phases} == {"stm"} and ex.spec.method == "stm"


def test_a_hold_while_coasting_keeps_the_epoch_and_a_reactivation_replans_a_held_phase(
    short,
) -> None:
    plans = []
    inner = coast_planner()
    tasks = mission_tasks(short, "deputy1")
    ex = MissionExecutive(
        tasks[0].spec, planner=lambda *a: plans.append(inner(*a)) or plans[-1], phases=tasks
    )
    ex.start_pending = True
    log: dict[str, object] = {}

    def step(t: float) -> None:
        if t == 2 * STEP_S:  # coasting: the first epoch is at 1490 s
            assert not ex.hold("deactivated")  # nothing flies: nothing to cancel
            log["held"] = ex.status()
            ex.start_pending = True  # reactivated (autostart)
        if ex.phase == "executing" and "replanned_at" not in log:
            assert ex.hold("deactivated")  # a phase flying: its schedule is cancelled
            ex.start_pending = True  # reactivated: replanned from fresh states
            log["replanned_at"] = t

    fly(ex, short, short.t_final_s, step)
    held = log["held"]
    assert held.holding and held.level == "warn"
    assert "holding zero thrust: deactivated (coasting" in held.message
    phases = short.mission.phases
    assert log["replanned_at"] < phases[0].t_start_s  # so the epoch holds
    assert [o.t0_s for o in ex.outcomes] == pytest.approx([p.t_start_s for p in phases])
    assert all(o.met for o in ex.outcomes)
    assert len(plans) == 4  # the held phase was planned again, from states of its own time
    assert plans[1].t0_s == plans[0].t0_s and plans[1].chief0 is not plans[0].chief0


def test_a_node_started_mid_mission_skips_phases_whose_window_is_over(short) -> None:
    phases = short.mission.phases
    # Started (restarted) inside the second phase's window: the first is over.
    t0 = phases[1].t_start_s + STEP_S * 5.5
    ex = executive(short)
    ex.start_pending = True
    fly(ex, short, short.t_final_s, t0_s=t0)
    out = ex.outcomes
    assert [o.skipped for o in out] == [True, False, False]
    assert not out[0].met and out[0].t0_s != out[0].t0_s  # NaN: never planned
    assert out[1].t0_s == pytest.approx(t0) and out[1].met  # its epoch passed: from now
    assert out[2].t0_s == pytest.approx(phases[2].t_start_s) and out[2].met
    st = ex.status()
    assert "2 of 3 reconfigurations met their tolerances, 1 skipped" in st.message
    assert st.values["phase1.skipped"] is True and st.level == "warn"
