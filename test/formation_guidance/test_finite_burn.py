"""Finite-burn targeting (finite_burn) as stm_corrected's fallback, multi-burn plans and the
honest refusal of `formation plan`; every plan is re-flown, not trusted on its prediction."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import yaml

from formation_guidance import cli
from formation_guidance.errors import PlanningError
from formation_guidance.finite_burn import (
    burns_at,
    fit_centres,
    fits,
    impulses_min_norm,
    spread_centres,
    target_burns,
)
from formation_guidance.planning import PLAN_INTEGRATOR, plan_maneuver
from formation_guidance.scenario import load_scenario
from formation_guidance.stm_corrected import optimize_corrected
from formation_guidance.two_impulse import TwoImpulseProblem
from formation_sim.offline import simulate_scenario

# An ordinary case of the issue-10 envelope (drawn during the targeting work, kept inline):
# PCO 458 m -> ATO -87 m, e = 0.010, 8.9e-4 m/s^2; the impulsive correction fails on it.
PCO_ATO = {
    "name": "env002",
    "chief": {"a_m": 7204398.75, "e": 0.01034605, "i_deg": 122.156779, "raan_deg": 55.593025,
              "argp_deg": 89.919187, "M_deg": 313.161929},
    "deputies": [{
        "name": "deputy1",
        "initial": {"type": "pco", "radius_m": 457.925965, "phase_deg": 94.3139},
        "target": {"type": "ato", "separation_m": -86.764414},
        "thruster": {"accel_max_mps2": 0.00088693326},
    }],
    "maneuver": {"method": "stm_corrected", "periods": 1.074237, "pos_tol_m": 2.5,
                 "vel_tol_mps": 0.1},
    "gravity": {"zonals": [2, 3, 4, 5, 6]},
}  # fmt: skip


def _swap(a_m: float, accel: float) -> dict:
    """ATO +2 km -> ATO -2 km in one orbit: 0.47 m/s at least (HCW, impulses at the ends)."""
    return {
        "name": "swap",
        "chief": {"a_m": a_m, "e": 0.001, "i_deg": 97.4},
        "deputies": [{
            "name": "deputy1",
            "initial": {"type": "ato", "separation_m": 2000.0},
            "target": {"type": "ato", "separation_m": -2000.0},
            "thruster": {"accel_max_mps2": accel},
        }],
        "maneuver": {"method": "stm_corrected", "periods": 1.0},
        "gravity": {"zonals": [2, 3, 4, 5, 6]},
    }  # fmt: skip


def _problem(data: dict) -> tuple[TwoImpulseProblem, object]:
    sc = load_scenario(data)
    x = sc.initial_states()
    return TwoImpulseProblem.from_spec(sc.guidance_spec("deputy1"), x[0], x[1]), sc


def _reflown_errors(sc, plan) -> np.ndarray:
    e = simulate_scenario(sc, [plan])["errors_vs_target"]["deputy1"]
    return np.r_[e["pos_err_m"], e["vel_err_mps"]]


def test_targeting_plans_where_the_impulsive_correction_fails():
    problem, sc = _problem(PCO_ATO)
    with pytest.raises(PlanningError):
        optimize_corrected(problem)
    spec = sc.guidance_spec("deputy1")
    x = sc.initial_states()
    plan = plan_maneuver(spec, x[0], x[1])
    info = plan.extra["targeting"]
    assert plan.method == "stm_corrected" and info["kind"] == "finite_burn"
    assert info["burns"] == len(plan.burns) == 2 and not info["multi_burn"]
    assert "impulsive_correction" in info
    err = _reflown_errors(sc, plan)
    assert spec.meets(err) and np.linalg.norm(err[:3]) < 0.01
    # The burns are what the plan JSON promises: inside the window, in order, at full thrust.
    assert fits(problem, plan.burns)
    for b in plan.burns:
        assert np.linalg.norm(b.accel_eci_mps2) == pytest.approx(spec.accel_max_mps2)
    # It costs a little more than the impulsive optimum (0.532 m/s in the HCW model).
    assert 0.5 < plan.predicted.dv_total_mps < 0.6


def test_targeting_solves_a_multi_burn_plan():
    # Four burns spread over the orbit, solved by the minimum-norm Newton (12 unknowns, six
    # constraints) on the nonlinear model, then re-flown with the plan integrator.
    problem, _ = _problem(_swap(6878137.0, 1e-3))
    centres, weights = fit_centres(problem, spread_centres(problem, 4))
    u = impulses_min_norm(problem, centres, weights)
    T = np.linalg.norm(u, axis=1) / problem.accel_max_mps2
    C = problem.dcms(centres - 0.5 * T)
    sol = target_burns(problem, centres, np.einsum("kji,kj->ki", C, u))
    assert len(sol.burns) == 4 and fits(problem, sol.burns)
    ev = problem.evaluate([sol.burns], PLAN_INTEGRATOR)[0]
    assert ev.meets(problem.pos_tol_m, problem.vel_tol_mps) and ev.Ex_m < 0.01
    # Every iteration flies the trial and its 12 perturbations in one ensemble.
    assert sol.propagations % 13 == 0


def test_refusal_states_the_physics_in_numbers():
    # 0.47 m/s at 1e-4 m/s^2 is 4700 s of thrust in a 5677 s window.
    problem, sc = _problem(_swap(6878137.0, 1e-4))
    x = sc.initial_states()
    with pytest.raises(PlanningError) as exc:
        plan_maneuver(sc.guidance_spec("deputy1"), x[0], x[1])
    msg = str(exc.value)
    m = re.match(
        r"needs about ([\d.]+) m/s: (\d+) s of thrust at ([\d.e-]+) m/s\^2, (\d+)% of the "
        r"(\d+) s window; no finite-burn plan from (\d+) starts met the tolerances inside the "
        r"window; lengthen the window or use lyapunov$",
        msg,
    )
    assert m, msg
    dv, t_on, accel, pct, window, starts = map(float, m.groups())
    assert starts >= 2  # refused only after the solver failed from several starts
    assert dv == pytest.approx(0.47, abs=0.005) and accel == 1e-4
    assert window == pytest.approx(problem.duration_s, abs=1)
    assert t_on == pytest.approx(dv / accel, rel=0.02) and pct == pytest.approx(83, abs=1)


def test_cli_plan_refusal_exits_2_with_one_line_and_no_plan(tmp_path, capsys):
    path = tmp_path / "swap.yaml"
    path.write_text(yaml.safe_dump(_swap(6878137.0, 1e-4)))
    out = tmp_path / "plan.json"
    assert cli.main(["plan", str(path), "-o", str(out)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: needs about 0.47 m/s")
    assert not out.exists() and captured.out == ""


def test_cli_plan_writes_the_finite_burn_plan(tmp_path):
    path = tmp_path / "env002.yaml"
    path.write_text(yaml.safe_dump(PCO_ATO))
    out = tmp_path / "plan.json"
    assert cli.main(["plan", str(path), "-o", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["extra"]["targeting"]["kind"] == "finite_burn" and len(d["burns"]) == 2


def test_a_burn_held_in_lvlh_is_back_to_back_eci_segments_along_it():
    problem, _ = _problem(_swap(6878137.0, 1e-3))
    dv = np.array([[0.0, 0.5, 0.0]])  # 500 s along-track, held in LVLH
    centre = problem.t0_s + 1000.0
    burns = burns_at(problem, np.array([centre]), dv, np.array([8]))
    assert len(burns) == 8 and fits(problem, burns)
    assert burns[0].t_start_s == pytest.approx(centre - 250.0)
    assert burns[-1].t_end_s == pytest.approx(centre + 250.0)
    assert sum(b.dv_mps for b in burns) == pytest.approx(0.5)
    C = problem.dcms([b.t_start_s for b in burns])
    for b, Ck in zip(burns, C, strict=True):
        # Each segment points along-track in the chief's LVLH at its own start.
        np.testing.assert_allclose(Ck @ b.accel_eci_mps2, [0.0, 1e-3, 0.0], atol=1e-15)


def test_a_costly_impulsive_plan_gives_way_to_a_cheaper_finite_burn_plan():
    # An e <= 0.1 envelope case (kept inline): the corrected impulses meet the
    # tolerances at 0.0985 m/s, 2.6 x the impulsive optimum; the targeting finds 0.0715.
    # Full-precision inputs: the corrected re-optimisation is sensitive to them.
    data = {
        "name": "env048",
        "chief": {"a_m": 7418227.412380717, "e": 0.030480515396490892,
                  "i_deg": 178.70187324415434, "raan_deg": 53.27140509818631,
                  "argp_deg": 207.48199871738484, "M_deg": 253.320272549465},
        "deputies": [{
            "name": "deputy1",
            "initial": {"type": "ato", "separation_m": -55.16465652716427},
            "target": {"type": "ato", "separation_m": -378.81613930200285},
            "thruster": {"accel_max_mps2": 0.0031841477847102846},
        }],
        "maneuver": {"method": "stm_corrected", "periods": 1.0512633114372003, "pos_tol_m": 2.5,
                     "vel_tol_mps": 0.1},
        "gravity": {"zonals": [2, 3, 4, 5, 6]},
    }  # fmt: skip
    sc = load_scenario(data)
    x = sc.initial_states()
    spec = sc.guidance_spec("deputy1")
    plan = plan_maneuver(spec, x[0], x[1])
    why = plan.extra["targeting"]["impulsive_correction"]
    assert re.fullmatch(r"the corrected impulses cost [\d.]+ times the impulsive optimum", why)
    assert plan.predicted.dv_total_mps < 0.08
    assert spec.meets(_reflown_errors(sc, plan))
