"""Sengupta 2003 Sec. 5.3: Table 3.2 vectors, Euler parameters, V_dot (Eq. 5.18), decoupling
(Eqs 5.29), zero control on a natural desired motion, Brouwer mean elements."""

from __future__ import annotations

import math

import numpy as np
import prefetch
import pytest

from formation_guidance.constants import MU_EARTH
from formation_guidance.continuous_guidance import ContinuousConfig, ContinuousGuidanceExecutive
from formation_guidance.elements import OrbitalElements, eci_from_elements, elements_from_eci
from formation_guidance.errors import ScenarioError
from formation_guidance.formation_design import (
    desired_deputy_mean_elements,
    pco_element_differences,
    relative_mean_drift,
)
from formation_guidance.frames import (
    dcm_from_euler_parameters,
    dcm_lvlh_eci,
    euler_angles_313,
    euler_parameters_313,
    relative_euler_parameters,
)
from formation_guidance.gravity import GravityModel, gravity_accel
from formation_guidance.lyapunov import (
    TABLE_5_4,
    LyapunovGains,
    kinematic_state,
    lyapunov_control,
    lyapunov_value,
)
from formation_guidance.mean_elements import (
    eci_from_mean_elements,
    mean_elements_from_eci,
    mean_from_osculating,
    osculating_from_mean,
    propagate_mean,
)
from formation_guidance.propagator import Burn, IntegratorSettings, propagate
from formation_guidance.scenario import builtin_scenarios, load_scenario
from formation_sim.closed_loop import fly_continuous

LOW_E = OrbitalElements(7100e3, 0.005, math.radians(70), 0.0, 0.0, 0.0)
HIGH_E = OrbitalElements(42095.7e3, 0.8182, math.radians(50), 0.0, 0.0, math.pi)
TRUTH = GravityModel()
POINT_MASS = GravityModel(zonals={})


def perturbation(r: np.ndarray) -> np.ndarray:
    return gravity_accel(r, TRUTH) - gravity_accel(r, POINT_MASS)


# Sengupta 2003 Tables 3.3, 3.4, 4.1: [da (km), de, di, dRAAN, dargp, dM (rad)].
TABLES = [
    (LOW_E, 1e3, 0, [-1.965e-3, 0.0, 1.408e-4, 0.0, -1.408e-2, 1.408e-2]),
    (LOW_E, 1e3, 90, [5.011e-6, None, 0.0, -1.499e-4, 5.126e-5, 0.0]),
    (LOW_E, 20e3, 0, [-3.931e-2, 0.0, 2.817e-3, 0.0, -0.282, 0.282]),
    (LOW_E, 20e3, 90, [1.002e-4, -1.423e-3, 0.0, -2.998e-3, 1.025e-3, 0.0]),
    (HIGH_E, 20e3, 0, [-1.282e-2, 0.0, 4.751e-4, 0.0, -2.903e-4, 2.903e-4]),
    (HIGH_E, 20e3, 90, [2.457e-3, 1.512e-4, 0.0, -6.202e-4, 3.987e-4, 0.0]),
]


@pytest.mark.parametrize(("chief", "rho", "alpha_deg", "expected"), TABLES)
def test_pco_element_differences_reproduce_thesis_tables(chief, rho, alpha_deg, expected):
    d = pco_element_differences(chief, rho, math.radians(alpha_deg))
    got = [d[0] / 1e3, *d[1:]]
    for g, e in zip(got, expected, strict=True):
        if e is None:
            continue
        # The tables print 3-4 significant figures.
        assert g == pytest.approx(e, rel=2e-3, abs=5e-7 * max(abs(e), 1e-3))


def test_table_3_3_de_is_printed_without_its_eccentricity_term():
    # Table 3.3 prints de = -7.0423e-5 = -rho / (2 a); Table 3.2 (and the table's own da)
    # include the 2 e_C sin(...) term, giving -7.113e-5.
    d = pco_element_differences(LOW_E, 1e3, math.pi / 2)
    assert d[1] == pytest.approx(-1e3 / (2 * 7100e3) * (1 + 2 * 0.005), rel=1e-12)


def test_rate_matching_removes_along_track_drift():
    chief = LOW_E
    dep = desired_deputy_mean_elements(chief, 2000.0, 0.0)
    _, d_along = relative_mean_drift(chief, dep)
    unmatched = OrbitalElements(chief.a_m, dep.e, dep.i_rad, dep.raan_rad, dep.argp_rad, dep.M_rad)
    _, d_along_unmatched = relative_mean_drift(chief, unmatched)
    # First order in the differences: a residual of ~1e-12 rad/s (0.2 m in 3 orbits) remains.
    assert abs(d_along) < 1e-2 * abs(d_along_unmatched)


def test_n_orbit_construction_hits_table_3_2_after_n_orbits():
    n_orbits = 3
    des0 = desired_deputy_mean_elements(LOW_E, 2000.0, math.pi / 2, n_orbits)
    t_N = n_orbits * LOW_E.period_s()
    des_N, chief_N = propagate_mean(des0, t_N), propagate_mean(LOW_E, t_N)
    want = pco_element_differences(chief_N, 2000.0, math.pi / 2)
    got = des_N.as_array() - chief_N.as_array()
    assert got[0] == pytest.approx(want[0], abs=1e-6)  # m, after cancelling 7100 km
    np.testing.assert_allclose(got[1:], want[1:], rtol=1e-9, atol=1e-13)


def test_euler_parameters_match_the_lvlh_frame():
    el = OrbitalElements(7100e3, 0.01, 1.2, 0.4, 0.7, 2.0)
    r, v = eci_from_elements(el)
    C = dcm_lvlh_eci(r, v)
    raan, i, theta = euler_angles_313(C)
    assert raan == pytest.approx(0.4) and i == pytest.approx(1.2)
    beta = euler_parameters_313(raan, i, theta)
    np.testing.assert_allclose(dcm_from_euler_parameters(beta), C, atol=1e-14)
    ks = kinematic_state(np.concatenate([r, v]), np.zeros(3))
    np.testing.assert_allclose(np.abs(ks.beta), np.abs(beta), atol=1e-14)


def test_error_euler_parameters_eq_5_3_give_relative_rotation():
    rng = np.random.default_rng(3)
    for _ in range(5):
        a, b = rng.uniform(0.1, 3.0, 3), rng.uniform(0.1, 3.0, 3)
        ba, bb = euler_parameters_313(*a), euler_parameters_313(*b)
        d = relative_euler_parameters(ba, bb)
        C = dcm_from_euler_parameters(ba) @ dcm_from_euler_parameters(bb).T
        np.testing.assert_allclose(dcm_from_euler_parameters(d), C, atol=1e-13)


def _states(chief=LOW_E, rho0=1000.0, rho1=2000.0, a1=0.0):
    d0 = desired_deputy_mean_elements(chief, rho0, 0.0)
    d1 = desired_deputy_mean_elements(chief, rho1, a1, 3)
    return (np.concatenate(eci_from_mean_elements(d0)), np.concatenate(eci_from_mean_elements(d1)))


def _gains(chief=LOW_E, key=(1, 0)):
    return LyapunovGains.from_table(
        chief.mean_motion(), **TABLE_5_4[key], attitude_weight_m2=chief.a_m**2
    )


@pytest.mark.parametrize(
    ("chief", "key", "rho0", "a1"),
    [
        (LOW_E, (1, 0), 1e3, 0.0),
        (LOW_E, (1, 90), 1e3, math.pi / 2),
        (HIGH_E, (2, 90), 1e4, math.pi / 2),
    ],
)
def test_v_dot_by_finite_difference_matches_eq_5_18(chief, key, rho0, a1):
    """V_dot of the corrected Eq. 5.18 against a finite difference of V along the closed loop
    (control held at its value at the sampled state, J2-J6 truth, desired = natural motion)."""
    xd, xs = _states(chief, rho0, 2 * rho0, a1)
    gains = _gains(chief, key)
    res = lyapunov_control(xd, xs, perturbation(xd[:3]), perturbation(xs[:3]), gains, TRUTH.mu)
    h = 0.5
    settings = IntegratorSettings(rtol=1e-13, atol=1e-9)

    def V_at(t):
        final = propagate(
            np.array([xd, xs]), 0, t, TRUTH, [Burn(0, 0, t, res.u_eci_mps2)], settings
        ).final
        return lyapunov_value(final[0], final[1], gains)

    fd = (-3 * lyapunov_value(xd, xs, gains) + 4 * V_at(h) - V_at(2 * h)) / (2 * h)
    assert res.terms.V_dot < 0
    assert fd == pytest.approx(res.terms.V_dot, rel=1e-4)


def test_control_is_zero_on_a_natural_desired_motion():
    _, xs = _states()
    tr = propagate(xs, 0, 2000.0, TRUTH, t_eval=np.array([0.0, 700.0, 2000.0]))
    gains = _gains()
    for x in tr.states[:, 0]:
        res = lyapunov_control(x, x, perturbation(x[:3]), perturbation(x[:3]), gains, TRUTH.mu)
        assert np.abs(res.u_lvlh_mps2).max() < 1e-15
        assert res.terms.V == pytest.approx(0.0, abs=1e-20)


def test_small_errors_decouple_as_eqs_5_29():
    """Small radial and attitude errors: dr, dbeta1, dbeta3 follow Eqs 5.29a-c."""
    gains = LyapunovGains.estimate(LOW_E.mean_motion(), 4.0, LOW_E.a_m**2)
    des = desired_deputy_mean_elements(LOW_E, 2000.0, 0.0)
    xs = np.concatenate(eci_from_mean_elements(des))
    dep = OrbitalElements(
        des.a_m + 20.0, des.e, des.i_rad + 2e-6, des.raan_rad, des.argp_rad, des.M_rad + 3e-6
    )
    xd = np.concatenate(eci_from_mean_elements(dep))
    dt, steps = 2.0, 300
    x = np.array([xd, xs])
    hist = []
    for _ in range(steps):
        res = lyapunov_control(
            x[0], x[1], perturbation(x[0, :3]), perturbation(x[1, :3]), gains, TRUTH.mu
        )
        t = res.terms
        hist.append((t.dr_m, t.drdot_mps, t.dbeta[1], t.dbeta[3]))
        x = propagate(x, 0, dt, TRUTH, [Burn(0, 0, dt, res.u_eci_mps2)]).final
    h = np.array(hist)
    k = np.arange(steps) * dt
    # Eq. 5.29c: dbeta1 decays as exp(-c5 t / 2) while n t << 1: the thesis drops
    # dw_h dbeta2 ~ n dbeta2, which rotates an inclination error from dbeta1 into dbeta2 at
    # the orbital rate (7 % faster decay over 600 s here), so compare over the first 100 s.
    s = k <= 100.0
    np.testing.assert_allclose(
        h[s, 2], h[0, 2] * np.exp(-gains.c5 * k[s] / 2), atol=0.01 * abs(h[0, 2])
    )
    # Eq. 5.29a (critically damped): dr = (dr0 + (drdot0 + w dr0) t) exp(-w t).
    w = math.sqrt(gains.c2)
    pred = (h[0, 0] + (h[0, 1] + w * h[0, 0]) * k) * np.exp(-w * k)
    np.testing.assert_allclose(h[:, 0], pred, atol=0.02 * abs(h[0, 0]))
    # Eq. 5.29b: dbeta3'' + c3 dbeta3' + c4/2 dbeta3 = 0 (critical: rate sqrt(c4 / 2)).
    w3 = math.sqrt(gains.c4 / 2)
    db3dot0 = (h[1, 3] - h[0, 3]) / dt
    pred3 = (h[0, 3] + (db3dot0 + w3 * h[0, 3]) * k) * np.exp(-w3 * k)
    np.testing.assert_allclose(h[s, 3], pred3[s], atol=0.01 * np.abs(h[:, 3]).max())


def test_brouwer_round_trip_and_mean_a_constant():
    m = OrbitalElements(7100e3, 0.005, math.radians(70), 0.1, 0.3, 0.2)
    back = mean_from_osculating(osculating_from_mean(m))
    assert abs(back.a_m - m.a_m) < 5.0  # O(J2^2 a) ~ 8 m
    r, v = eci_from_mean_elements(m)
    tr = propagate(
        np.concatenate([r, v]),
        0,
        m.period_s(),
        GravityModel.with_degrees([2]),
        t_eval=np.linspace(0, m.period_s(), 7),
    )
    a_mean = [mean_elements_from_eci(s[0, :3], s[0, 3:]).a_m for s in tr.states]
    a_osc = [elements_from_eci(s[0, :3], s[0, 3:]).a_m for s in tr.states]
    # Osculating a swings by km; the first-order mean a stays within O(J2^2 a) ~ 10 m.
    assert np.ptp(a_osc) > 1000.0
    assert np.ptp(a_mean) < 0.01 * np.ptp(a_osc)


def test_scenarios_of_table_5_4_load():
    # Table 5.4's cases: {low, high} e x {a0, a90} x {j2j6, kepler}.
    names = [
        n
        for n in builtin_scenarios()
        if n.startswith("sengupta_") and n.endswith(("_j2j6", "_kepler"))
    ]
    assert len(names) == 8
    for n in names:
        sc = load_scenario(n)
        cfg = ContinuousConfig.from_spec(sc.guidance_spec("deputy1"))
        assert cfg.method == "lyapunov"


def test_bad_gain_key_is_named():
    data = load_scenario("sengupta_lowe_pco1000_pco2000_a0_j2j6").source
    data = {**data, "maneuver": {**data["maneuver"], "gains": {"c1": 1.0}}}
    with pytest.raises(ScenarioError, match=r"maneuver\.gains"):
        ContinuousConfig.from_spec(load_scenario(data).guidance_spec("deputy1"))


def test_executive_holds_on_missing_stale_and_non_finite_states():
    sc = load_scenario("sengupta_lowe_pco1000_pco2000_a0_j2j6")
    spec = sc.guidance_spec("deputy1")
    ex = ContinuousGuidanceExecutive(spec, ContinuousConfig.from_spec(spec, stale_after_s=30))
    s = sc.initial_states()
    out = ex.step(0.0)
    assert out.holding and "no state" in out.message and not out.accel_eci_mps2.any()
    ex.on_state("chief", 0.0, s[0])
    ex.on_state("deputy1", 0.0, s[1])
    assert not ex.step(0.0).holding
    out = ex.step(100.0)
    assert out.holding and "stale" in out.message and not out.accel_eci_mps2.any()
    ex.on_state("chief", 100.0, np.full(6, np.nan))
    out = ex.step(100.0)
    assert out.holding and "not finite" in out.message


def test_closed_loop_v_decreases_and_error_shrinks():
    sc = load_scenario("sengupta_lowe_pco1000_pco2000_a0_j2j6")
    run = fly_continuous(sc, t_end_s=0.3 * sc.period_s)
    V = run.series("V")
    assert np.all(np.diff(V) < 1e-9 * V[0])
    assert V[-1] < 0.5 * V[0]
    pos = run.series("pos_err_m")
    assert pos[0] > 900 and pos[-1] < 0.8 * pos[0]


def test_elements_cli_prints_osculating_and_mean(capsys):
    import json

    from formation_guidance.cli import main

    r, v = eci_from_mean_elements(LOW_E)
    assert main(["elements", "--eci", *map(str, [*r, *v]), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["brouwer_mean"]["a_m"] == pytest.approx(LOW_E.a_m, abs=5.0)
    assert abs(out["osculating"]["a_m"] - LOW_E.a_m) > 1000.0
    assert main(["elements", "--eci", "0", "0", "0", "1", "2", "3"]) == 2


def test_nonsingular_gauss_matrix_is_eq_2_21_in_nonsingular_elements():
    """Chain rule of Eq. 2.21 into (a, argp + M, i, e cos argp, e sin argp, RAAN)."""
    from formation_guidance.mean_oe_feedback import gauss_matrix, nonsingular_gauss_matrix

    for el in (OrbitalElements(7.1e6, 0.3, 1.2, 0.4, 0.7, 2.1), LOW_E):
        G = gauss_matrix(el, MU_EARTH)
        e, w = el.e, el.argp_rad
        J = np.zeros((6, 6))
        J[0, 0] = J[2, 2] = J[5, 3] = 1.0
        J[1, 4] = J[1, 5] = 1.0
        J[3, 1], J[3, 4] = np.cos(w), -e * np.sin(w)
        J[4, 1], J[4, 4] = np.sin(w), e * np.cos(w)
        np.testing.assert_allclose(
            nonsingular_gauss_matrix(el, MU_EARTH), J @ G, rtol=1e-9, atol=1e-14
        )


def test_mean_oe_feedback_decreases_v_unsaturated_at_low_eccentricity():
    """Schaub et al. 2000 law at e = 0.005: V falls and the command stays far from the
    thruster limit (equinoctial elements: no 1 / e)."""
    sc = load_scenario("sengupta_lowe_pco1000_pco2000_a0_kepler")
    run = fly_continuous(sc, t_end_s=0.5 * sc.period_s, method="mean_oe_feedback")
    V = run.series("V")
    assert V[-1] < 0.5 * V[0]
    assert np.max(run.series("u_mps2")) < 0.01 * sc.deputies[0].thruster.accel_max_mps2
    assert not any(v.get("saturated") for v in run.values)


# --- any target, converged status, mean_oe_feedback that converges (issue 10 item 5) --------


def _iss_scenario(method: str, initial: dict, target: dict, e: float = 0.0005, a: float = 6778e3):
    """ISS-like chief (i 51.6 deg), J2-J6, 2e-3 m/s^2, 3 orbits, 10 s control period."""
    return load_scenario(
        {
            "name": "iss_like",
            "chief": {
                "a_m": a,
                "e": e,
                "i_deg": 51.6,
                "raan_deg": 30,
                "argp_deg": 40,
                "M_deg": 10,
            },
            "deputies": [
                {
                    "name": "deputy1",
                    "initial": initial,
                    "target": target,
                    "thruster": {"accel_max_mps2": 2e-3},
                }
            ],
            "maneuver": {"method": method, "periods": 3, "control_period_s": 10},
            "gravity": {"zonals": [2, 3, 4, 5, 6]},
        }
    )


def test_equinoctial_gauss_matrix_matches_a_small_impulse():
    """Gauss's equations: an impulse dv (deputy r, theta, h) changes the osculating
    equinoctial elements by B dv (Keplerian elements of the kicked states)."""
    from formation_guidance.mean_oe_feedback import equinoctial_error, equinoctial_gauss_matrix

    for el in (OrbitalElements(7.1e6, 0.1, 1.2, 0.4, 0.7, 2.1), LOW_E):
        r, v = eci_from_elements(el, MU_EARTH)
        B = equinoctial_gauss_matrix(el, MU_EARTH)
        axes = dcm_lvlh_eci(r, v)
        for k in range(3):
            dv = 1e-3
            plus = elements_from_eci(r, v + dv * axes[k], MU_EARTH)
            minus = elements_from_eci(r, v - dv * axes[k], MU_EARTH)
            d = equinoctial_error(plus, minus) / (2 * dv)  # central: no dv^2 term
            np.testing.assert_allclose(d, B[:, k], rtol=1e-5, atol=1e-10)


@pytest.mark.parametrize(
    "target",
    [
        {"type": "ato", "separation_m": -200},
        {"type": "pco", "radius_m": 150, "phase_deg": 30},
        {"type": "lvlh", "r_m": [10, 100, -20], "v_mps": [0, -0.02, 0.01]},
        {"type": "elements_delta", "di_deg": 0.002, "dM_deg": -0.003},
        {"type": "pco_elements", "radius_m": 150},
    ],
)
def test_every_target_gives_a_desired_motion_that_does_not_drift(target):
    """ATO / PCO / LVLH targets start at their LVLH state and, rate matched in the truth
    model, stay within a metre of it along-track over two orbits; element targets are
    natural motions too. Both methods accept every type."""
    from formation_guidance.continuous_guidance import desired_trajectory
    from formation_guidance.frames import lvlh_from_eci
    from formation_guidance.propagator import propagate

    sc = _iss_scenario("lyapunov", {"type": "ato", "separation_m": 300}, target)
    spec = sc.guidance_spec()
    for method in ("lyapunov", "mean_oe_feedback"):
        ContinuousConfig.from_spec(sc.guidance_spec(method=method))
    x0 = sc.initial_states()[0]
    traj = desired_trajectory(spec, ContinuousConfig.from_spec(spec), 0.0, x0)
    T = sc.period_s
    ts = np.linspace(0.0, 2 * T, 9)
    chief = propagate(x0, 0.0, ts[-1], sc.gravity, t_eval=ts).states[:, 0]
    rel = np.array(
        [
            lvlh_from_eci(c[:3], c[3:], *np.split(traj.state(t), 2))[0]
            for c, t in zip(chief, ts, strict=True)
        ]
    )
    if target["type"] in ("ato", "pco", "lvlh"):
        want = spec.target.lvlh_state(sc.mean_motion, 0.0)
        np.testing.assert_allclose(rel[0], want[:3], atol=1e-6)
    # Sampled at whole orbits: the along-track drift of the desired motion. Element targets
    # are rate matched only in first-order Brouwer mean elements (Table 3.2; elements_delta
    # not at all), which at e ~ 5e-4 leaves tens of metres per two orbits.
    drift = abs(rel[8, 1] - rel[0, 1])
    assert drift < (1.0 if target["type"] in ("ato", "pco", "lvlh") else 60.0), drift


def test_status_says_converged_after_the_dwell_and_controlling_when_errors_leave():
    from formation_guidance.propagator import propagate

    sc = _iss_scenario(
        "lyapunov", {"type": "ato", "separation_m": 300}, {"type": "pco", "radius_m": 150}
    )
    spec = sc.guidance_spec()
    spec = type(spec)(**{**spec.__dict__, "options": {**spec.options, "converged_dwell_s": 20.0}})
    ex = ContinuousGuidanceExecutive(spec, ContinuousConfig.from_spec(spec))
    x0 = sc.initial_states()[0]
    ts = [0.0, 10.0, 20.0, 30.0, 40.0]
    chief = propagate(x0, 0.0, ts[-1], sc.gravity, t_eval=np.array(ts)).states[:, 0]
    stages = []
    for k, (t, xc) in enumerate(zip(ts, chief, strict=True)):
        ex.on_state("chief", t, xc)
        ex.on_state("deputy1", t, x0 if k == 0 else ex.desired.state(t) + (k == 4) * 10.0)
        if k == 0:
            ex.step(t)  # fixes the desired motion; the deputy is still 300 m off it
            ex.on_state("deputy1", t, ex.desired.state(t))
        step = ex.step(t)
        stages.append(step.status.stage)
    assert stages == ["controlling", "controlling", "converged", "converged", "controlling"]
    assert step.message == "lyapunov: controlling"


# The three closed-loop flights below, flown once each, started early on a spare core
# (prefetch.py): the ISS-like ATO 300 m -> PCO 150 m, PCO 500 -> 1000 m at e = 0.1, and
# mean_oe_feedback on Basilisk's 1 km -> 2 km case.
_ISS = _iss_scenario(
    "lyapunov", {"type": "ato", "separation_m": 300}, {"type": "pco", "radius_m": 150}
)
_E01 = _iss_scenario(
    "lyapunov", {"type": "pco", "radius_m": 500}, {"type": "pco", "radius_m": 1000}, 0.1, 7.8e6
)
_BASILISK = load_scenario("sengupta_lowe_pco1000_pco2000_a0_j2j6")
PREFETCH = {
    "iss_flight": [(fly_continuous, (_ISS,))],
    "e01_flight": [(fly_continuous, (_E01,))],
    "basilisk_flight": [(fly_continuous, (_BASILISK, None, None, "mean_oe_feedback"))],
}


@pytest.fixture(scope="module")
def iss_flight(request):
    (run,) = prefetch.results(request)
    return run


@pytest.fixture(scope="module")
def e01_flight(request):
    (run,) = prefetch.results(request)
    return run


@pytest.fixture(scope="module")
def basilisk_flight(request):
    (run,) = prefetch.results(request)
    return run


@pytest.mark.slow
def test_lyapunov_ato300_to_pco150_iss_converges_below_1m_in_3_orbits(iss_flight):
    """Issue 10 target: ISS-like orbit, 2e-3 m/s^2, J2-J6 truth, offline closed loop."""
    sc, run = _ISS, iss_flight
    assert run.series("pos_err_m")[-1] < 1.0
    assert run.series("within_tol_s")[-1] > 0.5 * sc.period_s
    assert not any(v.get("saturated") for v in run.values)


@pytest.mark.slow
def test_lyapunov_converges_at_e_0_1(e01_flight):
    run = e01_flight
    assert run.series("pos_err_m")[-1] < 1.0


@pytest.mark.slow
def test_mean_oe_feedback_matches_basilisk_on_the_1km_to_2km_case(basilisk_flight):
    """Basilisk's meanOEFeedback on this case (issue 10): mean-element errors ~1e-6 after 3
    orbits for 1.60 m/s."""
    run = basilisk_flight
    last = run.values[-1]
    errs = [abs(last[k]) for k in ("da_rel", "dP1", "dP2", "dQ1", "dQ2", "dl")]
    assert max(errs) < 3e-6, errs
    assert 1.5 < run.dv_used_mps < 1.7
    assert not any(v.get("saturated") for v in run.values)


def test_prefetch_ahead_leaves_every_command_bit_for_bit_the_same():
    """The lockstep guidance node prefetches the desired motion between its ack and the next
    states (ContinuousGuidanceExecutive.prefetch): commands and statuses must be exactly those
    without it, whether the next step comes at the prefetched time, earlier or later."""
    sc = load_scenario("sengupta_lowe_pco1000_pco2000_a0_j2j6")
    spec = sc.guidance_spec("deputy1")
    x = sc.initial_states()
    plain, ahead = (
        ContinuousGuidanceExecutive(spec, ContinuousConfig.from_spec(spec)) for _ in "ab"
    )
    times = [0.0, 10.0, 20.0, 27.5, 40.0, 50.0, 62.0]  # steps shorter and longer than 10 s
    for k, t in enumerate(times):
        xd = x[1] + 1e-3 * k  # the deputy's state changes every step; the chief's does not
        outs = []
        for ex in (plain, ahead):
            ex.on_state(sc.chief_name, t, x[0])
            ex.on_state("deputy1", t, xd)
            outs.append(ex.step(t))
        ahead.prefetch(t + 10.0)
        np.testing.assert_array_equal(outs[0].accel_eci_mps2, outs[1].accel_eci_mps2)
        assert outs[0].values == outs[1].values
    np.testing.assert_array_equal(plain.desired.state(70.0), ahead.desired.state(70.0))
