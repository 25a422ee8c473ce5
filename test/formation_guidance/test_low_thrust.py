"""Vadali 1999 low-thrust control (low_thrust.py): the control law's bounds, the shooting on
a small case, and the method through the continuous executive."""

from __future__ import annotations

import numpy as np
import prefetch
import pytest

from formation_guidance.low_thrust import (
    G0_MPS2,
    LowThrustConfig,
    example_problem,
    solve_low_thrust,
)


def test_config_gives_the_papers_peak_thrust():
    # Vadali 1999: P = 1 kW at Isp 1200 s is "a peak thrust magnitude of .085 N".
    cfg = LowThrustConfig()
    assert cfg.k / cfg.isp_min_s == pytest.approx(0.085, rel=0.01)
    assert cfg.accel_max_mps2() == pytest.approx(0.0011, rel=0.01)


@pytest.mark.parametrize("lam_m", [-1.0, -1e-3, -1e3, 0.5])
def test_control_law_stays_within_the_isp_bounds_and_opposes_lambda_v(lam_m):
    cfg = LowThrustConfig()
    rng = np.random.default_rng(1)
    for _ in range(50):
        lam_v = rng.normal(size=3) * 10 ** rng.uniform(-4, 1)
        u = cfg.control(lam_v, lam_m, 77.0)
        isp = 1 / np.linalg.norm(u)
        assert cfg.isp_min_s * (1 - 1e-12) <= isp <= cfg.isp_max_s * (1 + 1e-12)
        assert np.dot(u, lam_v) < 0 and np.allclose(
            np.cross(u, lam_v), 0, atol=1e-12 * abs(lam_v).max()
        )
        if lam_m > 0:  # Eq. 39: minimum Isp
            assert isp == pytest.approx(cfg.isp_min_s)
        else:  # Eq. 37 clipped to Eq. 32
            free = 2 * 77.0 * -lam_m / (G0_MPS2 * np.linalg.norm(lam_v))
            assert isp == pytest.approx(min(max(free, cfg.isp_min_s), cfg.isp_max_s))


# A tenth of the paper's disturbance (its t_f is the paper's) and 25 SLSQP iterations, solved
# once for the tests below, started early on a spare core (prefetch.py).
SMALL = example_problem(pos_m=10.0, vel_mps=0.01)
PREFETCH = {"small": [(solve_low_thrust, (SMALL, 25))]}


@pytest.fixture(scope="module")
def small(request):
    (solution,) = prefetch.results(request)
    return SMALL, solution


@pytest.mark.slow
def test_shooting_converges_on_a_small_case(small):
    p, s = small
    assert s.success and s.residual_km < 1e-3  # the six mean-element conditions within 1 m
    assert s.lam_m_final == pytest.approx(-1.0, abs=1e-4)  # Eq. 41
    # The arc flown again from its initial costates lands on the same end.
    y = p.fly(s.lam0, s.tf_s).y[:, -1]
    assert np.max(np.abs(p.lengths_km(p.mean_residual(y)))) < 1e-3
    assert 77.0 - y[12] == pytest.approx(s.fuel_kg, rel=1e-6)


@pytest.mark.slow
def test_solved_control_respects_isp_and_power_bounds(small):
    p, s = small
    cfg = p.config
    for t in np.linspace(0.0, s.tf_s, 101):
        y = s.arc.sol(t)
        u = s.control(t)
        isp = 1 / np.linalg.norm(u)
        assert cfg.isp_min_s * (1 - 1e-9) <= isp <= cfg.isp_max_s * (1 + 1e-9)
        # Power: thrust x exhaust speed / 2 = eps P exactly (Eqs 30-31 with |u| = 1 / Isp).
        thrust = np.linalg.norm(s.accel_eci_mps2(t)) * y[12]
        assert thrust * G0_MPS2 * isp / 2 == pytest.approx(cfg.efficiency * cfg.power_w, rel=1e-9)
    assert np.all(s.accel_eci_mps2(s.tf_s + 1.0) == 0.0)


def test_scenario_errors_name_the_key():
    from formation_guidance.continuous_guidance import ContinuousConfig
    from formation_guidance.errors import ScenarioError
    from formation_guidance.scenario import load_scenario

    sc = load_scenario("vadali_low_thrust_example")
    spec = sc.guidance_spec("deputy1")
    assert ContinuousConfig.from_spec(spec).low_thrust.mass_kg == 77.0
    import dataclasses

    bad = dataclasses.replace(spec, thruster=dataclasses.replace(spec.thruster, mass_kg=None))
    with pytest.raises(ScenarioError, match=r"thruster\.mass_kg"):
        ContinuousConfig.from_spec(bad)
    weak = dataclasses.replace(
        spec, thruster=dataclasses.replace(spec.thruster, accel_max_mps2=1e-4)
    )
    with pytest.raises(ScenarioError, match="accel_max_mps2"):
        ContinuousConfig.from_spec(weak)
    opts = dataclasses.replace(spec, options={**spec.options, "isp_min_s": 3000.0})
    with pytest.raises(ScenarioError, match="isp_min_s"):
        ContinuousConfig.from_spec(opts)


@pytest.mark.slow
def test_continuous_executive_commands_the_solved_arc_on_sim_time(small):
    """The method through the continuous executive: the arc's acceleration at the sim time
    since the arc's start, zero after t_f (the arc here is the small case's, solved once)."""
    from formation_guidance.continuous_guidance import (
        ContinuousConfig,
        ContinuousGuidanceExecutive,
    )
    from formation_guidance.scenario import load_scenario

    _, s = small
    spec = load_scenario("vadali_low_thrust_example").guidance_spec("deputy1")
    ex = ContinuousGuidanceExecutive(spec, ContinuousConfig.from_spec(spec))
    t0 = 100.0
    ex.low_thrust.solution, ex.low_thrust.t0_s = s, t0
    for tau in (0.0, 0.37 * s.tf_s, s.tf_s - 1.0, s.tf_s + 10.0):
        y = s.arc.sol(min(tau, s.tf_s))
        ex.on_state("chief", t0 + tau, y[0:6])
        ex.on_state("deputy1", t0 + tau, y[6:12])
        step = ex.step(t0 + tau)
        assert step.level == "ok"
        np.testing.assert_allclose(step.accel_eci_mps2, s.accel_eci_mps2(tau), rtol=1e-12)
        assert step.values["thrusting"] == (1.0 if tau <= s.tf_s else 0.0)
    assert np.all(step.accel_eci_mps2 == 0.0)
