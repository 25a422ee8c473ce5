"""``formation campaign report``: PNG figures of a campaign's results and the Eyer & Damaren
2009 studies of its manoeuvre, each as a campaign of the one implementation:

- ``histograms.png``: Ex and dv of the samples (from the Parquet rows);
- ``table6.png`` / ``table6.json``: Table 6, Ex with t1, t2 shifted by -10, 0, +10 s, both
  ways a late or early burn can be executed: the impulse held in the LVLH frame of the new
  start time (``stm_studies.timing_sensitivity``, as reports/eyer_damaren_report.py does)
  and the scheduled ECI direction held (what the simulator does with a late schedule:
  ``campaign.fly`` of the shifted burns);
- ``pareto.png``: dv against the position tolerance (Figs 6-8, ``stm_studies.pareto_front``);
- ``design_space.png``: HCW dv and nonlinear Ex over (t1, t2) (Figs 2-5, ``stm_paper.explore``);
- ``robust.png``: with study ``robust``, the p95 of Ex over (t1, t2) under the campaign's
  dispersions (``campaign.robust_times``) against the nominal plan.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from formation_guidance.errors import FormationError
from formation_guidance.planning import plan_from_dict
from formation_guidance.two_impulse import TwoImpulseProblem
from formation_sim.campaign import Campaign, fly, parse_campaign, read_results

STUDIES = ("table6", "pareto", "map", "robust")
SHIFTS_S = (-10.0, 0.0, 10.0)
PARETO_TOLS_M = (1.0, 1.5, 2.0, 2.5, 3.5, 5.0, 7.5, 10.0)
# Eyer & Damaren 2009 Table 6 as printed (rows dt1, columns dt2), where the scenario is theirs.
PAPER_TABLE6 = {
    "canx45_ato1000_ato500": ((68.2, 6.9, 58.0), (60.2, 2.71, 61.3), (55.3, 8.6, 64.6)),
    "canx45_ato500_pco50": ((71.1, 10.1, 76.6), (70.6, 3.29, 75.7), (68.9, 10.3, 74.8)),
    "canx45_pco50_pco100": ((5.7, 15.1, 30.6), (15.0, 3.49, 18.9), (34.2, 17.6, 9.8)),
}


def _plt():
    import matplotlib

    matplotlib.use("Agg")  # headless
    import matplotlib.pyplot as plt

    return plt


def _campaign(meta: dict[str, Any]) -> Campaign:
    """The campaign of a result file, with the scenario the file carries (not the disk's)."""
    from formation_guidance.scenario import load_scenario

    return parse_campaign(meta["campaign"], scenario=load_scenario(meta["scenario_source"]))


def _problem(camp: Campaign) -> TwoImpulseProblem:
    sc = camp.scenario
    x = sc.initial_states()
    spec = sc.guidance_spec(camp.deputy, camp.method)
    return TwoImpulseProblem.from_spec(spec, x[0], x[sc.deputy_index(camp.deputy)])


def table6(camp: Campaign, plan) -> dict[str, Any]:
    """Ex (m) (3, 3), rows dt1, columns dt2, for both executions of shifted burns."""
    from formation_guidance.stm_studies import timing_sensitivity

    if len(plan.burns) != 2:
        raise FormationError("table6: needs a plan of two burns")
    problem = _problem(camp)
    t_imp = (plan.burns[0].t_start_s, plan.burns[1].t_start_s)
    u = np.concatenate([b.dv_lvlh_mps for b in plan.burns])
    lvlh, clipped = timing_sensitivity(problem, t_imp, u, SHIFTS_S)
    sets = [
        [
            dataclasses.replace(plan.burns[0], t_start_s=t_imp[0] + d1).on(1),
            dataclasses.replace(plan.burns[1], t_start_s=t_imp[1] + d2).on(1),
        ]
        for d1 in SHIFTS_S
        for d2 in SHIFTS_S
    ]
    sc = camp.scenario
    x = sc.initial_states()[[0, sc.deputy_index(camp.deputy)]]
    m = len(sets)
    err, _, _ = fly(
        camp,
        np.broadcast_to(x, (m, 2, 6)).copy(),
        sets,
        np.broadcast_to(plan.target_lvlh_final, (m, 6)),
        plan.t0_s,
        plan.t_final_s,
    )
    eci = np.linalg.norm(err[:, :3], axis=1).reshape(3, 3)
    return {
        "shifts_s": list(SHIFTS_S),
        "t_imp_s": list(t_imp),
        "lvlh_held_Ex_m": lvlh.tolist(),
        "lvlh_t1_held_at_t0": clipped.tolist(),
        "eci_held_Ex_m": eci.tolist(),
        "paper_Ex_m": PAPER_TABLE6.get(camp.scenario.name),
    }


def _hist(rows: dict[str, NDArray], summary: dict[str, Any], path: Path) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key, label in ((axes[0], "Ex_m", "Ex (m)"), (axes[1], "dv_mps", "dv (m/s)")):
        v = rows[key][np.isfinite(rows[key])]
        ax.hist(v, bins=min(60, max(10, v.size // 20)), color="tab:blue", alpha=0.8)
        p95 = summary[key]["p95"]
        ax.axvline(p95, color="tab:red", ls="--", label=f"p95 {p95:.4g}")
        ax.set_xlabel(label)
        ax.set_ylabel("samples")
        ax.legend()
    axes[0].axvline(summary["pos_tol_m"], color="k", ls=":", label="tolerance")
    fig.suptitle(
        f"{summary['scenario']} / {summary['method']}: {summary['samples']} samples, "
        f"{100 * summary['fraction_met']:.1f}% within tolerances"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _table6_png(t6: dict[str, Any], path: Path) -> Path:
    plt = _plt()
    panels = [("impulse held in LVLH of the new start", t6["lvlh_held_Ex_m"]),
              ("scheduled ECI direction held", t6["eci_held_Ex_m"])]  # fmt: skip
    if t6["paper_Ex_m"]:
        panels.append(("Eyer & Damaren 2009 Table 6", t6["paper_Ex_m"]))
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.8))
    for ax, (title, ex) in zip(np.atleast_1d(axes), panels, strict=True):
        ex = np.asarray(ex, float)
        ax.imshow(np.log10(ex), cmap="viridis")
        for i in range(3):
            for j in range(3):
                ax.text(j, i, f"{ex[i, j]:.2f}", ha="center", va="center", color="w")
        ticks = [f"{s:+.0f}" for s in t6["shifts_s"]]
        ax.set_xticks(range(3), ticks)
        ax.set_yticks(range(3), ticks)
        ax.set_xlabel("dt2 (s)")
        ax.set_ylabel("dt1 (s)")
        ax.set_title(title, fontsize=9)
    fig.suptitle("Table 6: Ex (m) with the burn start times shifted")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _pareto_png(camp: Campaign, path: Path) -> tuple[Path, list[dict]]:
    from formation_guidance.stm_paper import default_grid, explore
    from formation_guidance.stm_studies import pareto_front

    problem = _problem(camp)
    space = explore(problem, *default_grid(problem))
    sols = pareto_front(problem, PARETO_TOLS_M, space)
    pts = [
        {"pos_tol_m": t, "dv_mps": s.dv_mps, "Ex_m": s.Ex_m, "feasible": bool(s.feasible)}
        for t, s in zip(PARETO_TOLS_M, sols, strict=True)
    ]
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    ok = [p for p in pts if p["feasible"]]
    ax.plot([p["pos_tol_m"] for p in ok], [p["dv_mps"] for p in ok], "o-", label="feasible")
    bad = [p for p in pts if not p["feasible"]]
    if bad:
        ax.plot([p["pos_tol_m"] for p in bad], [p["dv_mps"] for p in bad], "x", label="infeasible")
    ax.set_xlabel("position tolerance (m)")
    ax.set_ylabel("dv (m/s)")
    ax.set_title(f"Pareto frontier (Figs 6-8), {camp.scenario.name}, paper method")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path, pts


def _map_png(camp: Campaign, plan, path: Path) -> Path:
    from formation_guidance.stm_paper import default_grid, explore

    problem = _problem(camp)
    t1, t2 = default_grid(problem, per_period=40)
    space = explore(problem, t1, t2)
    ex = np.where(space.valid, np.linalg.norm(space.err[..., :3], axis=-1), np.nan)
    dv = np.where(space.valid, space.dv_mps, np.nan)
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    ext = (t2[0], t2[-1], t1[0], t1[-1])
    for ax, data, title in (
        (axes[0], dv, "HCW dv (m/s)"),
        (axes[1], np.log10(ex), "log10 Ex (m)"),
    ):
        im = ax.imshow(data, origin="lower", extent=ext, aspect="auto", cmap="viridis")
        fig.colorbar(im, ax=ax)
        if plan is not None and len(plan.burns) == 2:
            ax.plot(plan.burns[1].t_start_s - plan.t0_s, plan.burns[0].t_start_s - plan.t0_s,
                    "r*", ms=12, label="plan")  # fmt: skip
            ax.legend(loc="upper left")
        ax.set_xlabel("t2 (s)")
        ax.set_ylabel("t1 (s)")
        ax.set_title(title)
    feasible = space.violation(problem) <= 0.0
    if feasible.any():
        axes[1].contour(space.t2_s, space.t1_s, feasible.astype(float), [0.5], colors="w")
    note = "white: within tolerances" if feasible.any() else "no grid point within tolerances"
    fig.suptitle(f"Design space (Figs 2-5), {camp.scenario.name} ({note})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _robust_png(rob, name: str, path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    sc = ax.scatter(rob.t_s[:, 1], rob.t_s[:, 0], c=rob.ex_p95_m, cmap="viridis", s=60)
    fig.colorbar(sc, ax=ax, label="p95 of Ex (m)")
    for k, label, mark in ((rob.nominal, "nominal plan", "r*"), (rob.best, "robust", "wX")):
        text = f"{label}: p95 {rob.ex_p95_m[k]:.2f} m, dv {rob.dv_mps[k]:.4f} m/s"
        ax.plot(rob.t_s[k, 1], rob.t_s[k, 0], mark, ms=14, mec="k", label=text)
    ax.set_xlabel("t2 (s)")
    ax.set_ylabel("t1 (s)")
    ax.set_title(f"{name}: impulse times by p95 of Ex ({rob.samples} samples)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(results: str | Path, out_dir: str | Path | None, studies: str) -> list[Path]:
    """Write the report's PNGs (and table6.json, pareto.json) and return their paths."""
    results = Path(results)
    rows, meta = read_results(results)
    chosen = [] if studies.strip() in ("", "none") else [s.strip() for s in studies.split(",")]
    for s in chosen:
        if s not in STUDIES:
            raise FormationError(f"--studies: unknown study {s!r} (known: {', '.join(STUDIES)})")
    out = Path(out_dir) if out_dir else results.with_name(results.stem + "_report")
    out.mkdir(parents=True, exist_ok=True)
    paths = [_hist(rows, meta["summary"], out / "histograms.png")]
    if not chosen:
        return paths
    camp = _campaign(meta)
    plan = plan_from_dict(meta["nominal_plan"])
    if "table6" in chosen:
        t6 = table6(camp, plan)
        (out / "table6.json").write_text(json.dumps(t6, indent=2) + "\n")
        paths.append(_table6_png(t6, out / "table6.png"))
    if "pareto" in chosen:
        path, pts = _pareto_png(camp, out / "pareto.png")
        (out / "pareto.json").write_text(json.dumps(pts, indent=2) + "\n")
        paths.append(path)
    if "map" in chosen:
        paths.append(_map_png(camp, plan, out / "design_space.png"))
    if "robust" in chosen:
        from formation_sim.campaign import robust_times

        rob = robust_times(camp, plan)
        (out / "robust.json").write_text(json.dumps(rob.summary(), indent=2) + "\n")
        paths.append(_robust_png(rob, camp.scenario.name, out / "robust.png"))
    return paths
