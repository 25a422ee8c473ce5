"""Eyer & Damaren 2009 reproduced: Tables 3-6 and the Pareto points (Figs 6-8) beside the
paper's numbers, then the corrected method (beyond the paper) and thrust-error sensitivity.

    .venv/bin/python reports/eyer_damaren_report.py            # everything (~1-2 min)
    .venv/bin/python reports/eyer_damaren_report.py --no-pareto
    .venv/bin/python reports/eyer_damaren_report.py --slsqp     # + plain SLSQP for comparison

Every optimisation prints its wall time and the number of nonlinear two-spacecraft
propagations it flew (the grid of the design space included).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from formation_guidance.baseline import baseline_maneuver, finite_burn_times
from formation_guidance.hcw import hcw_stm
from formation_guidance.scenario import load_scenario
from formation_guidance.stm_corrected import correct_impulses, optimize_corrected
from formation_guidance.stm_paper import default_grid, explore, optimize_stm
from formation_guidance.stm_studies import (
    pareto_front,
    thrust_error_sensitivity,
    timing_sensitivity,
)
from formation_guidance.two_impulse import PLAN_INTEGRATOR, TwoImpulseProblem

CASES = {
    "canx45_ato1000_ato500": "1000 m ATO -> 500 m ATO",
    "canx45_ato500_pco50": "500 m ATO -> 50 m PCO",
    "canx45_pco50_pco100": "50 m PCO -> 100 m PCO",
}
# Eyer & Damaren 2009, as printed.
TABLE3 = {  # baseline dv (m/s), Ex (m)
    "canx45_ato1000_ato500": (0.0559, 74.97),
    "canx45_ato500_pco50": (0.1152, 37.97),
    "canx45_pco50_pco100": (0.06749, 14.62),
}
TABLE4 = {  # dir1, dir2, (t1, t2), (Ton1, Ton2), dv, Ex
    "canx45_ato1000_ato500": (
        (0.8176, 0.5758, 0), (0.8267, -0.5626, 0), (4.35, 4768.73), (51.57, 51.54), 0.0880, 2.713
    ),
    "canx45_ato500_pco50": (
        (0.6574, 0.4199, -0.6258), (0.6259, -0.4107, -0.6631), (854.15, 5183.20),
        (73.47, 74.31), 0.1204, 3.297,
    ),
    "canx45_pco50_pco100": (
        (0.05133, -0.2309, -0.9716), (0.9210, 0.3891, 0.01863), (0.57, 1639.69),
        (63.93, 37.69), 0.0849, 3.491,
    ),
}  # fmt: skip
TABLE5 = {  # change in dv (m/s), % of total dv, change in Ex (m)
    "canx45_ato1000_ato500": (0.0321, 0.6188, -71.29),
    "canx45_ato500_pco50": (0.0052, 0.8467, -34.67),
    "canx45_pco50_pco100": (0.0174, 0.5970, -11.13),
}
TABLE6 = {  # rows dt1 = -10, 0, +10; columns dt2 = -10, 0, +10 (as the text reads them)
    "canx45_ato1000_ato500": ((68.2, 6.9, 58.0), (60.2, 2.71, 61.3), (55.3, 8.6, 64.6)),
    "canx45_ato500_pco50": ((71.1, 10.1, 76.6), (70.6, 3.29, 75.7), (68.9, 10.3, 74.8)),
    "canx45_pco50_pco100": ((5.7, 15.1, 30.6), (15.0, 3.49, 18.9), (34.2, 17.6, 9.8)),
}
# An independent implementation of the corrected method (issue 4): dv (m/s), Ex < 1e-4 m.
INDEPENDENT = {
    "canx45_ato1000_ato500": 0.0553,
    "canx45_ato500_pco50": 0.0786,
    "canx45_pco50_pco100": 0.0641,
}
TOTAL_DV = 14.22  # m/s, CanX-4&5 propellant (Section 7)
PARETO_TOLS = (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 7.5, 10.0)


def _problem(name: str) -> TwoImpulseProblem:
    sc = load_scenario(name)
    x = sc.initial_states()
    return TwoImpulseProblem.from_spec(sc.guidance_spec("deputy1"), x[0], x[1])


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _vec(v, fmt="{:8.4f}") -> str:
    return "[" + " ".join(fmt.format(c) for c in v) + "]"


def baseline_rows(name: str) -> dict:
    """Table 3: the baseline flown two ways (see formation_guidance/baseline.py)."""
    p = _problem(name)
    spec = load_scenario(name).guidance_spec()
    periods = p.duration_s * p.n / (2 * math.pi)
    bl = baseline_maneuver(spec, p.n, p.x0_lvlh, p.t0_s, p.tf_s, periods)
    p.x_target = bl.hcw_final
    # (a) the project's convention: a burn that would end after t_f ends at t_f.
    a = p.evaluate([p.burns(finite_burn_times(bl.impulses, p.accel_max_mps2, p.tf_s))])[0]
    # (b) every burn starts at its impulse time; the error is taken when the last one ends,
    # against the HCW landing state carried on to that time.
    last = max(bl.impulses, key=lambda i: i[0])
    t_end = last[0] + np.linalg.norm(last[1]) / p.accel_max_mps2
    q = _problem(name)
    q.tf_s, q.x_target = t_end, hcw_stm(p.n, t_end - p.tf_s) @ bl.hcw_final
    q._ephemeris = None
    b = q.evaluate([q.burns(bl.impulses)])[0]
    return {"dv": bl.dv_mps, "Ex_a": a.Ex_m, "Ex_b": b.Ex_m, "kind": bl.kind, "n": p.n}


def print_table3(rows: dict) -> None:
    print("\nTable 3 - baseline (Lovell & Tragesser 2004, Vaddi et al. 2005; Table 1)")
    print(
        f"{'manoeuvre':26s} {'dv ours':>9s} {'paper':>8s} {'Ex(a)':>8s} {'Ex(b)':>8s} "
        f"{'paper':>8s}"
    )
    for name, r in rows.items():
        dv_p, ex_p = TABLE3[name]
        print(
            f"{CASES[name]:26s} {r['dv']:9.5f} {dv_p:8.5f} {r['Ex_a']:8.2f} {r['Ex_b']:8.2f} "
            f"{ex_p:8.2f}"
        )
    print(
        "  Ex(a): a burn that would end after t_f ends at t_f; Ex(b): burns start at their\n"
        "  impulse times and Ex is taken when the last burn ends. Target: where the Table 1\n"
        "  impulses land in HCW (the scenario target for ATO->ATO and PCO->PCO; for ATO->PCO\n"
        "  Table 1 fixes the final phase). The paper does not say how it evaluated the last\n"
        "  burn or built the initial states, so its Ex need not match ours."
    )


def paper_method(name: str) -> dict:
    p = _problem(name)
    p.dcms([p.t0_s])  # the chief ephemeris, once (counted in the wall time below)
    t0 = time.perf_counter()
    p.propagations = 0
    space = explore(p, *default_grid(p))
    sol = optimize_stm(p, space=space)
    wall = time.perf_counter() - t0 + 0.0
    u = sol.u
    t_imp = (p.t0_s + sol.t1_s, p.t0_s + sol.t2_s)
    final = p.evaluate(
        [p.burns([(t_imp[0], u[:3]), (t_imp[1], u[3:])])], PLAN_INTEGRATOR
    )[0]  # fmt: skip
    at_paper = p.overshoot([(TABLE4[name][2], p.linear_impulses(*TABLE4[name][2]))])[0]
    return {
        "problem": p, "space": space, "sol": sol, "final": final, "wall": wall,
        "props": space.propagations + sol.propagations, "t_imp": t_imp, "at_paper": at_paper,
    }  # fmt: skip


def print_table4(res: dict) -> None:
    print("\nTable 4 - STM optimisation (paper method: Eq. 14 impulses, SQP over t1, t2)")
    for name, r in res.items():
        d1, d2, tp, tonp, dvp, exp_ = TABLE4[name]
        s, f, p = r["sol"], r["final"], r["problem"]
        ton = [
            np.linalg.norm(s.u[:3]) / p.accel_max_mps2,
            np.linalg.norm(s.u[3:]) / p.accel_max_mps2,
        ]
        met = f.meets(p.pos_tol_m, p.vel_tol_mps)
        print(f"  {CASES[name]}")
        print(f"    dir1 ours {_vec(_unit(s.u[:3]))}  paper {_vec(d1)}")
        print(f"    dir2 ours {_vec(_unit(s.u[3:]))}  paper {_vec(d2)}")
        print(
            f"    [t1, t2]   ours [{s.t1_s:8.2f}, {s.t2_s:8.2f}] s   "
            f"paper [{tp[0]:8.2f}, {tp[1]:8.2f}]"
        )
        print(
            f"    [Ton1,Ton2] ours [{ton[0]:7.2f}, {ton[1]:7.2f}] s   "
            f"paper [{tonp[0]:7.2f}, {tonp[1]:7.2f}]"
        )
        print(
            f"    dv ours {f.dv_total_mps:.4f} m/s  paper {dvp:.4f} "
            f"({100 * (f.dv_total_mps / dvp - 1):+.1f}%)   Ex ours {f.Ex_m:.3f} m  "
            f"paper {exp_:.3f}   constraints {'met' if met else 'NOT met'}"
        )
        print(f"    x~ {_vec(f.pos_err_m, '{:7.3f}')} m   v~ {_vec(f.vel_err_mps, '{:8.5f}')} m/s")
        print(
            f"    cost: {r['wall']:.2f} s wall, {r['props']} propagations "
            f"(grid {r['space'].propagations}, SQP {s.propagations}; starts {len(s.starts)})"
        )
        if "slsqp" in r:
            q = r["slsqp"]
            print(
                f"    plain scipy SLSQP from the same starts: dv {q.dv_mps:.4f}, Ex {q.Ex_m:.3f}, "
                f"feasible {q.feasible}, {q.propagations} SQP propagations, {q.wall_s:.2f} s"
            )
        e = r["at_paper"]
        print(
            f"    the paper's (t1, t2) in our simulator: x~ {_vec(e[:3], '{:7.3f}')} m, "
            f"Ex {np.linalg.norm(e[:3]):.3f} m"
        )


def print_table5(base: dict, res: dict) -> None:
    print("\nTable 5 - paper method minus baseline")
    print(
        f"{'manoeuvre':26s} {'d dv':>9s} {'paper':>8s} {'% total':>8s} {'paper':>7s} "
        f"{'d Ex(a)':>9s} {'paper':>8s}"
    )
    tot_o = tot_b = 0.0
    for name in res:
        f, b = res[name]["final"], base[name]
        ddv, pct, dex = TABLE5[name]
        tot_o += f.dv_total_mps
        tot_b += b["dv"]
        print(
            f"{CASES[name]:26s} {f.dv_total_mps - b['dv']:+9.4f} {ddv:+8.4f} "
            f"{100 * f.dv_total_mps / TOTAL_DV:8.4f} {pct:7.4f} "
            f"{f.Ex_m - b['Ex_a']:+9.2f} {dex:+8.2f}"
        )
    print(
        f"  total: ours {100 * tot_o / TOTAL_DV:.3f}% of {TOTAL_DV} m/s (paper 2.063%), "
        f"baseline {100 * tot_b / TOTAL_DV:.3f}% (paper 1.678%)"
    )


def print_table6(res: dict) -> None:
    print("\nTable 6 - Ex (m) with t1, t2 shifted by -10, 0, +10 s (rows dt1, columns dt2)")
    for name, r in res.items():
        p, s = r["problem"], r["sol"]
        ex, clipped = timing_sensitivity(p, r["t_imp"], s.u)
        print(
            f"  {CASES[name]}"
            + ("  (* t1 held at t0: the shift is before the start)" if clipped.any() else "")
        )
        for k, dt1 in enumerate((-10, 0, 10)):
            ours = " ".join(f"{ex[k, j]:7.2f}{'*' if clipped[k, j] else ' '}" for j in range(3))
            paper = " ".join(f"{v:6.2f}" for v in TABLE6[name][k])
            print(f"    dt1 {dt1:+3d}: ours {ours}   paper {paper}")


def print_pareto(res: dict, base: dict) -> None:
    print("\nFigs 6-8 - Pareto points (paper method, position tolerance swept; same grid)")
    for name, r in res.items():
        p = r["problem"]
        t0, n0 = time.perf_counter(), p.propagations
        sols = pareto_front(p, PARETO_TOLS, r["space"])
        print(
            f"  {CASES[name]}  ({time.perf_counter() - t0:.1f} s, {p.propagations - n0} "
            f"propagations for {len(PARETO_TOLS)} tolerances)"
        )
        print(f"    {'tol (m)':>8s} {'dv (m/s)':>9s} {'Ex (m)':>8s} {'feasible':>9s}")
        for tol, s in zip(PARETO_TOLS, sols, strict=True):
            print(f"    {tol:8.1f} {s.dv_mps:9.4f} {s.Ex_m:8.3f} {s.feasible!s:>9s}")
        print(f"    baseline: dv {base[name]['dv']:.4f}, Ex {base[name]['Ex_a']:.2f}")


def print_corrected(res: dict) -> dict:
    print("\nBeyond the paper - corrected impulses, (t1, t2) re-optimised with the correction")
    print(
        f"{'manoeuvre':26s} {'dv':>8s} {'/Tab4':>6s} {'indep.':>7s} {'Ex (m)':>9s} "
        f"{'t1':>7s} {'t2':>8s} {'end-tf':>7s} {'props':>5s} {'wall':>6s}"
    )
    out = {}
    for name in res:
        p = _problem(name)
        p.dcms([p.t0_s])
        t0 = time.perf_counter()
        c = optimize_corrected(p)
        wall = time.perf_counter() - t0
        t_imp = c.correction.t_imp
        f = p.evaluate([p.burns([(t_imp[0], c.u[:3]), (t_imp[1], c.u[3:])])], PLAN_INTEGRATOR)[0]
        end = t_imp[1] + np.linalg.norm(c.u[3:]) / p.accel_max_mps2 - p.tf_s
        out[name] = (p, t_imp, c.u, f)
        print(
            f"{CASES[name]:26s} {f.dv_total_mps:8.5f} {f.dv_total_mps / TABLE4[name][4]:6.3f} "
            f"{INDEPENDENT[name]:7.4f} {f.Ex_m:9.2e} {c.t1_s:7.2f} {c.t2_s:8.2f} {end:7.2f} "
            f"{c.propagations:5d} {wall:6.2f}"
        )
    print("  goal: Ex < 0.01 m and dv <= 0.8 x Table 4; end-tf: second burn end minus t_f (s)")
    return out


def print_chord(res: dict) -> None:
    print("\nImpulse correction at the paper's Table 4 times (Ex history, propagations)")
    for name in res:
        p = _problem(name)
        t = TABLE4[name][2]
        for method in ("chord", "broyden", "newton"):
            c = correct_impulses(p, t, method=method, tol_m=1e-3, vel_tol_mps=np.inf)
            hist = " ".join(f"{e:.2e}" for e in c.Ex_history_m)
            print(f"  {CASES[name]:26s} {method:6s} {c.propagations:3d} props  Ex: {hist}")


def print_thrust_errors(res: dict, corrected: dict) -> None:
    print("\nThrust errors - Ex (m) with 1% magnitude error / 0.1 deg pointing error (worst case)")
    print(f"{'manoeuvre':26s} {'method':14s} {'nominal':>9s} {'1% mag':>8s} {'0.1 deg':>8s}")
    for name, r in res.items():
        p = r["problem"]
        s = thrust_error_sensitivity(p, r["t_imp"], r["sol"].u)
        print(
            f"{CASES[name]:26s} {'stm':14s} {s['nominal_Ex_m']:9.3f} "
            f"{s['magnitude_Ex_m']:8.3f} {s['pointing_Ex_m']:8.3f}"
        )
        pc, t_imp, u, _ = corrected[name]
        s = thrust_error_sensitivity(pc, t_imp, u)
        print(
            f"{CASES[name]:26s} {'stm_corrected':14s} {s['nominal_Ex_m']:9.2e} "
            f"{s['magnitude_Ex_m']:8.3f} {s['pointing_Ex_m']:8.3f}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-pareto", action="store_true", help="skip the Pareto sweep")
    ap.add_argument(
        "--slsqp", action="store_true", help="also run plain scipy SLSQP (~1 min more)"
    )
    args = ap.parse_args()
    p = _problem("canx45_ato1000_ato500")
    T = 2 * math.pi / p.n
    print(
        f"CanX-4&5 (Table 2), J2-J6, U_max {p.accel_max_mps2} m/s^2. HCW rate n = sqrt(mu/a^3) "
        f"= {p.n:.6e} rad/s, T = {T:.1f} s (paper: T = 5955 s).\nSearch integrator "
        f"{p.settings.describe()}; every reported plan re-flown with {PLAN_INTEGRATOR.describe()}."
    )
    base = {name: baseline_rows(name) for name in CASES}
    print_table3(base)
    res = {name: paper_method(name) for name in CASES}
    if args.slsqp:
        for r in res.values():
            r["slsqp"] = optimize_stm(r["problem"], space=r["space"], solver="slsqp")
    print_table4(res)
    print_table5(base, res)
    print_table6(res)
    if not args.no_pareto:
        print_pareto(res, base)
    corrected = print_corrected(res)
    print_chord(res)
    print_thrust_errors(res, corrected)


if __name__ == "__main__":
    main()
