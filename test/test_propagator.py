"""The propagator: integrators against each other, ensemble against single cases, exact
burns, conservation laws, J2 secular rates (Vadali 1999 Eqs 1-2), non-finite states."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_guidance.elements import OrbitalElements, eci_from_elements, elements_from_eci
from formation_guidance.errors import PropagationError
from formation_guidance.gravity import GravityModel, gravity_accel, zonal_potential
from formation_guidance.scenario import load_scenario
from formation_sim.propagator import (
    Burn,
    IntegratorSettings,
    propagate,
    propagate_ensemble,
)

SCIPY_TIGHT = IntegratorSettings(method="scipy_dop853", rtol=1e-13, atol=1e-8)
BURNS = (
    Burn(1, 4.35, 51.57, (4e-4, 6e-4, 3e-4)),
    Burn(1, 4768.73, 51.54, (-5e-4, 2e-4, -6e-4)),
)


@pytest.fixture(scope="module")
def canx():
    sc = load_scenario("canx45_ato1000_ato500")
    return sc, sc.initial_states(), sc.period_s


def _state(a_m: float, e: float, i_deg: float, mu: float = 3.986004418e14) -> np.ndarray:
    r, v = eci_from_elements(OrbitalElements(a_m, e, math.radians(i_deg), 0.3, 0.5, 0.1), mu)
    return np.concatenate([r, v])


def test_gravity_table_is_the_gradient_of_the_legendre_potential() -> None:
    model = GravityModel()
    rng = np.random.default_rng(3)
    r = rng.normal(size=(20, 3))
    r *= (rng.uniform(6.6e6, 8e6, 20) / np.linalg.norm(r, axis=1))[:, None]
    h = 1.0
    grad = np.empty_like(r)
    for k in range(3):
        dr = np.zeros(3)
        dr[k] = h
        grad[:, k] = (zonal_potential(r + dr, model) - zonal_potential(r - dr, model)) / (2 * h)
    acc = gravity_accel(r, model)
    assert np.abs(acc - grad).max() < 1e-8 * np.abs(acc).max()


@pytest.mark.parametrize("method", ["picard", "dop853"])
def test_integrators_agree_with_scipy_dop853(canx, method: str) -> None:
    sc, y0, period = canx
    ref = propagate(y0, 0.0, period, sc.gravity, BURNS, SCIPY_TIGHT).final
    settings = IntegratorSettings(method=method, rtol=1e-13, atol=1e-8)
    got = propagate(y0, 0.0, period, sc.gravity, BURNS, settings).final
    # scipy at rtol 1e-13 is itself ~2e-6 m off an extended-precision reference.
    assert np.abs(got[:, :3] - ref[:, :3]).max() < 1e-5
    assert np.abs(got[:, 3:] - ref[:, 3:]).max() < 1e-8


def test_rk4_exact_segments_beat_quantised_switching(canx) -> None:
    sc, y0, period = canx
    t1 = 600.0
    ref = propagate(y0, 0.0, t1, sc.gravity, BURNS).final
    exact = propagate(y0, 0.0, t1, sc.gravity, BURNS, IntegratorSettings("rk4", step_s=1.0))
    quant = propagate(
        y0, 0.0, t1, sc.gravity, BURNS, IntegratorSettings("rk4_quantised", step_s=1.0)
    )
    err_exact = np.abs(exact.final[:, :3] - ref[:, :3]).max()
    err_quant = np.abs(quant.final[:, :3] - ref[:, :3]).max()
    assert err_exact < 1e-5
    # Burn 1 starts 0.35 s early and ends 0.92 s early: a dv error of ~5e-4 m/s.
    assert err_quant > 100 * err_exact


def test_t_eval_samples_match_separate_runs(canx) -> None:
    sc, y0, period = canx
    times = np.array([0.0, 30.0, 1000.0, 3000.0])
    traj = propagate(y0, 0.0, 3000.0, sc.gravity, BURNS, t_eval=times)
    for t, s in zip(times[1:], traj.states[1:], strict=True):
        alone = propagate(y0, 0.0, t, sc.gravity, BURNS).final
        assert np.abs(s[:, :3] - alone[:, :3]).max() < 1e-6
    assert np.array_equal(traj.states[0], y0)


def test_ensemble_agrees_with_single_cases(canx) -> None:
    sc, y0, period = canx
    rng = np.random.default_rng(7)
    cases = [
        [
            Burn(1, rng.uniform(0, 500), rng.uniform(5, 60), tuple(rng.uniform(-5e-4, 5e-4, 3))),
            Burn(
                1, rng.uniform(3000, 5000), rng.uniform(5, 60), tuple(rng.uniform(-5e-4, 5e-4, 3))
            ),
        ]
        for _ in range(12)
    ]
    cases.append([])  # a coast among burning cases
    y0s = np.repeat(y0[None], len(cases), axis=0)
    got = propagate_ensemble(y0s, 0.0, period, sc.gravity, cases)
    for m, burns in enumerate(cases):
        single = propagate(y0, 0.0, period, sc.gravity, burns).final
        assert np.abs(got[m, :, :3] - single[:, :3]).max() < 1e-3


def test_burn_dv_is_accel_times_duration() -> None:
    # Gravity made negligible (mu = 1) so only the burn changes the velocity.
    model = GravityModel(mu=1.0, zonals={})
    y0 = np.array([[7e6, 0, 0, 0, 7.5e3, 0]])
    burn = Burn(0, 3.3, 47.25, (3e-4, -2e-4, 5e-4))
    for settings in (IntegratorSettings(), IntegratorSettings("dop853")):
        y1 = propagate(y0, 0.0, 100.0, model, [burn], settings).final
        dv = y1[0, 3:] - y0[0, 3:]
        assert np.allclose(dv, np.array(burn.accel_eci_mps2) * burn.duration_s, rtol=1e-9)
        assert np.linalg.norm(dv) == pytest.approx(burn.dv_mps, rel=1e-9)


@pytest.mark.parametrize("degrees", [(2,), (2, 3, 4, 5, 6)])
def test_energy_and_hz_are_conserved_without_thrust(degrees) -> None:
    model = GravityModel.with_degrees(degrees)
    y0 = _state(7.0e6, 0.05, 63.0, model.mu)
    times = np.linspace(0.0, 5 * 2 * np.pi * np.sqrt(7e6**3 / model.mu), 11)
    traj = propagate(y0, 0.0, times[-1], model, t_eval=times)
    s = traj.states[:, 0]
    energy = 0.5 * np.sum(s[:, 3:] ** 2, axis=1) - zonal_potential(s[:, :3], model)
    hz = s[:, 0] * s[:, 4] - s[:, 1] * s[:, 3]
    assert np.abs(energy / energy[0] - 1).max() < 1e-12
    assert np.abs(hz / hz[0] - 1).max() < 1e-12
    # The J2 field is not spherical: |h| itself is not conserved (this would catch a test
    # that cannot fail because nothing moves).
    h = np.linalg.norm(np.cross(s[:, :3], s[:, 3:]), axis=1)
    assert np.abs(h / h[0] - 1).max() > 1e-6


@pytest.mark.slow
@pytest.mark.parametrize(("e", "i_deg"), [(0.025, 97.6), (0.05, 45.0)])
def test_j2_secular_rates_match_vadali_eqs_1_2(e: float, i_deg: float) -> None:
    """Slopes of osculating RAAN and argp, linear fit over 30 days, vs Vadali 1999 Eqs 1-2
    evaluated with the time-averaged osculating a, e, i (a proxy for the mean elements)."""
    model = GravityModel.with_degrees((2,))
    a = model.re_m + 600e3
    y0 = _state(a, e, i_deg, model.mu)
    days = 30.0
    times = np.linspace(0.0, days * 86400.0, 3001)
    traj = propagate(y0, 0.0, times[-1], model, t_eval=times)
    els = [elements_from_eci(s[0, :3], s[0, 3:], model.mu) for s in traj.states]
    raan = np.unwrap([el.raan_rad for el in els])
    argp = np.unwrap([el.argp_rad for el in els])
    a_m = np.mean([el.a_m for el in els])
    e_m = np.mean([el.e for el in els])
    i_m = np.mean([el.i_rad for el in els])
    n = math.sqrt(model.mu / a_m**3)
    k = model.zonals[2] * (model.re_m / (a_m * (1 - e_m**2))) ** 2 * n
    raan_rate = -1.5 * k * math.cos(i_m)  # Eq. 1
    argp_rate = 0.75 * k * (5 * math.cos(i_m) ** 2 - 1)  # Eq. 2
    assert np.polyfit(times, raan, 1)[0] == pytest.approx(raan_rate, rel=0.01)
    assert np.polyfit(times, argp, 1)[0] == pytest.approx(argp_rate, rel=0.01)


def test_non_finite_states_raise() -> None:
    model = GravityModel()
    with pytest.raises(PropagationError, match="not finite"):
        propagate(np.array([7e6, 0, np.nan, 0, 7.5e3, 0]), 0.0, 10.0, model)
    # Straight down through the centre: r -> 0 must raise, not hang or return garbage.
    falling = np.array([7e6, 0, 0, -7.5e3, 0, 0])
    for settings in (IntegratorSettings(), IntegratorSettings("dop853")):
        with pytest.raises(PropagationError):
            propagate(falling, 0.0, 2000.0, model, settings=settings)
