"""Sengupta 2003 Sec. 5.4.1: optimal two-impulse reconfiguration in mean elements (Tables
5.1-5.3, Figs 5.1, 5.3), recomputed with formation_guidance.gauss_impulsive beside the thesis's
values, with solve times; then the impulses executed in the J2-J6 simulator, as the thesis
does (osculating -> mean, add dv, -> osculating) and as finite burns (the Burn schedule of the
planner), with the achieved PCO radius and phase against the target. Usage:
    python reports/sengupta_impulsive_report.py [--tables 5.1,5.2,5.3] [--no-flights]
                                                [--no-figures] [--accel-max A] [--out DIR]
                                                [--check-starts N]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from formation_guidance.elements import OrbitalElements
from formation_guidance.formation_design import desired_deputy_mean_elements
from formation_guidance.frames import relative_state
from formation_guidance.gauss_impulsive import (
    IMPULSE_MODELS,
    ReconfigurationProblem,
    fit_pco,
    fly_thesis_impulses,
    impulse_burns,
)
from formation_guidance.gravity import GravityModel
from formation_guidance.mean_elements import eci_from_mean_elements, propagate_mean
from formation_guidance.propagator import propagate
from formation_guidance.two_impulse import PLAN_INTEGRATOR

D = math.radians
LOW_E = OrbitalElements(7.1e6, 0.005, D(70.0), 0.0, 0.0, 0.0)
HIGH_E = OrbitalElements(42095.7e3, 0.8182, D(50.0), 0.0, 0.0, D(11.76))

# (alpha0_f deg, f_C1 deg, dv1 RTN, f_C2 deg, dv2 RTN), as printed. Table 5.1's dv_1h of the
# 70 and 80 deg rows is printed -0.102 and -0.111: a lost digit (the neighbours, |dv1| ~ |dv2|
# and our optimum say -1.02, -1.11); both readings are totalled below.
TABLE_5_1 = [
    (0, 0.00, (0.265, -0.001, 0.543), 179.52, (-0.263, 0.001, -0.512)),
    (10, 160.05, (-0.274, 0.001, -0.560), 339.96, (0.270, -0.001, 0.530)),
    (20, 142.08, (-0.296, 0.002, -0.606), 321.80, (0.290, -0.001, 0.575)),
    (30, 126.33, (-0.331, 0.003, -0.673), 305.94, (0.322, -0.001, 0.641)),
    (40, 112.73, (-0.372, 0.004, -0.754), 292.28, (0.361, -0.001, 0.721)),
    (50, 100.87, (-0.418, 0.004, -0.842), 280.40, (0.404, -0.001, 0.809)),
    (60, 90.34, (-0.464, 0.005, -0.932), 269.88, (0.449, -0.001, 0.902)),
    (70, 80.81, (-0.510, 0.006, -0.102), 260.36, (0.495, -0.000, 0.996)),
    (80, 72.02, (-0.554, 0.006, -0.111), 251.59, (0.540, 0.000, 1.088)),
    (90, 63.77, (-0.595, 0.006, -1.186), 243.36, (0.582, 0.001, 1.177)),
]
TYPO_5_1 = {70: (0.0, 0.0, -0.918), 80: (0.0, 0.0, -0.999)}  # added to dv1: -0.102 -> -1.020
TABLE_5_2 = [
    (0, 156.17, (0.102, -0.240, -0.260), 200.42, (0.021, 0.140, -0.171)),
    (10, 155.71, (0.130, -0.268, -0.310), 206.08, (-0.004, 0.086, -0.036)),
    (20, 146.32, (0.135, -0.246, -0.462), 217.78, (-0.006, 0.041, 0.039)),
    (30, 144.58, (0.091, -0.172, -0.568), 212.81, (0.012, 0.063, 0.167)),
    (40, 144.26, (0.053, -0.108, -0.665), 207.23, (0.019, 0.065, 0.286)),
    (50, 143.52, (0.013, -0.038, -0.770), 202.97, (0.025, 0.060, 0.388)),
    (60, 142.65, (-0.033, 0.042, -0.865), 199.67, (0.037, 0.054, 0.480)),
    (70, 141.77, (-0.087, 0.131, -0.942), 197.07, (0.055, 0.049, 0.564)),
    (80, 140.96, (-0.146, 0.225, -0.995), 194.96, (0.078, 0.046, 0.640)),
    (90, 140.20, (-0.206, 0.321, -1.017), 193.21, (0.104, 0.041, 0.705)),
]
TABLE_5_3 = [
    (0, 156.90, (0.517, -0.865, 0.133), 199.14, (-0.297, -0.139, -0.730)),
    (10, 155.74, (0.386, -0.697, -0.010), 198.67, (-0.166, 0.016, -0.587)),
    (20, 154.84, (0.256, -0.527, -0.153), 198.99, (-0.033, 0.171, -0.444)),
    (30, 157.47, (0.111, -0.334, -0.297), 202.56, (0.107, 0.328, -0.286)),
    (40, 156.36, (0.169, -0.383, -0.377), 201.71, (0.021, 0.196, -0.147)),
    (50, 155.00, (0.183, -0.366, -0.446), 209.48, (-0.008, 0.097, -0.024)),
    (60, 147.32, (0.151, -0.279, -0.509), 210.27, (-0.014, 0.049, 0.035)),
    (70, 144.03, (0.091, -0.169, -0.532), 206.97, (0.002, 0.052, 0.123)),
    (80, 143.62, (0.036, -0.072, -0.518), 203.89, (0.010, 0.042, 0.215)),
    (90, 142.95, (-0.011, 0.014, -0.489), 201.11, (0.011, 0.015, 0.286)),
]
# table -> (chief mean elements, rho_i, alpha0_i deg, rho_f, paper rows)
TABLES = {
    "5.1": (LOW_E, 1000.0, 0.0, 2000.0, TABLE_5_1),
    "5.2": (HIGH_E, 1e4, 0.0, 2e4, TABLE_5_2),
    "5.3": (HIGH_E, 1e4, 90.0, 2e4, TABLE_5_3),
}
J2J6 = GravityModel.with_degrees((2, 3, 4, 5, 6))


def paper_total(row, typo: bool = False) -> float:
    a0f, _, dv1, _, dv2 = row
    dv1 = np.add(dv1, TYPO_5_1[a0f]) if typo and a0f in TYPO_5_1 else np.asarray(dv1)
    return float(np.linalg.norm(dv1) + np.linalg.norm(dv2))


def problem(chief, rho_i, a0i_deg, rho_f, a0f_deg) -> ReconfigurationProblem:
    dep0 = desired_deputy_mean_elements(chief, rho_i, D(a0i_deg))
    return ReconfigurationProblem(chief, dep0, rho_f, D(a0f_deg))


def fmt_dv(dv) -> str:
    return "(" + ", ".join(f"{x:+.3f}" for x in dv) + ")"


def print_table(name: str) -> tuple[list[float], list[float]]:
    chief, rho_i, a0i, rho_f, rows = TABLES[name]
    print(
        f"\nTable {name}: a = {chief.a_m / 1e3:.1f} km, e = {chief.e}, "
        f"i = {math.degrees(chief.i_rad):.0f} deg, M0 = {math.degrees(chief.M_rad):.2f} deg; "
        f"{rho_i / 1e3:g} km (alpha0 {a0i:g}) -> {rho_f / 1e3:g} km"
    )
    print(
        "a0f | ours: f1     dv1 RTN (m/s)            f2     dv2 RTN (m/s)          total  "
        "| paper: f1     f2     total | diff   | coast f | solve cpu/wall s"
    )
    ours, paper, cpu, wall = [], [], [], []
    worst = 0.0
    for row in rows:
        a0f = row[0]
        s = problem(chief, rho_i, a0i, rho_f, a0f).solve()
        f1, f2 = np.degrees(s.f_chief_rad)
        tot_p = paper_total(row, typo=name == "5.1")
        diff = (s.dv_total_mps - tot_p) / tot_p
        if name == "5.1":
            worst = max(worst, abs(diff))
        ours.append(s.dv_total_mps)
        cpu.append(s.cpu_s)
        wall.append(s.wall_s)
        paper.append(tot_p)
        note = f" (as printed {paper_total(row):.3f})" if name == "5.1" and a0f in TYPO_5_1 else ""
        print(
            f"{a0f:3d} | {f1:7.2f} {fmt_dv(s.dv_rtn_mps[0])} {f2:7.2f} "
            f"{fmt_dv(s.dv_rtn_mps[1])} {s.dv_total_mps:6.3f} | {row[1]:7.2f} {row[3]:7.2f} "
            f"{tot_p:6.3f} | {100 * diff:+5.1f}% | "
            f"{math.degrees(s.f0_rad + s.phi_final_rad) % 360:7.2f} | {s.cpu_s:5.2f} "
            f"{s.wall_s:5.2f}"
            f"{'' if s.feasible else '  INFEASIBLE'}{note}"
        )
    if name == "5.1":
        print(f"  largest |total - paper| / paper: {100 * worst:.2f}% (target <= 5%)")
    print(f"  largest solve time: {max(cpu):.2f} s cpu, {max(wall):.2f} s wall (target <= 2 s)")
    return ours, paper


def more_starts(name: str, n_starts: int) -> None:
    """Each row solved again from ``n_starts`` seeds: how much cheaper (m/s) it gets."""
    chief, rho_i, a0i, rho_f, rows = TABLES[name]
    gain = []
    for row in rows:
        p = problem(chief, rho_i, a0i, rho_f, row[0])
        gain.append(p.solve().dv_total_mps - p.solve(n_starts=n_starts).dv_total_mps)
    print(f"  {n_starts} starts instead of the default: largest saving {max(gain):.2e} m/s")


def paper_impulses_feasibility(name: str) -> None:
    """The thesis's printed impulses flown in our mean-element model: the smallest Eq. 5.2
    residual over the coast end (3-digit rounding alone leaves metres at low e)."""
    chief, rho_i, a0i, rho_f, rows = TABLES[name]
    out = []
    for row in rows:
        a0f, f1, dv1, f2, dv2 = row
        if name == "5.1" and a0f in TYPO_5_1:
            dv1 = tuple(np.add(dv1, TYPO_5_1[a0f]))
        p = problem(chief, rho_i, a0i, rho_f, a0f)
        phi = np.mod(np.radians([f1, f2]) - p.f0_rad, 2 * np.pi)
        phi.sort()
        dv = np.array([dv1, dv2]) if np.radians(f1) >= p.f0_rad else np.array([dv2, dv1])
        ends = np.linspace(phi[1], 2 * np.pi, 400)
        res = [np.linalg.norm(p.residual(p.pack(phi, dv, e))) for e in ends]
        out.append(f"{a0f}: {min(res):.3g}")
    print(f"  paper's impulses in our model, min |Eq. 5.2 residual| (m) by a0f: {', '.join(out)}")


def flights(name: str, a0f: float, accel_max: float, out: Path | None = None) -> None:
    """The optimal impulses of one row flown in J2-J6: thesis scheme and finite burns, for
    every impulse model of the optimiser (Eq. 2.21 as the thesis; exact two-body jumps of the
    mean state; the physical jump of the osculating state, what the planner uses); the
    relative orbit over the orbit after the coast end read as a PCO
    (``fit_pco``) and against the target motion."""
    chief, rho_i, a0i, rho_f, _ = TABLES[name]
    print(
        f"\n  Table {name} alpha0_f = {a0f:g}: J2-J6 flights; target rho = {rho_f:g} m, alpha0 = "
        f"{a0f:g} deg; PCO read over the orbit after the coast; r_target: the target mean "
        f"elements at the coast end flown alone"
    )
    for impulse in IMPULSE_MODELS:
        p = dataclasses.replace(problem(chief, rho_i, a0i, rho_f, a0f), impulse=impulse)
        s = p.solve()
        mu, j2, re_m = p.mu, p.j2, p.re_m
        x_c = np.concatenate(eci_from_mean_elements(chief, mu, j2, re_m))
        x_d = np.concatenate(eci_from_mean_elements(p.deputy0, mu, j2, re_m))
        states0 = np.array([x_c, x_d])
        t_a = max(s.t_final_s, s.t_s[-1]) + 60.0
        t_b = t_a + chief.period_s(mu)
        grid = np.linspace(t_a, t_b, 721)
        impulses = list(zip(s.t_s, s.dv_rtn_mps, strict=True))
        thesis = fly_thesis_impulses(states0, 0.0, impulses, t_b, J2J6, t_eval=grid)
        burns = impulse_burns(p, s, accel_max, 0.0, t_b)
        finite = propagate(states0, 0.0, t_b, J2J6, burns, PLAN_INTEGRATOR, t_eval=grid)
        chief_f = propagate_mean(chief, s.t_final_s, mu, j2, re_m)
        x_tf = np.array(
            [
                np.concatenate(eci_from_mean_elements(chief_f, mu, j2, re_m)),
                np.concatenate(eci_from_mean_elements(s.deputy_final, mu, j2, re_m)),
            ]
        )
        ideal = propagate(x_tf, s.t_final_s, t_b, J2J6, (), PLAN_INTEGRATOR, t_eval=grid)
        ref = relative_positions(ideal.states)
        model = {"gauss": "Eq. 2.21", "kepler": "exact dv on the mean state"}.get(
            impulse, "dv on the osculating state (physical)"
        )
        print(f"    optimiser impulse model {model}: dv {s.dv_total_mps:.4f} m/s")
        for label, traj in (
            ("target mean elements alone", ideal),
            ("thesis scheme (mean dv)", thesis),
            (f"finite burns ({len(burns)} at {accel_max:g} m/s^2)", finite),
        ):
            fit = fit_pco(traj.states, J2J6, chief.a_m)
            d_phase = (fit.phase_deg - a0f + 180.0) % 360.0 - 180.0
            dev = np.max(np.linalg.norm(relative_positions(traj.states) - ref, axis=1))
            rel_err = 100 * (fit.radius_m / rho_f - 1)
            print(
                f"      {label:30s} rho {fit.radius_m:9.2f} m ({rel_err:+7.3f}%)"
                f"  alpha0 {fit.phase_deg:7.3f} deg ({d_phase:+7.3f} deg = "
                f"{100 * D(d_phase):+7.3f}% of rho)  fit rms {fit.rms_m:8.2f} m"
                f"  max |r - r_target| {dev:8.2f} m ({100 * dev / rho_f:.3f}% of rho)"
            )
        if out is not None and impulse == "osculating":
            whole = np.linspace(0.0, t_b, 1441)
            traj = propagate(states0, 0.0, t_b, J2J6, burns, PLAN_INTEGRATOR, t_eval=whole)
            theta_h_figure(name, a0i, a0f, relative_positions(traj.states), whole, s, out)


def planner_flight(scenario: str) -> None:
    """`formation plan` / `formation simulate` of a built-in gauss_impulsive scenario: the
    plan's nonlinear error at t_f and the PCO flown over the next orbit."""
    from formation_guidance.mean_elements import mean_elements_from_eci
    from formation_guidance.offline import plan_scenario
    from formation_guidance.scenario import load_scenario

    sc = load_scenario(scenario)
    t = time.perf_counter()
    (plan,) = plan_scenario(sc)
    wall = time.perf_counter() - t
    ev = plan.predicted
    x_f = propagate(sc.initial_states(), 0.0, sc.t_final_s, sc.gravity, plan.burns_on(1),
                    PLAN_INTEGRATOR).final  # fmt: skip
    grid = sc.t_final_s + np.linspace(0.0, sc.period_s, 361)
    traj = propagate(x_f, sc.t_final_s, grid[-1], sc.gravity, (), PLAN_INTEGRATOR, t_eval=grid)
    fit = fit_pco(traj.states, sc.gravity, mean_elements_from_eci(x_f[0, :3], x_f[0, 3:]).a_m)
    tgt = sc.deputies[0].target.params
    rho, a0 = tgt["radius_m"], math.degrees(tgt["phase_rad"])
    print(
        f"\n  planner on {scenario}: {len(plan.burns)} burns, dv {ev.dv_total_mps:.4f} m/s, "
        f"Ex at t_f {ev.Ex_m:.2f} m (tol {sc.maneuver.pos_tol_m:g} m per axis), "
        f"met {ev.meets(sc.maneuver.pos_tol_m, sc.maneuver.vel_tol_mps)}, plan {wall:.2f} s wall"
        f"\n    next orbit read as a PCO: rho {fit.radius_m:.2f} m "
        f"({100 * (fit.radius_m / rho - 1):+.3f}%), alpha0 {fit.phase_deg:.3f} deg "
        f"({100 * D(fit.phase_deg - a0):+.3f}% of rho), fit rms {fit.rms_m:.2f} m"
    )


def theta_h_figure(name, a0i, a0f, rel, t_s, sol, out: Path) -> None:
    """The flight's theta-h (y-z) projection, impulses marked (cf. Figs 5.2, 5.4)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot(rel[:, 1], rel[:, 2], lw=1)
    k = np.searchsorted(t_s, sol.t_s)
    ax.plot(rel[k, 1], rel[k, 2], "o", label="impulses")
    ax.plot(rel[[0, -1], 1], rel[[0, -1], 2], "s", label="start, end")
    ax.plot(0, 0, "kx")
    ax.set_aspect("equal")
    ax.set_xlabel("y along-track (m)")
    ax.set_ylabel("z orbit normal (m)")
    ax.set_title(f"Table {name}: alpha0 {a0i:g} -> {a0f:g} deg, finite burns, J2-J6")
    ax.legend(loc="upper right")
    ax.grid(True, alpha=0.3)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"theta_h_{name.replace('.', '_')}_a{a0f:g}.png"
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"    wrote {path}")


def relative_positions(states: np.ndarray) -> np.ndarray:
    """LVLH positions (K, 3) of the deputy in [chief, deputy] ECI samples (K, 2, 6)."""
    return np.array([relative_state(x[0], x[1], J2J6)[:3] for x in states])


def figure(name: str, a0is: list[float], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chief, rho_i, _, rho_f, _ = TABLES[name]
    a0fs = np.arange(0, 91, 10)
    fig, ax = plt.subplots(figsize=(6, 4))
    for a0i in a0is:
        tot = [problem(chief, rho_i, a0i, rho_f, a).solve().dv_total_mps for a in a0fs]
        ax.plot(a0fs, tot, "-o", ms=3, label=f"ours, alpha0_i = {a0i:g} deg")
    for tab, (_, _, a0i, _, rows) in TABLES.items():
        if TABLES[tab][0] is chief:
            paper = [paper_total(r, typo=tab == "5.1") for r in rows]
            ax.plot([r[0] for r in rows], paper, "x", label=f"Table {tab} (alpha0_i = {a0i:g})")
    ax.set_xlabel("alpha0_f (deg)")
    ax.set_ylabel("total dv (m/s)")
    fig_no = "5.1" if chief is LOW_E else "5.3"
    ax.set_title(f"Sengupta 2003 Fig. {fig_no}: total impulse, two impulses")
    ax.grid(True, alpha=0.3)
    ax.legend()
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"fig_{fig_no.replace('.', '_')}.png"
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"  wrote {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--tables", default="5.1,5.2,5.3")
    ap.add_argument("--no-flights", action="store_true")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--accel-max", type=float, default=0.01, help="finite burns, m/s^2")
    ap.add_argument("--out", default="out/sengupta_impulsive")
    ap.add_argument("--check-starts", type=int, default=0, help="re-solve from N starts")
    args = ap.parse_args()
    t0 = time.perf_counter()
    names = [t.strip() for t in args.tables.split(",") if t.strip()]
    for name in names:
        print_table(name)
        paper_impulses_feasibility(name)
        if args.check_starts:
            more_starts(name, args.check_starts)
    if not args.no_flights:
        for name in names:
            for a0f in (0.0, 90.0):
                flights(name, a0f, args.accel_max, None if args.no_figures else Path(args.out))
        planner_flight("sengupta_lowe_pco1000_pco2000_a0_gauss_impulsive")
    if not args.no_figures:
        out = Path(args.out)
        if "5.1" in names:
            figure("5.1", [0.0, 90.0], out)
        if "5.2" in names or "5.3" in names:
            figure("5.2", [0.0, 90.0], out)
    print(f"\ntotal wall time {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
