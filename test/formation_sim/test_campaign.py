"""Campaigns (formation_sim.campaign, docs/campaign.md): the file's validation, per-sample
seeds, identical rows through every executor, no sample lost when a worker dies, the
Parquet results and summary, and the CLI."""

from __future__ import annotations

import copy
import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from formation_guidance import cli
from formation_guidance.dispersions import perpendicular_basis
from formation_guidance.errors import ScenarioError
from formation_sim import campaign as cmp

pytest.importorskip("pyarrow")

# The CanX-4&5 ATO -> ATO manoeuvre at fixed impulse times (Eyer & Damaren 2009 Table 4):
# planning is one HCW solve, so the tests spend their time flying samples.
SCENARIO = {
    "name": "ato_fixed_times",
    "chief": {
        "perigee_alt_m": 550000, "e": 0.025, "i_deg": 97.6, "raan_deg": 99.56,
        "argp_deg": 0, "M_deg": 0,
    },
    "deputies": [
        {
            "name": "deputy1",
            "initial": {"type": "ato", "separation_m": 1000},
            "target": {"type": "ato", "separation_m": 500},
            "thruster": {"accel_max_mps2": 0.0008475},
        }
    ],
    "maneuver": {
        "method": "stm", "periods": 1, "pos_tol_m": 2.5, "vel_tol_mps": 0.1,
        "t1_s": 4.35, "t2_s": 4768.73,
    },
    "gravity": {"zonals": [2, 3, 4, 5, 6]},
}  # fmt: skip
DISPERSIONS = {
    "burn_start_s": 2.0,
    "thrust_magnitude_frac": 0.01,
    "pointing_deg": 0.1,
    "chief_a_m": 5.0,
    "formation_scale_frac": 0.01,
}


def _write(tmp_path: Path, **campaign) -> Path:
    (tmp_path / "scenario.yaml").write_text(yaml.safe_dump(SCENARIO))
    body = {"scenario": "scenario.yaml", "samples": 7, "seed": 7, "chunk": 3}
    body |= {"dispersions": DISPERSIONS} | campaign
    path = tmp_path / "campaign.yaml"
    path.write_text(yaml.safe_dump({"campaign": body}))
    return path


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A 7-sample campaign (chunks of 3), its nominal plan and its local rows."""
    camp = cmp.load_campaign(_write(tmp_path_factory.mktemp("camp")))
    nominal = cmp.nominal_plan(camp)
    return camp, nominal, cmp.run_campaign(camp, "local", nominal=nominal).rows


def _same_rows(a: dict, b: dict) -> None:
    assert list(a) == list(b)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"dispersions": {"burn_start": 1.0}}, r"campaign\.dispersions\.burn_start: unknown key"),
        ({"dispersions": {"pointing_deg": -1}}, r"dispersions\.pointing_deg: must be >= 0"),
        ({"samples": 0}, r"campaign\.samples: must be an integer >= 1"),
        ({"method": "lyapunov"}, r"campaign\.method: must be an impulsive method"),
        ({"method": "warp"}, r"campaign\.method: must be one of"),
        ({"replan": "yes"}, r"campaign\.replan: must be true, false or correct"),
        ({"deputy": "deputy9"}, r"campaign\.deputy: must be a deputy with a target"),
        ({"scenario": "nowhere.yaml"}, r"campaign\.scenario: scenario 'nowhere\.yaml'"),
        ({"speed": 3}, r"campaign\.speed: unknown key"),
    ],
)  # fmt: skip
def test_bad_campaign_files_name_the_key(tmp_path, change, message) -> None:
    with pytest.raises(ScenarioError, match=message):
        cmp.load_campaign(_write(tmp_path, **change))


def test_missing_keys_and_top_level(tmp_path) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump({"campaign": {"scenario": "canx45_ato1000_ato500"}}))
    with pytest.raises(ScenarioError, match=r"campaign\.samples: missing"):
        cmp.load_campaign(path)
    path.write_text(yaml.safe_dump({"scenario": "x", "samples": 3}))
    with pytest.raises(ScenarioError, match="one top-level key 'campaign'"):
        cmp.load_campaign(path)
    # The CLI: one line naming the key, exit 2, no traceback.
    path.write_text(yaml.safe_dump({"campaign": {"scenario": "canx45_ato1000_ato500"}}))
    assert cli.main(["campaign", "run", str(path), "-o", str(tmp_path / "o.parquet")]) == 2


def test_sample_seeds_are_spawned_children_and_independent_of_chunking(small) -> None:
    camp, nominal, rows = small
    children = np.random.SeedSequence(7).spawn(7)
    for i in (0, 3, 6):
        want = np.random.default_rng(children[i]).standard_normal(22)
        np.testing.assert_array_equal(cmp.sample_normals(7, i, 2), want)
    assert not np.array_equal(cmp.sample_normals(7, 1, 2), cmp.sample_normals(8, 1, 2))
    # The recorded inputs are sigma times those draws.
    z = cmp.sample_normals(7, 4, 2)
    assert rows["burn2_dt_s"][4] == pytest.approx(2.0 * z[14 + 4])
    assert rows["chief_da_m"][4] == pytest.approx(5.0 * z[12])
    # Another chunk size flies the same samples to the same rows (to integration round-off:
    # a case's steps are its own, only the batch it shares differs).
    other = cmp.run_campaign(dataclasses.replace(camp, chunk=7), "local", nominal=nominal).rows
    np.testing.assert_allclose(other["Ex_m"], rows["Ex_m"], rtol=0, atol=1e-6)
    np.testing.assert_array_equal(other["burn1_pointing_deg"], rows["burn1_pointing_deg"])


def test_dispersions_move_the_outcome_and_none_reproduce_the_plan(small, tmp_path) -> None:
    _camp, nominal, rows = small
    np.testing.assert_array_equal(rows["sample"], np.arange(7))
    assert rows["Ex_m"].std() > 0.1  # 2 s timing, 1% magnitude, 0.1 deg pointing errors
    assert np.all(rows["dv_mps"] > 0.8 * nominal.predicted.dv_total_mps)
    # Without dispersions every sample flies the plan: its predicted errors (the plan is
    # predicted with a looser integrator than the ensemble's: ~1e-5 m).
    calm = cmp.load_campaign(_write(tmp_path, dispersions={}, samples=3))
    res = cmp.run_campaign(calm, "local", nominal=nominal)
    want = nominal.predicted.err
    got = np.stack([res.rows[k] for k in ("x_err_m", "y_err_m", "z_err_m")], axis=1)
    np.testing.assert_allclose(got, np.broadcast_to(want[:3], (3, 3)), atol=1e-3)
    assert res.rows["dv_mps"] == pytest.approx(nominal.predicted.dv_total_mps, rel=1e-12)
    s = res.summary
    assert s["fraction_met"] == float(nominal.predicted.meets(2.5, 0.1))
    assert s["Ex_m"]["p50"] == pytest.approx(nominal.predicted.Ex_m, abs=1e-3)


def test_replan_correct_lands_samples_guidance_knows(small, tmp_path) -> None:
    """Formation-size and chief-orbit errors with perfect navigation: the batched correction
    re-targets every sample to within the tolerances; without replanning they miss."""
    _camp, nominal, _rows = small
    disp = {"formation_scale_frac": 0.05, "chief_a_m": 20.0}
    fixed = cmp.run_campaign(
        cmp.load_campaign(_write(tmp_path, dispersions=disp)), "local", nominal=nominal
    ).rows
    camp = cmp.load_campaign(_write(tmp_path, dispersions=disp, replan="correct"))
    rows = cmp.run_campaign(camp, "local", nominal=nominal).rows
    assert rows["planned"].all() and rows["constraints_met"].all()
    assert np.median(fixed["Ex_m"]) > 3 * np.median(rows["Ex_m"])
    np.testing.assert_array_equal(rows["formation_scale"], fixed["formation_scale"])
    assert np.all(rows["plan_time_s"] > 0)


def test_replan_true_plans_the_chunk_in_lockstep_with_identical_rows_everywhere(
    tmp_path,
) -> None:
    """replan: true with stm_corrected (times optimised): each chunk's planners run in
    lockstep (planning.plan_maneuvers); every sample is planned from its navigation states
    and the rows are the same through the process pool."""
    path = _write(
        tmp_path, samples=3, chunk=2, replan=True, method="stm_corrected",
        dispersions={"nav_pos_m": 0.5, "nav_vel_mps": 5e-4, "burn_start_s": 0.5},
    )  # fmt: skip
    scenario = copy.deepcopy(SCENARIO)
    for key in ("t1_s", "t2_s"):
        del scenario["maneuver"][key]
    (tmp_path / "scenario.yaml").write_text(yaml.safe_dump(scenario))
    camp = cmp.load_campaign(path)
    nominal = cmp.nominal_plan(camp)
    rows = cmp.run_campaign(camp, "local", nominal=nominal).rows
    assert rows["planned"].all() and np.all(rows["plan_time_s"] > 0)
    # Planned from wrong states: 0.5 mm/s of relative velocity error is metres after an orbit.
    assert np.all(np.isfinite(rows["Ex_m"])) and np.all(rows["Ex_m"] > 1.0)
    pool = cmp.run_campaign(camp, "processes", 2, nominal=nominal).rows
    _same_rows(*({k: r[k] for k in r if k != "plan_time_s"} for r in (pool, rows)))  # wall time


def test_robust_times_judge_candidates_on_the_campaign_samples(small) -> None:
    """The nominal candidate's percentiles are those of the campaign's own samples (common
    random numbers); the chosen times have the least p95, reported beside the nominal."""
    camp, nominal, rows = small
    rob = cmp.robust_times(camp, nominal, samples=7, candidates=4)
    assert rob.ex_p95_m[rob.nominal] == pytest.approx(np.percentile(rows["Ex_m"], 95), abs=1e-6)
    assert rob.ex_p95_m[rob.best] == rob.ex_p95_m.min()
    assert rob.t_s.shape[0] >= 2
    s = rob.summary()
    assert s["robust"]["Ex_p95_m"] <= s["nominal"]["Ex_p95_m"]
    assert s["nominal"]["t1_s"] == pytest.approx(4.35)


def test_processes_and_dask_give_identical_rows(small) -> None:
    camp, nominal, rows = small
    _same_rows(cmp.run_campaign(camp, "processes", 2, nominal=nominal).rows, rows)
    pytest.importorskip("dask.distributed")
    _same_rows(cmp.run_campaign(camp, "dask", 2, nominal=nominal).rows, rows)


def _dying_run_chunk(ctx, start, stop):
    """run_chunk, except that the first worker to fly chunk [3, 6) dies (os._exit)."""
    marker = Path(os.environ["CAMPAIGN_TEST_MARKER"])
    if start == 3 and not marker.exists():
        marker.write_text("died once\n")
        os._exit(1)
    return _REAL_RUN_CHUNK(ctx, start, stop)


_REAL_RUN_CHUNK = cmp.run_chunk


def test_a_worker_that_dies_loses_and_duplicates_no_sample(small, tmp_path, monkeypatch) -> None:
    camp, nominal, rows = small
    monkeypatch.setenv("CAMPAIGN_TEST_MARKER", str(tmp_path / "died"))
    # The pool's workers are forked: they see the patched function.
    monkeypatch.setattr(cmp, "run_chunk", _dying_run_chunk)
    got = cmp.run_campaign(camp, "processes", 2, nominal=nominal).rows
    assert (tmp_path / "died").exists()  # a worker did die
    _same_rows(got, rows)


def test_a_dask_worker_killed_mid_campaign_loses_no_sample(small) -> None:
    """A Dask worker killed while it flies a chunk (os._exit through the client): the
    scheduler reschedules its tasks (the nanny restarts it); the rows are all there, once."""
    dd = pytest.importorskip("dask.distributed")
    camp, nominal, _ = small
    camp = dataclasses.replace(camp, chunk=1)  # 7 tasks, so some are in flight at a kill
    want = cmp.run_campaign(camp, "local", nominal=nominal, progress=lambda n: None).rows
    with (
        dd.LocalCluster(
            n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
        ) as cluster,
        dd.Client(cluster) as client,
    ):
        killed = []

        async def die() -> None:  # a coroutine: run(wait=False) needs one
            os._exit(1)

        def kill_a_busy_worker(_n: int) -> None:
            busy = [w for w, keys in client.processing().items() if keys]
            if busy and not killed:
                client.run(die, workers=busy[:1], wait=False)
                killed.append(busy[0])

        got = cmp.run_campaign(
            camp, "dask", scheduler=cluster.scheduler_address, nominal=nominal,
            progress=kill_a_busy_worker,
        ).rows  # fmt: skip
    assert killed
    _same_rows(got, want)


def test_results_files_and_cli(small, tmp_path, capsys) -> None:
    camp_path = _write(tmp_path, samples=4)
    out = tmp_path / "out" / "res.parquet"
    assert cli.main(["campaign", "run", str(camp_path), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "4 samples" in printed and "meeting the tolerances" in printed
    rows, meta = cmp.read_results(out)
    summary = json.loads(cmp.summary_path(out).read_text())
    assert summary == meta["summary"]
    assert summary["samples"] == 4 and set(summary["Ex_m"]) >= {"p5", "p50", "p95"}
    assert meta["nominal_plan"]["method"] == "stm"
    np.testing.assert_array_equal(rows["sample"], np.arange(4))
    assert {"dv_mps", "Ex_m", "x_err_m", "vz_err_mps", "constraints_met", "plan_time_s"} <= set(
        rows
    )
    assert cli.main(["campaign", "report", str(out), "--studies", "none"]) == 0
    pngs = capsys.readouterr().out.split()
    assert pngs and all(Path(p).is_file() and Path(p).suffix == ".png" for p in pngs)
    assert cli.main(["campaign", "report", str(tmp_path / "nothing.parquet")]) == 2


def test_batched_relative_states_and_pointing_basis(small) -> None:
    from formation_guidance.frames import relative_state
    from formation_guidance.gravity import GravityModel

    rng = np.random.default_rng(2)
    x = small[0].scenario.initial_states()
    chief = x[0] + rng.normal(size=(5, 6)) * [1e3, 1e3, 1e3, 1.0, 1.0, 1.0]
    deputy = chief + rng.normal(size=(5, 6)) * [1e3, 1e3, 1e3, 1.0, 1.0, 1.0]
    model = GravityModel()
    want = np.array([relative_state(c, d, model) for c, d in zip(chief, deputy, strict=True)])
    # frames.relative_state on stacks (the campaign's batched form) is the per-pair function.
    np.testing.assert_allclose(relative_state(chief, deputy, model), want, atol=1e-9)
    for d in rng.normal(size=(6, 3)):
        d /= np.linalg.norm(d)
        e1, e2 = perpendicular_basis(d)
        basis = np.array([d, e1, e2])
        np.testing.assert_allclose(basis @ basis.T, np.eye(3), atol=1e-14)


def test_table6_both_executions_agree_at_zero_shift(small) -> None:
    """Table 6 as a campaign: both executions fly the plan itself at (0, 0) (its predicted
    Ex); with t1 = 4.35 s a -10 s shift is held at t0 in LVLH and clipped at t0 in ECI."""
    from formation_sim.campaign_report import table6

    camp, nominal, _ = small
    t6 = table6(camp, nominal)
    lvlh, eci = np.array(t6["lvlh_held_Ex_m"]), np.array(t6["eci_held_Ex_m"])
    assert lvlh[1, 1] == pytest.approx(nominal.predicted.Ex_m, abs=1e-3)
    assert eci[1, 1] == pytest.approx(nominal.predicted.Ex_m, abs=1e-3)
    assert t6["lvlh_t1_held_at_t0"][0] == [True] * 3 and not any(t6["lvlh_t1_held_at_t0"][1])
    # The clipped first burn loses thrust: far worse than any in-window shift.
    assert eci[0].min() > 3 * eci[1:].max()
    assert t6["paper_Ex_m"] is None  # not one of the paper's scenarios by name


def test_docs_list_every_campaign_key() -> None:
    text = (Path(__file__).parents[2] / "docs" / "campaign.md").read_text()
    for section in (cmp.CAMPAIGN_SECTION, cmp.DISPERSIONS_SECTION):
        for key in section.keys:
            assert f"`{key.name}`" in text, key.name
