"""The propagator: integrators against each other, ensemble against single cases, exact
burns, conservation laws, J2 secular rates (Vadali 1999 Eqs 1-2), non-finite states."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from formation_guidance.elements import OrbitalElements, eci_from_elements, elements_from_eci
from formation_guidance.errors import PropagationError
from formation_guidance.gravity import GravityModel, gravity_accel, zonal_potential
from formation_guidance.mean_elements import mean_elements_from_eci
from formation_guidance.propagator import (
    METHODS,
    Burn,
    IntegratorSettings,
    extended_precision_available,
    propagate,
    propagate_ensemble,
    propagate_reference,
)
from formation_guidance.scenario import load_scenario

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


@pytest.fixture(scope="module")
def extended_reference(canx):
    if not extended_precision_available():
        pytest.skip("numpy longdouble is float64 here: no extended-precision reference")
    sc, y0, period = canx
    return propagate_reference(y0, 0.0, period, sc.gravity, BURNS)


def test_default_integrator_meets_1e6_m_against_extended_precision(canx, extended_reference):
    """Issue 3 item 1: one orbit, two finite burns, J2-J6, within 1e-6 m of a tight reference."""
    sc, y0, period = canx
    got = propagate(y0, 0.0, period, sc.gravity, BURNS)
    assert got.info["integrator"].startswith("Chebyshev-Picard")
    assert np.abs(got.final[:, :3] - extended_reference[:, :3]).max() < 1e-6
    assert np.abs(got.final[:, 3:] - extended_reference[:, 3:]).max() < 1e-9
    # The burns matter: without them the deputy ends kilometres away.
    coast = propagate(y0, 0.0, period, sc.gravity).final
    assert np.abs(coast[1, :3] - extended_reference[1, :3]).max() > 100.0


@pytest.mark.parametrize("method", ["dop853", "scipy_dop853"])
def test_float64_dop853_agrees_to_its_round_off(canx, extended_reference, method: str) -> None:
    sc, y0, period = canx
    settings = IntegratorSettings(method=method, rtol=1e-13, atol=1e-8)
    got = propagate(y0, 0.0, period, sc.gravity, BURNS, settings).final
    # Observed 2.2e-6 m for both: float64 round-off accumulated over ~1000 steps.
    assert np.abs(got[:, :3] - extended_reference[:, :3]).max() < 1e-5
    assert np.abs(got[:, 3:] - extended_reference[:, 3:]).max() < 1e-8


@pytest.mark.parametrize("e", [0.3, 0.8])
def test_picard_on_eccentric_orbits(e: float) -> None:
    """Arcs are halved where the acceleration series is not resolved (near perigee)."""
    model = GravityModel()
    a = (model.re_m + 500e3) / (1 - e)
    y0 = _state(a, e, 63.0, model.mu)
    period = 2 * np.pi * np.sqrt(a**3 / model.mu)
    ref = propagate(y0, 0.0, period, model, settings=SCIPY_TIGHT).final
    got = propagate(y0, 0.0, period, model)
    # Relative to the orbit size; scipy's own round-off is ~1e-12 of it.
    assert np.abs(got.final[0, :3] - ref[0, :3]).max() < 1e-10 * a
    assert got.info["rhs_calls"] > 0


def test_picard_on_random_orbits_with_burns() -> None:
    """Seeded sample of orbits (e < 0.5, any inclination, 300-2000 km perigee), 2 spacecraft,
    a burn each, 1.5 periods: Picard vs scipy DOP853 at rtol 1e-13."""
    model = GravityModel()
    rng = np.random.default_rng(11)
    for _ in range(6):
        e = rng.uniform(0.0, 0.5)
        a = (model.re_m + rng.uniform(300e3, 2000e3)) / (1 - e)
        y0 = np.array([_state(a, e, rng.uniform(0, 180), model.mu) for _ in range(2)])
        y0[1, 3:] += rng.normal(size=3)
        period = 2 * np.pi * np.sqrt(a**3 / model.mu)
        burns = [
            Burn(k, rng.uniform(0, period), rng.uniform(1, 100), tuple(rng.normal(size=3) * 1e-3))
            for k in range(2)
        ]
        ref = propagate(y0, 0.0, 1.5 * period, model, burns, SCIPY_TIGHT).final
        got = propagate(y0, 0.0, 1.5 * period, model, burns).final
        assert np.abs(got[:, :3] - ref[:, :3]).max() < 1e-10 * a, (e, a)


def test_rk4_exact_segments_beat_quantised_switching(canx) -> None:
    sc, y0, _ = canx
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
    sc, y0, _ = canx
    times = np.array([0.0, 30.0, 1000.0, 3000.0])
    traj = propagate(y0, 0.0, 3000.0, sc.gravity, BURNS, t_eval=times)
    for t, s in zip(times[1:], traj.states[1:], strict=True):
        alone = propagate(y0, 0.0, t, sc.gravity, BURNS).final
        assert np.abs(s[:, :3] - alone[:, :3]).max() < 1e-6
    assert np.array_equal(traj.states[0], y0)


@pytest.mark.parametrize("method", [None, "picard"])
def test_ensemble_agrees_with_single_cases(canx, method) -> None:
    """Issue 3 item 2: each case of one vectorised call within 1e-3 m of ``propagate``."""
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
    cases.append([Burn(0, 100.0, 30.0, (1e-4, 0.0, 0.0)), Burn(1, 100.0, 0.0, (1.0, 0, 0))])
    y0s = np.repeat(y0[None], len(cases), axis=0)
    y0s[-1, 1, :3] += 10.0  # cases need not share initial states
    settings = None if method is None else IntegratorSettings(method)
    got = propagate_ensemble(y0s, 0.0, period, sc.gravity, cases, settings)
    assert got.shape == (len(cases), 2, 6)
    for m, burns in enumerate(cases):
        single = propagate(y0s[m], 0.0, period, sc.gravity, burns).final
        assert np.abs(got[m, :, :3] - single[:, :3]).max() < 1e-3
        assert np.abs(got[m, :, 3:] - single[:, 3:]).max() < 1e-6
    # The cases really differ (the check above is not vacuous).
    assert np.ptp(got[:, 1, 0]) > 100.0
    shared = propagate_ensemble(y0, 0.0, period, sc.gravity, cases[:2], settings)
    np.testing.assert_allclose(shared[:, :, :3], got[:2, :, :3], rtol=0, atol=1e-6)


def test_ensemble_input_errors(canx) -> None:
    sc, y0, _ = canx
    with pytest.raises(PropagationError, match="burn lists"):
        propagate_ensemble(np.repeat(y0[None], 3, axis=0), 0.0, 10.0, sc.gravity, [[], []])
    with pytest.raises(PropagationError, match="states0"):
        propagate_ensemble(np.zeros((2, 2, 5)), 0.0, 10.0, sc.gravity, [[], []])


@pytest.mark.parametrize("method", ["picard", "dop853", "scipy_dop853", "rk4"])
def test_burn_dv_is_accel_times_duration(method: str) -> None:
    # Gravity made negligible (mu = 1) so only the burn changes the velocity.
    model = GravityModel(mu=1.0, zonals={})
    y0 = np.array([[7e6, 0, 0, 0, 7.5e3, 0]])
    burn = Burn(0, 3.3, 47.25, (3e-4, -2e-4, 5e-4))
    for settings in (IntegratorSettings(method, rtol=1e-12, atol=1e-6),):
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


@pytest.mark.parametrize(("e", "i_deg"), [(0.025, 97.6), (0.05, 45.0)])
def test_j2_secular_rates_match_vadali_eqs_1_2(e: float, i_deg: float) -> None:
    """Issue 3 item 7: slopes of the osculating RAAN and argp from a 30-day J2-only run
    (linear fit, which averages the short-period terms) vs Vadali 1999 Eqs 1-2 with the
    Brouwer mean a, e, i of the run. A looser rtol suffices: the rates need ~1e-4 relative."""
    model = GravityModel.with_degrees((2,))
    a = model.re_m + 600e3
    y0 = _state(a, e, i_deg, model.mu)
    times = np.linspace(0.0, 30 * 86400.0, 1441)  # every 30 min
    traj = propagate(
        y0, 0.0, times[-1], model, settings=IntegratorSettings(rtol=1e-9), t_eval=times
    )
    osc = [elements_from_eci(s[0, :3], s[0, 3:], model.mu) for s in traj.states]
    mean = [
        mean_elements_from_eci(s[0, :3], s[0, 3:], model.mu, model.zonals[2], model.re_m)
        for s in traj.states
    ]
    raan = np.unwrap([el.raan_rad for el in osc])
    argp = np.unwrap([el.argp_rad for el in osc])
    a_m = np.mean([el.a_m for el in mean])
    e_m = np.mean([el.e for el in mean])
    i_m = np.mean([el.i_rad for el in mean])
    n = math.sqrt(model.mu / a_m**3)
    k = model.zonals[2] * (model.re_m / (a_m * (1 - e_m**2))) ** 2 * n
    raan_rate = -1.5 * k * math.cos(i_m)  # Eq. 1
    argp_rate = 0.75 * k * (5 * math.cos(i_m) ** 2 - 1)  # Eq. 2
    assert np.polyfit(times, raan, 1)[0] == pytest.approx(raan_rate, rel=0.01)
    assert np.polyfit(times, argp, 1)[0] == pytest.approx(argp_rate, rel=0.01)
    # Not vacuous: over 30 days the node moves by degrees.
    assert abs(raan[-1] - raan[0]) > math.radians(5)


@pytest.mark.parametrize("method", METHODS)
def test_non_finite_and_singular_states_raise_naming_spacecraft_and_time(method: str) -> None:
    model = GravityModel()
    settings = IntegratorSettings(method, step_s=1.0)
    ok = _state(7.0e6, 0.01, 50.0, model.mu)
    with pytest.raises(PropagationError, match=r"not finite: dep at t=0\.000s"):
        propagate(np.array([ok, ok * np.nan]), 0.0, 10.0, model, names=["chief", "dep"])
    # The deputy falls straight through the centre (r -> 0 at t ~ 1000 s): the run must stop
    # with an error naming it and the time, not hang or return a wrong state.
    falling = np.array([7e6, 0, 0, -7.5e3, 0, 0])
    with pytest.raises(PropagationError, match=r"deputy1 at t=\d") as info:
        propagate(
            np.array([ok, falling]),
            0.0,
            2000.0,
            model,
            settings=settings,
            names=["chief", "deputy1"],
        )
    assert info.value.spacecraft == "deputy1"
    # Point-mass time to reach r = 0 on this radial line (the zonals act along it too).
    r0, v0 = 7e6, 7.5e3
    t_hit = quad(lambda r: 1.0 / math.sqrt(v0**2 + 2 * model.mu * (1 / r - 1 / r0)), 0.0, r0)[0]
    assert t_hit - 10.0 < info.value.t_s < t_hit + 1.0


def test_bad_burns_and_times_are_refused() -> None:
    model = GravityModel()
    y0 = _state(7.0e6, 0.01, 50.0, model.mu)
    for burn, match in (
        (Burn(0, 1.0, 5.0, (np.nan, 0.0, 0.0)), "burn 0 of chief: .*finite"),
        (Burn(0, 1.0, -5.0, (1e-4, 0.0, 0.0)), "duration_s"),
        (Burn(3, 1.0, 5.0, (1e-4, 0.0, 0.0)), "index 3"),
    ):
        with pytest.raises(PropagationError, match=match):
            propagate(y0, 0.0, 10.0, model, [burn], names=["chief"])
    with pytest.raises(PropagationError, match="before"):
        propagate(y0, 10.0, 0.0, model)
    with pytest.raises(PropagationError, match="t_eval"):
        propagate(y0, 0.0, 10.0, model, t_eval=np.array([0.0, 11.0]))
    with pytest.raises(PropagationError, match="method"):
        IntegratorSettings("euler")


def test_zero_length_propagation_returns_the_initial_state() -> None:
    model = GravityModel()
    y0 = _state(7.0e6, 0.01, 50.0, model.mu)
    for method in ("picard", "dop853", "rk4"):
        tr = propagate(y0, 5.0, 5.0, model, settings=IntegratorSettings(method))
        np.testing.assert_array_equal(tr.final[0], y0)


# --- the optional compiled kernel (heyoka, extra ``fast``) against the numpy reference ------


def test_taylor_kernel_agrees_with_numpy_dop853(canx, extended_reference) -> None:
    """One orbit, two finite burns, J2-J6: heyoka's Taylor integrator at tol 1e-15 against
    the extended-precision numpy DOP853, and against the float64 numpy DOP853."""
    pytest.importorskip("heyoka")
    sc, y0, period = canx
    got = propagate(y0, 0.0, period, sc.gravity, BURNS, IntegratorSettings("taylor", 1e-15))
    assert got.info["integrator"].startswith("Taylor")
    assert np.abs(got.final[:, :3] - extended_reference[:, :3]).max() < 1e-6
    assert np.abs(got.final[:, 3:] - extended_reference[:, 3:]).max() < 1e-9
    numpy_dop = propagate(y0, 0.0, period, sc.gravity, BURNS, SCIPY_TIGHT).final
    assert np.abs(got.final[:, :3] - numpy_dop[:, :3]).max() < 1e-5


def test_taylor_kernel_long_coast_and_ensemble(canx) -> None:
    """Five orbits coasting: the kernel and the numpy DOP853 agree to far below 1 mm; an
    ensemble through the kernel equals its single cases."""
    pytest.importorskip("heyoka")
    sc, y0, period = canx
    taylor = IntegratorSettings("taylor", 1e-15)
    ref = propagate(y0, 0.0, 5 * period, sc.gravity, (), SCIPY_TIGHT).final
    got = propagate(y0, 0.0, 5 * period, sc.gravity, (), taylor).final
    assert np.abs(got[:, :3] - ref[:, :3]).max() < 1e-4
    cases = [[BURNS[0]], [BURNS[1]], []]
    ens = propagate_ensemble(y0, 0.0, period, sc.gravity, cases, taylor)
    for m, burns in enumerate(cases):
        one = propagate(y0, 0.0, period, sc.gravity, burns, taylor).final
        np.testing.assert_array_equal(ens[m], one)


def test_taylor_first_compile_is_announced_once(tmp_path) -> None:
    """A first run says it is compiling (stderr); the next process finds the disk cache."""
    pytest.importorskip("heyoka")
    import os
    import subprocess
    import sys

    code = (
        "import numpy as np\n"
        "from formation_guidance.gravity import GravityModel\n"
        "from formation_guidance.propagator import IntegratorSettings, propagate\n"
        "y = np.array([[7e6, 0, 0, 0, 7.5e3, 0]])\n"
        "print(propagate(y, 0, 100, GravityModel.with_degrees([2]), (),\n"
        "      IntegratorSettings('taylor', 1e-12)).final[0, 0])\n"
    )
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}
    runs = [
        subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
        for _ in range(2)
    ]
    assert "compiling the Taylor integrator" in runs[0].stderr
    assert "compiling" not in runs[1].stderr
    assert runs[0].stdout == runs[1].stdout
