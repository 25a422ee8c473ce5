"""`formation design` (docs/cli.md): table, --json and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from formation_guidance.cli import main

CHIEF = ["--chief-elements", "7100000", "0.005", "70", "0", "0", "0"]
HYPERBOLIC = ["--chief-elements", "7e6", "1.5", "70", "0", "0", "0"]
CRITICAL = ["--chief-elements", "7100000", "0.01", "63.4", "0", "0", "0"]
ESCAPING = ["--chief-eci", "7000000", "0", "0", "0", "20000", "0"]


def test_table_names_the_method_and_prints_the_drift(capsys):
    assert main(["design", *CHIEF, "--formation", "pco:1000:90", "--method", "table32"]) == 0
    out = capsys.readouterr().out
    assert "by table32" in out and "predicted drift" in out
    assert "relative r_m" in out


def test_json_has_the_contract_fields_and_the_designed_state(capsys):
    argv = ["design", *CHIEF, "--formation", "pco:1000:90", "--method", "hcw", "--json"]
    assert main(argv) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["method"] == "hcw"
    assert set(j["chief"]) == {"r_eci_m", "v_eci_mps"} == set(j["deputy"])
    assert set(j["relative_lvlh"]) == {"r_m", "v_mps"}
    # HCW PCO at alpha0 = 90 deg (Eq. 3.12): x = rho / 2, z = rho at t = 0.
    np.testing.assert_allclose(j["relative_lvlh"]["r_m"], [500.0, 0.0, 1000.0], atol=1e-6)
    assert j["mean_elements"]["chief"]["a_m"] == pytest.approx(7100000.0, abs=1e-3)
    # HCW conditions ignore J2: the mean rates predict ~150 m per orbit along-track.
    assert abs(j["predicted_drift_m_per_orbit"]["along_track"]) > 100.0


def test_chief_eci_and_delta_formation(capsys):
    argv = ["design", "--chief-eci", "7300000", "0", "0", "0", "600", "8000"]
    argv += ["--formation", "delta:0.0001,0,0,0", "--method", "vadali1", "--json"]
    assert main(argv) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["chief"]["r_eci_m"] == [7300000.0, 0.0, 0.0]
    di = j["mean_elements"]["deputy"]["i_deg"] - j["mean_elements"]["chief"]["i_deg"]
    assert di == pytest.approx(np.degrees(1e-4), rel=1e-9)


@pytest.mark.parametrize(
    "argv, option",
    [
        ([*CHIEF, "--formation", "pco:-5:0", "--method", "hcw"], "--formation"),
        ([*CHIEF, "--formation", "ring:3", "--method", "hcw"], "--formation"),
        ([*CHIEF, "--formation", "delta:1,2,3", "--method", "hcw"], "--formation"),
        ([*CHIEF, "--formation", "ato:100", "--method", "magic"], "--method"),
        (["--formation", "ato:100", "--method", "hcw"], "--chief-elements"),
        ([*HYPERBOLIC, "--formation", "ato:1", "--method", "hcw"], "--chief-elements"),
        ([*CHIEF, "--formation", "ato:nan", "--method", "hcw"], "--formation"),
        ([*CRITICAL, "--formation", "ato:1", "--method", "hcw"], "--chief-elements"),
        ([*ESCAPING, "--formation", "ato:1", "--method", "hcw"], "--chief-eci"),
    ],
)
def test_bad_input_exits_2_with_one_line_naming_the_option(capsys, argv, option):
    assert main(["design", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and option in err[0], err


@pytest.mark.parametrize(
    "formation, method, words",
    [
        ("pco:1000:0", "table32", "Table 3.2"),
        ("pco:1000:0", "vadali2", "Table 3.2"),
        ("delta:0.0001,0,0,0", "vadali1", "vadali1"),
    ],
)
def test_geometry_a_method_cannot_handle_is_one_line_exit_2(capsys, formation, method, words):
    circular = ["--chief-elements", "7100000", "0", "45", "0", "0", "0"]
    assert main(["design", *circular, "--formation", formation, "--method", method]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
