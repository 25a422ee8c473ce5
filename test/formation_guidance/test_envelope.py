"""The guidance envelope (docs/envelope.md): the seeded generator, and 24 low-e cases planned
with the default method and flown again in the truth model (issue 10, item 1).

Each case must meet its tolerances in the re-simulation or be refused with a message that
names the physics; the Targets' success rate (>= 95% of low-e cases) is checked separately.
"""

from __future__ import annotations

import math

import numpy as np
import prefetch
import pytest

from formation_guidance.constants import R_EARTH
from formation_guidance.envelope import (
    A_RANGE_M,
    ACCEL_RANGE_MPS2,
    CATEGORIES,
    DEFAULT_METHOD,
    E_RANGES,
    KINDS,
    MIN_PERIGEE_ALT_M,
    PERIODS_RANGE,
    SIZE_RANGE_M,
    case_kind,
    envelope_case,
    envelope_scenarios,
    impulsive_dv_reference,
    names_physical_reason,
)
from formation_guidance.scenario import load_scenario
from formation_guidance.two_impulse import TwoImpulseProblem
from formation_sim.envelope import CaseResult, run_case

SEED = 2026
CASES = 24
TARGET_RATE = 0.95  # issue 10 Targets: low-e cases planned within tolerances


def test_generator_is_deterministic_for_a_seed() -> None:
    for category in CATEGORIES:
        assert envelope_scenarios(8, SEED, category) == envelope_scenarios(8, SEED, category)
        assert envelope_scenarios(8, SEED, category) != envelope_scenarios(8, SEED + 1, category)
    # Case k has its own stream: a short run is the start of a long one.
    assert envelope_scenarios(5, SEED)[:5] == envelope_scenarios(12, SEED)[:5]
    assert envelope_scenarios(4, SEED, "low_e") != envelope_scenarios(4, SEED, "high_e")


def test_generator_rejects_unknown_category_and_kind() -> None:
    with pytest.raises(ValueError, match="category"):
        envelope_case(SEED, "mid_e", 0)
    with pytest.raises(ValueError, match="kind"):
        envelope_case(SEED, "low_e", 0, "pco_spin")


@pytest.mark.parametrize("category", CATEGORIES)
def test_every_generated_scenario_loads_inside_the_envelope(category: str) -> None:
    mappings = envelope_scenarios(60, SEED, category)
    assert [case_kind(m) for m in mappings[:6]] == list(KINDS)
    assert len({m["name"] for m in mappings}) == len(mappings)
    for m in mappings:
        sc = load_scenario(m)
        el = sc.chief_elements
        assert A_RANGE_M[0] <= el.a_m <= A_RANGE_M[1]
        assert E_RANGES[category][0] <= el.e <= E_RANGES[category][1]
        assert el.a_m * (1 - el.e) - R_EARTH >= MIN_PERIGEE_ALT_M - 1e-6
        d = sc.deputies[0]
        assert ACCEL_RANGE_MPS2[0] <= d.thruster.accel_max_mps2 <= ACCEL_RANGE_MPS2[1]
        assert PERIODS_RANGE[0] <= sc.maneuver.periods <= PERIODS_RANGE[1]
        assert sc.maneuver.method == DEFAULT_METHOD
        assert sc.gravity.zonals.keys() == {2, 3, 4, 5, 6}
        for f in (d.initial, d.target):
            size = f.params.get("separation_m", f.params.get("radius_m"))
            assert SIZE_RANGE_M[0] <= abs(size) <= SIZE_RANGE_M[1]
        kind = case_kind(m)
        a0, a1 = (abs(f.params.get("separation_m", f.params.get("radius_m"))) for f in
                  (d.initial, d.target))  # fmt: skip
        if kind.endswith("_grow") or kind == "ato_to_pco":
            assert a1 >= a0
        if kind.endswith("_shrink") or kind == "pco_to_ato":
            assert a1 <= a0
        if kind.startswith("ato_") and kind != "ato_to_pco":
            assert math.copysign(1, d.initial.params["separation_m"]) == math.copysign(
                1, d.target.params["separation_m"]
            )  # the same side: no crossing through the chief
    # Angles and inclination are spread over their whole ranges.
    incl = [m["chief"]["i_deg"] for m in mappings]
    assert min(incl) < 30 and max(incl) > 150


def test_refusal_messages_are_judged_by_their_physics() -> None:
    assert names_physical_reason(
        "needs about 1.9 m/s: 2200 s of thrust at 8.5e-4 m/s^2, 50% of the 4391 s window; "
        "lengthen the window or use lyapunov"
    )
    assert names_physical_reason("the window of 2400 s is too short: the burns need 2600 s")
    assert names_physical_reason(
        "chief and deputy1 would come within 8.50 m of each other at t = 812.0 s, inside "
        "maneuver.keep_out_m = 10 m"
    )
    for message in (
        "the corrected re-optimisation found no converged solution",
        "no valid impulse timing in the linear model",
        "[B1 B2] is singular at t = (7400.713555192575, 7400.713555768714)",
        "needs more thrust",  # no numbers
        "the optimiser stopped after 40 iterations",  # numbers, but nothing physical
    ):
        assert not names_physical_reason(message), message


def test_impulsive_reference_of_an_along_track_shift() -> None:
    # One orbit, 1000 m -> 500 m ATO: two tangential impulses at t0 and tf, each dy n / (6 pi)
    # (HCW secular drift -3 t dv_y), are a feasible pair, so the optimum is at most their sum;
    # radial components buy only a little (that pair is the baseline of Eyer & Damaren 2009
    # Table 3, 0.0559 m/s).
    sc = load_scenario("canx45_ato1000_ato500")
    x0 = sc.initial_states()
    p = TwoImpulseProblem.from_spec(sc.guidance_spec("deputy1"), x0[0], x0[1])
    tangential = 500.0 * p.n / (3.0 * math.pi)
    ref = impulsive_dv_reference(p)
    assert 0.99 * tangential <= ref <= tangential


# Planned and re-flown once for the tests below, started early on a spare core (prefetch.py).
PREFETCH = {
    "low_e_results": [(run_case, (envelope_case(SEED, "low_e", k),)) for k in range(CASES)]
}


@pytest.fixture(scope="module")
def low_e_results(request: pytest.FixtureRequest) -> list[CaseResult]:
    return prefetch.results(request)


@pytest.mark.slow
@pytest.mark.parametrize("k", range(CASES))
def test_low_e_case_meets_tolerances_or_is_refused_for_a_physical_reason(
    k: int, low_e_results: list[CaseResult]
) -> None:
    r = low_e_results[k]
    assert r.ok, (
        f"{r.name} (accel {r.accel_mps2:.2e} m/s^2, {r.periods:.2f} orbits, impulsive dv "
        f"{r.dv_ref_mps:.3f} m/s): {r.outcome}: {r.message}"
    )
    if r.outcome == "met":
        assert r.pos_err_m <= 2.5 and r.vel_err_mps <= 0.1
        assert np.isfinite(r.dv_mps) and r.dv_mps > 0.0


@pytest.mark.slow
def test_low_e_success_rate_meets_the_target(low_e_results: list[CaseResult]) -> None:
    results = low_e_results
    met = sum(r.outcome == "met" for r in results)
    assert met / CASES >= TARGET_RATE, f"{met} of {CASES} met: " + ", ".join(
        f"{r.kind}:{r.outcome}" for r in results if r.outcome != "met"
    )
