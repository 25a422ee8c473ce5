"""Vadali 1999 initial conditions, `design_deputy` and the coasted drift (formation_design)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formation_guidance.elements import OrbitalElements, eci_from_elements
from formation_guidance.errors import ScenarioError
from formation_guidance.formation_design import (
    DESIGN_METHODS,
    coast_drift,
    design_deputy,
)
from formation_guidance.gravity import GravityModel
from formation_guidance.mean_elements import mean_elements_from_eci, mean_rates
from formation_guidance.relative_orbits import FormationSpec, pco_state
from formation_guidance.vadali_design import (
    GeometricDifferences,
    energy_hz,
    eq17_18_differences,
    method1_state,
    method2_state,
)

J2 = GravityModel.with_degrees([2])
J2J6 = GravityModel.with_degrees([2, 3, 4, 5, 6])
# Vadali 1999 Example 1 (v_x printed +3.9273; the minus sign reproduces its elements). Its
# differences are in degrees: radians would put the deputy ~80 km away, degrees give the
# printed dr(0) to its digits.
EX1 = np.array([5883739.7, 2274250.9, 2524067.2, -3927.3, 4546.9, 5053.3])
EX1_D = GeometricDifferences(*np.radians([0.002, 0.005, 0.01, -0.01]))
EX2 = np.array([7300e3, 0.0, 0.0, 0.0, 600.0, 8000.0])
THESIS = np.concatenate(
    eci_from_elements(OrbitalElements(7100e3, 0.005, math.radians(70), 0, 0, 0))
)


def test_vadali_example_1_method_1_gives_the_printed_offsets():
    x, chief, _ = method1_state(EX1, EX1_D, J2)
    dr, dv = (x - EX1)[:3], (x - EX1)[3:]
    # Within one unit of the last printed digit (km, km/s): -1.320 -0.1061 -0.511 and
    # -0.108E-2 0.377E-3 0.115E-2 (they read as truncated, not rounded).
    assert np.all(np.abs(dr - [-1320.0, -106.1, -511.0]) < [1.0, 0.1, 1.0]), dr
    assert np.all(np.abs(dv - [-1.08, 0.377, 1.15]) < [0.01, 0.001, 0.01]), dv
    # Eqs 20-21 hold for the deputy's mean elements recovered from its state.
    back = mean_elements_from_eci(x[:3], x[3:])
    rc, rd = mean_rates(chief), mean_rates(back)
    assert abs(rd[0] - rc[0]) < 1e-9 * abs(rc[0])
    assert abs((rd[1] + rd[2]) - (rc[1] + rc[2])) < 1e-12 * rc[2]


def test_energy_form_agrees_with_the_rate_form_and_eq_17_18():
    x_rate, chief, _ = method1_state(EX1, EX1_D, J2)
    x_en, _, _ = method1_state(EX1, EX1_D, J2, energy_form=True)
    assert np.max(np.abs(x_en[:3] - x_rate[:3])) < 10.0  # first-order equivalent (Vadali)
    dE, dHz = eq17_18_differences(chief, EX1_D.di, J2)
    E0, H0 = energy_hz(EX1, J2)
    E1, H1 = energy_hz(x_en, J2)
    assert E1 - E0 == pytest.approx(dE, rel=1e-6)
    assert H1 - H0 == pytest.approx(dHz, rel=1e-6)
    # Eq. 17 (SI form derived in vadali_design) against the rate-matched deputy's true dE.
    E_rate, H_rate = energy_hz(x_rate, J2)
    assert E_rate - E0 == pytest.approx(dE, rel=0.02)
    assert H_rate - H0 == pytest.approx(dHz, rel=0.002)


def test_method_2_makes_example_2_periodic_at_t_f():
    d = GeometricDifferences(di=math.atan(1 / 8876.786))  # 1 km out of plane at the poles
    x1, _, _ = method1_state(EX2, d, J2)
    sol = method2_state(EX2, x1, J2)
    # In-plane periodic at t_f (the out-of-plane error is the differential precession).
    assert np.all(np.abs(sol.residual[[0, 1]]) < 1e-2)
    assert np.all(np.abs(sol.residual[[3, 4]]) < 1e-5)
    assert sol.t_f_s == pytest.approx(8326.5, abs=1.0)
    m1 = coast_drift(EX2, x1, J2, orbits=3, period_s=sol.t_f_s)
    m2 = coast_drift(EX2, sol.deputy_x0, J2, orbits=3, period_s=sol.t_f_s)
    assert abs(m1.along_track_strobe_m) > 1.0  # method 1: ~2 m per t_f
    assert abs(m2.along_track_strobe_m) < abs(m1.along_track_strobe_m) / 100


def test_rate_matched_pco_drifts_far_less_than_hcw_in_two_orbits():
    f = FormationSpec("pco", {"radius_m": 1000.0, "phase_rad": math.radians(90)})
    hcw = design_deputy(THESIS, f, "hcw", J2J6)
    t32 = design_deputy(THESIS, f, "table32", J2J6)
    d_hcw = coast_drift(THESIS, hcw.deputy_x, J2J6, orbits=2)
    d_t32 = coast_drift(THESIS, t32.deputy_x, J2J6, orbits=2)
    assert abs(d_hcw.along_track_m) > 100.0
    assert abs(d_t32.along_track_m) < 0.5
    assert abs(d_t32.along_track_m) < abs(d_hcw.along_track_m) / 10
    # The mean-rate prediction sees the HCW drift to a few per cent.
    assert hcw.predicted_drift[0] == pytest.approx(d_hcw.along_track_m, rel=0.05)


def test_hcw_design_is_eq_3_12_and_every_method_returns_its_contract():
    f = FormationSpec("pco", {"radius_m": 1000.0, "phase_rad": 0.3})
    hcw = design_deputy(THESIS, f, "hcw", J2J6)
    n = OrbitalElements(7100e3, 0.005, 1.0, 0, 0, 0).mean_motion()
    np.testing.assert_allclose(hcw.relative_lvlh, pco_state(1000.0, 0.3, n, 0.0), atol=1e-6)
    for method in DESIGN_METHODS:
        j = design_deputy(THESIS, f, method, J2J6).to_json()
        assert j["method"] == method
        assert set(j) == {
            "method",
            "chief",
            "deputy",
            "relative_lvlh",
            "mean_elements",
            "predicted_drift_m_per_orbit",
        }
        assert set(j["predicted_drift_m_per_orbit"]) == {"along_track", "cross_track"}
        assert set(j["mean_elements"]) == {"chief", "deputy"}
        assert np.all(np.isfinite(j["deputy"]["r_eci_m"]))


def test_ato_and_delta_designs():
    ato = design_deputy(THESIS, FormationSpec("ato", {"separation_m": 500.0}), "table32", J2J6)
    np.testing.assert_allclose(ato.relative_lvlh[:3], [0, 500, 0], atol=1.0)
    delta = FormationSpec("delta", {"di": 0.0, "draan": 1e-4, "dargp": 0.0, "dM": 0.0})
    v1 = design_deputy(THESIS, delta, "vadali1", J2J6)
    assert abs(v1.deputy_mean.raan_rad - v1.chief_mean.raan_rad - 1e-4) < 1e-12
    assert abs(v1.predicted_drift[0]) < 1e-3


def test_bad_method_and_formation_are_named():
    f = FormationSpec("pco", {"radius_m": 1000.0, "phase_rad": 0.0})
    with pytest.raises(ScenarioError, match="design method"):
        design_deputy(THESIS, f, "magic", J2J6)
    with pytest.raises(ScenarioError, match="design formation"):
        design_deputy(THESIS, FormationSpec("lvlh", {}), "hcw", J2J6)


def _scenario(initial: dict, target: dict, method: str = "lyapunov"):
    from formation_guidance.scenario import load_scenario

    return load_scenario(
        {
            "name": "design",
            "chief": {"a_m": 7100000, "e": 0.005, "i_deg": 70},
            "deputies": [
                {"initial": initial, "target": target, "thruster": {"accel_max_mps2": 1e-3}}
            ],
            "maneuver": {"method": method, "periods": 1},
        }
    )


def test_scenario_design_key_places_the_deputy_and_the_default_is_unchanged():
    pco = {"type": "pco", "radius_m": 1000, "phase_deg": 90}
    plain = _scenario(pco, {"type": "pco", "radius_m": 2000})
    designed = _scenario({**pco, "design": "table32"}, {"type": "pco", "radius_m": 2000})
    x_plain, x_design = plain.initial_states(), designed.initial_states()
    chief = x_plain[0]
    f = FormationSpec("pco", {"radius_m": 1000.0, "phase_rad": math.radians(90)})
    np.testing.assert_array_equal(x_design[1], design_deputy(chief, f, "table32", J2J6).deputy_x)
    np.testing.assert_allclose(
        x_plain[1], design_deputy(chief, f, "hcw", J2J6).deputy_x, atol=1e-9
    )


def test_scenario_target_design_is_for_continuous_methods_and_validated():
    ato = {"type": "ato", "separation_m": 100}
    sc = _scenario(ato, {"type": "pco", "radius_m": 1000, "design": "table32"})
    from formation_guidance.formation_design import desired_initial

    spec = sc.guidance_spec("deputy1")
    _, x0 = desired_initial(sc.initial_states()[0], spec.target, 0.0, sc.gravity)
    want = design_deputy(sc.initial_states()[0], spec.target, "table32", sc.gravity)
    np.testing.assert_array_equal(x0, want.deputy_x)
    with pytest.raises(ScenarioError, match=r"deputies\[0\]\.target\.design"):
        _scenario(ato, {"type": "pco", "radius_m": 1000, "design": "vadali1"}, "stm")
    with pytest.raises(ScenarioError, match=r"deputies\[0\]\.initial\.design"):
        _scenario({**ato, "design": "magic"}, {"type": "pco", "radius_m": 1000})


def test_method_2_pco_returns_to_its_start_each_t_f_far_better_than_table32():
    f = FormationSpec("pco", {"radius_m": 1000.0, "phase_rad": 0.0})
    t32 = design_deputy(THESIS, f, "table32", J2)
    v2 = design_deputy(THESIS, f, "vadali2", J2)
    t_f = v2.info["t_f_s"]
    d32 = coast_drift(THESIS, t32.deputy_x, J2, orbits=3, period_s=t_f)
    dv2 = coast_drift(THESIS, v2.deputy_x, J2, orbits=3, period_s=t_f)
    assert abs(dv2.along_track_strobe_m) < abs(d32.along_track_strobe_m) / 10
    assert np.linalg.norm(v2.relative_lvlh[:3] - t32.relative_lvlh[:3]) < 1e-6  # same start
