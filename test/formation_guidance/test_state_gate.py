"""The one state gate (missing, non-finite, stale, same sim time), the one status and the one
tolerance check, as both executives use them."""

from __future__ import annotations

import numpy as np
import pytest

from formation_guidance.problem import tolerance_excess, within_tolerance
from formation_guidance.state_gate import SAME_TIME_S, StateGate, same_time

X = np.arange(6.0)


def test_missing_then_usable_then_stale() -> None:
    gate = StateGate(("chief", "deputy1"), stale_after_s=60.0)
    assert gate.problem(0.0) == "no state of chief received yet"
    assert not gate.on_state("other", 0.0, X)  # not gated: ignored
    gate.on_state("chief", 0.0, X)
    assert gate.missing() == "deputy1" and gate.synchronized() is None
    gate.on_state("deputy1", 0.0, X + 1)
    assert gate.problem(60.0) is None
    assert gate.problem(61.0) == "state of chief is stale (61.0 s old)"


def test_non_finite_is_a_problem_whatever_its_time() -> None:
    gate = StateGate(("chief", "deputy1"))
    gate.on_state("chief", 0.0, X)
    gate.on_state("deputy1", 0.0, np.full(6, np.nan))
    assert gate.problem(0.0) == "state of deputy1 is not finite"


def test_synchronized_within_same_time_only() -> None:
    gate = StateGate(("chief", "deputy1"))
    gate.on_state("chief", 10.0, X)
    gate.on_state("deputy1", 10.0 + SAME_TIME_S / 2, X + 1)
    t, states = gate.synchronized()
    assert t == 10.0 and np.array_equal(states, [X, X + 1])
    gate.on_state("deputy1", 10.0 + 2 * SAME_TIME_S, X + 1)
    assert gate.synchronized() is None
    # One nanosecond (a ROS Time's resolution) is the same instant; one sim step is not.
    assert same_time(10.0, 10.0 + 1e-9) and not same_time(10.0, 11.0)


@pytest.mark.parametrize(
    ("err", "met"),
    [
        ([2.5, -2.5, 0, 0.1, 0, -0.1], True),  # on the boundary: met
        ([2.6, 0, 0, 0, 0, 0], False),
        ([0, 0, 0, 0, 0.11, 0], False),
    ],
)
def test_one_tolerance_check_agrees_with_the_optimisers_excess(err, met) -> None:
    assert within_tolerance(np.array(err), 2.5, 0.1) is met
    assert bool(tolerance_excess(np.array(err), 2.5, 0.1)[0] <= 0) is met


def test_executives_report_holding_as_a_field_not_from_text() -> None:
    from formation_guidance.continuous_guidance import (
        ContinuousConfig,
        ContinuousGuidanceExecutive,
    )
    from formation_guidance.impulsive_executive import GuidanceExecutive
    from formation_guidance.scenario import load_scenario

    sc = load_scenario("sengupta_lowe_pco1000_pco2000_a0_j2j6")
    spec = sc.guidance_spec("deputy1")
    ex = ContinuousGuidanceExecutive(spec, ContinuousConfig.from_spec(spec))
    out = ex.step(0.0)
    assert out.status.holding and out.status.stage == "holding"
    imp = GuidanceExecutive(load_scenario("canx45_ato1000_ato500").guidance_spec("deputy1"))
    imp.on_clock(0.0)
    imp.on_state("chief", 0.0, np.full(6, np.nan))
    imp.on_state("deputy1", 0.0, X)
    s = imp.status()
    assert s.holding and s.stage == "idle" and s.values["stage"] == "idle"
