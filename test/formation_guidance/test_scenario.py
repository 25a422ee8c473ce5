"""Scenario loading, validation and initial states (formation_guidance.scenario)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml

from formation_guidance.constants import MU_EARTH, R_EARTH
from formation_guidance.elements import elements_from_eci
from formation_guidance.errors import FormationError, ScenarioError
from formation_guidance.frames import relative_state
from formation_guidance.scenario import builtin_scenarios, load_scenario

BUILTIN = "canx45_ato1000_ato500"


@pytest.fixture
def base() -> dict:
    """The built-in scenario as a plain mapping, to mutate per test."""
    return yaml.safe_load(builtin_scenarios()[BUILTIN].read_text())


def with_initial(base: dict, initial: dict) -> dict:
    d = copy.deepcopy(base)
    d["deputies"][0]["initial"] = initial
    return d


def test_builtin_loads_with_paper_values():
    assert BUILTIN in builtin_scenarios()
    sc = load_scenario(BUILTIN)
    assert sc.name == BUILTIN
    assert sc.chief_name == "chief"
    assert [d.name for d in sc.deputies] == ["deputy1"]
    assert sorted(sc.gravity.zonals) == [2, 3, 4, 5, 6]
    el = sc.chief_elements
    # Eyer & Damaren 2009 Table 2: perigee altitude 550 km, e 0.025, i 97.6 deg, RAAN 99.56.
    assert el.a_m * (1 - el.e) - R_EARTH == pytest.approx(550e3, abs=1e-3)
    assert el.e == pytest.approx(0.025, abs=1e-12)
    assert math.degrees(el.i_rad) == pytest.approx(97.6, abs=1e-10)
    assert math.degrees(el.raan_rad) == pytest.approx(99.56, abs=1e-10)
    assert sc.t_final_s == pytest.approx(2 * math.pi * math.sqrt(el.a_m**3 / MU_EARTH))
    assert sc.deputies[0].thruster.accel_max_mps2 == 0.0008475
    # No fixed impulse times: stm and stm_corrected choose them (Eyer & Damaren 2009 Sec. 4).
    assert sc.maneuver.options == {}
    assert sc.maneuver.method == "stm_corrected"


def test_builtin_deputy_starts_on_the_1000m_ato():
    sc = load_scenario(BUILTIN)
    states = sc.initial_states()
    assert states.shape == (2, 6)
    rel = relative_state(states[0], states[1], sc.gravity)
    # The deputy is built from this LVLH state by eci_from_lvlh; undoing it rounds ECI
    # positions (~7e6 m) at ~1e-9 m, so 1e-6 m and 1e-6 m/s are generous and still exact.
    np.testing.assert_allclose(rel, [0.0, 1000.0, 0.0, 0.0, 0.0, 0.0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(sc.deputies[0].target.lvlh_state(sc.mean_motion, 0.0)[1], 500.0)


def test_yaml_path_loading(tmp_path, base):
    base["name"] = "from_file"
    base["deputies"][0]["initial"] = {"type": "ato", "separation_m": 250}
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(base))
    sc = load_scenario(path)
    assert sc.name == "from_file"
    rel = relative_state(*sc.initial_states(), sc.gravity)
    assert rel[1] == pytest.approx(250.0, abs=1e-6)
    # As a string path, and with the name defaulting to the file stem.
    del base["name"]
    path.write_text(yaml.safe_dump(base))
    assert load_scenario(str(path)).name == "mine"


def test_bad_yaml_file_and_unknown_name(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("chief: [unclosed\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match="neither a file nor a built-in"):
        load_scenario("no_such_scenario")


def _set(path: str, value):
    """Mutation: set the nested key a.b[0].c to value (or delete it when value is ...)."""

    def apply(d: dict) -> None:
        keys = path.replace("]", "").replace("[", ".").split(".")
        node = d
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        last = keys[-1]
        if value is ...:
            del node[last]
        else:
            node[last] = value

    return apply


def _duplicate_deputy(d: dict) -> None:
    d["deputies"].append(copy.deepcopy(d["deputies"][0]))


BAD = [
    ("eccentricity 1", _set("chief.e", 1.0), "chief.e"),
    ("eccentricity > 1", _set("chief.e", 1.5), "chief.e"),
    ("negative eccentricity", _set("chief.e", -0.1), "chief.e"),
    ("perigee below 100 km", _set("chief.perigee_alt_m", 90e3), "chief.perigee_alt_m"),
    ("unknown zonal degree", _set("gravity.zonals", [2, 7]), "gravity.zonals"),
    ("repeated zonal degree", _set("gravity.zonals", [2, 2]), "gravity.zonals"),
    ("duplicate deputy", _duplicate_deputy, "deputies[1].name"),
    (
        "negative accel_max",
        _set("deputies[0].thruster.accel_max_mps2", -1e-3),
        "deputies[0].thruster.accel_max_mps2",
    ),
    (
        "zero accel_max",
        _set("deputies[0].thruster.accel_max_mps2", 0.0),
        "deputies[0].thruster.accel_max_mps2",
    ),
    ("NaN inclination", _set("chief.i_deg", float("nan")), "chief.i_deg"),
    ("NaN tolerance", _set("maneuver.pos_tol_m", float("nan")), "maneuver.pos_tol_m"),
    ("NaN option", _set("maneuver.t1_s", float("nan")), "maneuver.t1_s"),
    (
        "infinite separation",
        _set("deputies[0].initial.separation_m", math.inf),
        "deputies[0].initial.separation_m",
    ),
    (
        "NaN in a nested option",
        _set("maneuver.gains", {"c1_sqrt_c2": float("nan")}),
        "maneuver.gains.c1_sqrt_c2",
    ),
    (
        "NaN in a vector",
        _set("deputies[0].initial", {"type": "lvlh", "r_m": [0, math.nan, 0], "v_mps": [0] * 3}),
        "deputies[0].initial.r_m[1]",
    ),
    (
        "negative position sigma",
        _set("deputies[0].navigation", {"pos_sigma_m": -1.0}),
        "deputies[0].navigation.pos_sigma_m",
    ),
    (
        "unknown navigation key",
        _set("chief.navigation", {"pos_sigma": 1.0}),
        "chief.navigation.pos_sigma",
    ),
    ("negative seed", _set("navigation_seed", -1), "navigation_seed"),
    (
        "isp without mass",
        _set("deputies[0].thruster", {"accel_max_mps2": 1e-3, "isp_s": 70.0}),
        "deputies[0].thruster.isp_s",
    ),
    (
        "negative mass",
        _set("deputies[0].thruster", {"accel_max_mps2": 1e-3, "mass_kg": -6.0}),
        "deputies[0].thruster.mass_kg",
    ),
    (
        "hyperbolic deputy",
        _set(
            "deputies[0].initial",
            {"type": "eci", "r_eci_m": [7e6, 0, 0], "v_eci_mps": [0, 11e3, 0]},
        ),
        "deputies[0].initial",
    ),
    (
        "deputy perigee below 100 km",
        _set(
            "deputies[0].initial",
            {"type": "eci", "r_eci_m": [6.9e6, 0, 0], "v_eci_mps": [0, 7.0e3, 0]},
        ),
        "deputies[0].initial",
    ),
    ("unknown top-level key", _set("bogus", 1), "scenario.bogus"),
    ("unknown chief key", _set("chief.colour", "red"), "chief.colour"),
    ("missing chief", _set("chief", ...), "chief"),
    ("unknown method", _set("maneuver.method", "magic"), "maneuver.method"),
    (
        "unknown formation type",
        _set("deputies[0].initial.type", "helix"),
        "deputies[0].initial.type",
    ),
    ("string number", _set("chief.e", "0.1"), "chief.e"),
    ("bool number", _set("chief.e", True), "chief.e"),
    ("no deputies", _set("deputies", []), "deputies"),
    ("unknown maneuver key", _set("maneuver.gainz", {}), "maneuver.gainz"),
    (
        "unknown thruster key",
        _set("deputies[0].thruster.acel_max_mps2", 1e-3),
        "deputies[0].thruster.acel_max_mps2",
    ),
    (
        "unknown gain",
        _set("maneuver.gains", {"c1_sqrt_c2": 1.0, "c6": 1.0}),
        "maneuver.gains.c6",
    ),
    ("missing gain", _set("maneuver.gains", {"c1_sqrt_c2": 1.0}), "maneuver.gains.c2_n2"),
    (
        "unknown formation key",
        _set("deputies[0].target.phase_deg", 0.0),
        "deputies[0].target.phase_deg",
    ),
    ("unknown desired", _set("maneuver.desired", "osculating"), "maneuver.desired"),
    ("string option", _set("maneuver.control_period_s", "10"), "maneuver.control_period_s"),
    ("number as bool", _set("maneuver.perturbation_terms", 1), "maneuver.perturbation_terms"),
    ("negative impulse time", _set("maneuver.t1_s", -1.0), "maneuver.t1_s"),
    (
        "formation_target not implemented",
        _set("formation_target", {"type": "pco_polygon", "radius_m": 1000}),
        "formation_target",
    ),
    (
        "lvlh vector of 2",
        _set("deputies[0].initial", {"type": "lvlh", "r_m": [1, 2], "v_mps": [0, 0, 0]}),
        "deputies[0].initial.r_m",
    ),
]


@pytest.mark.parametrize("mutate, key", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_rejected_naming_the_key(base, mutate, key):
    data = copy.deepcopy(base)
    mutate(data)
    with pytest.raises(ScenarioError) as info:
        load_scenario(data)
    message = str(info.value)
    assert message.startswith(f"{key}:"), message
    assert isinstance(info.value, FormationError) and isinstance(info.value, ValueError)


def test_nan_in_yaml_file_rejected(tmp_path, base):
    path = tmp_path / "nan.yaml"
    path.write_text(yaml.safe_dump(base).replace("e: 0.025", "e: .nan"))
    with pytest.raises(ScenarioError, match=r"chief\.e: must be finite"):
        load_scenario(path)


def test_lvlh_initial(base):
    r, v = [120.0, -340.0, 56.0], [0.1, -0.2, 0.05]
    sc = load_scenario(with_initial(base, {"type": "lvlh", "r_m": r, "v_mps": v}))
    rel = relative_state(*sc.initial_states(), sc.gravity)
    np.testing.assert_allclose(rel, r + v, rtol=0, atol=1e-6)


def test_eci_initial(base):
    sc0 = load_scenario(BUILTIN)
    chief = sc0.initial_states()[0]
    r = (chief[:3] + np.array([10.0, -20.0, 30.0])).tolist()
    v = (chief[3:] + np.array([0.01, 0.0, -0.02])).tolist()
    sc = load_scenario(with_initial(base, {"type": "eci", "r_eci_m": r, "v_eci_mps": v}))
    states = sc.initial_states()
    np.testing.assert_array_equal(states[0], chief)
    np.testing.assert_array_equal(states[1], r + v)


@pytest.mark.parametrize("phase_deg", [0.0, 30.0, 90.0, 200.0])
def test_pco_initial(base, phase_deg):
    rho = 800.0
    sc = load_scenario(
        with_initial(base, {"type": "pco", "radius_m": rho, "phase_deg": phase_deg})
    )
    rel = relative_state(*sc.initial_states(), sc.gravity)
    a0 = math.radians(phase_deg)
    n = sc.mean_motion
    # Sengupta 2003 Eq. 3.12 at t = 0, independent of relative_orbits.pco_state.
    expect = [
        rho / 2 * math.sin(a0),
        rho * math.cos(a0),
        rho * math.sin(a0),
        rho / 2 * n * math.cos(a0),
        -rho * n * math.sin(a0),
        rho * n * math.cos(a0),
    ]
    np.testing.assert_allclose(rel, expect, rtol=0, atol=1e-6)
    # Projected circle: y^2 + z^2 = rho^2 and x = z / 2.
    assert rel[1] ** 2 + rel[2] ** 2 == pytest.approx(rho**2, rel=1e-9)


def test_elements_delta_initial(base):
    delta = {"type": "elements_delta", "da_m": 50.0, "de": 1e-4, "di_deg": 0.01, "dM_deg": 0.02}
    sc = load_scenario(with_initial(base, delta))
    states = sc.initial_states()
    chief = elements_from_eci(states[0, :3], states[0, 3:])
    dep = elements_from_eci(states[1, :3], states[1, 3:])
    # Osculating elements round trip to ~1e-9 relative (test_elements); deltas are far above.
    assert dep.a_m - chief.a_m == pytest.approx(50.0, abs=1e-4)
    assert dep.e - chief.e == pytest.approx(1e-4, abs=1e-10)
    assert dep.i_rad - chief.i_rad == pytest.approx(math.radians(0.01), abs=1e-10)
    assert dep.raan_rad == pytest.approx(chief.raan_rad, abs=1e-10)
    # argp = 0 for the chief: compare argp + M, which stays well defined.
    assert ((dep.argp_rad + dep.M_rad) - (chief.argp_rad + chief.M_rad)) == pytest.approx(
        math.radians(0.02), abs=1e-9
    )
    # A sensible neighbour: within ~10 km, and not on top of the chief.
    rel = relative_state(states[0], states[1], sc.gravity)
    assert 100.0 < np.linalg.norm(rel[:3]) < 10e3


def test_chief_alternatives_agree(base):
    sc = load_scenario(BUILTIN)
    el = sc.chief_elements
    alt = copy.deepcopy(base)
    alt["chief"] = {"a_m": el.a_m, "e": 0.025, "i_deg": 97.6, "raan_deg": 99.56}
    np.testing.assert_allclose(load_scenario(alt).chief_r_eci_m, sc.chief_r_eci_m, atol=1e-6)
    eci = copy.deepcopy(base)
    eci["chief"] = {"r_eci_m": sc.chief_r_eci_m.tolist(), "v_eci_mps": sc.chief_v_eci_mps.tolist()}
    np.testing.assert_array_equal(load_scenario(eci).chief_v_eci_mps, sc.chief_v_eci_mps)
    both = copy.deepcopy(base)
    both["chief"]["a_m"] = el.a_m
    with pytest.raises(ScenarioError, match="either a_m or perigee_alt_m"):
        load_scenario(both)


def test_formation_target_on_one_deputy_says_what_is_missing(base):
    # Read since issue 13 (collocation, test_collocation.py has the rest); one deputy is
    # no formation.
    data = copy.deepcopy(base)
    data["formation_target"] = {"type": "pco_polygon", "radius_m": 1000}
    with pytest.raises(ScenarioError, match=r"^formation_target: needs at least two deputies"):
        load_scenario(data)


def test_options_hold_only_the_checked_keys_given(base):
    data = copy.deepcopy(base)
    data["maneuver"].update(t1_s=10, t2_s=1100, desired="mean", perturbation_terms=False)
    options = load_scenario(data).maneuver.options
    assert options == {
        "t1_s": 10.0,
        "t2_s": 1100.0,
        "desired": "mean",
        "perturbation_terms": False,
    }
    assert isinstance(options["t1_s"], float)


def test_option_defaults_in_the_table_are_the_readers_defaults():
    from formation_guidance.continuous_guidance import ContinuousConfig
    from formation_guidance.scenario import SECTIONS

    data = yaml.safe_load(builtin_scenarios()["sengupta_lowe_pco1000_pco2000_a0_j2j6"].read_text())
    man = data["maneuver"]
    for key in ("control_period_s", "desired", "desired_at_orbits", "perturbation_terms"):
        man.pop(key, None)
    sc = load_scenario(data)
    config = ContinuousConfig.from_spec(sc.guidance_spec("deputy1"))
    table = SECTIONS["maneuver"]
    for key in ("control_period_s", "desired", "desired_at_orbits", "oe_gain_scale"):
        assert getattr(config, key) == table.key(key).default, key
    assert config.perturbation_terms == table.key("perturbation_terms").default


@pytest.mark.parametrize(
    "content, message",
    [
        (bytes(range(256)), "not UTF-8 text"),
        ("name: café\n".encode("latin-1"), "not UTF-8 text"),
        (b"chief: [unclosed\n", "not valid YAML"),
        (b"- 1\n- 2\n", "a scenario must be a mapping, got a list"),
        (b"", "a scenario must be a mapping, got an empty document"),
    ],
    ids=["binary", "latin-1", "yaml syntax", "list", "empty"],
)
def test_unreadable_file_is_one_line_and_cli_exits_2(tmp_path, capsys, content, message):
    from formation_guidance import cli

    path = tmp_path / "bad.yaml"
    path.write_bytes(content)
    with pytest.raises(ScenarioError, match=message) as info:
        load_scenario(path)
    assert "\n" not in str(info.value)
    assert cli.main(["plan", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and message in captured.err, captured.err
    assert "Traceback" not in captured.err
