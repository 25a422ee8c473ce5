"""Seeded random LEO reconfigurations through ``plan_maneuver`` (stm_corrected): success by
category, re-simulated with PLAN_INTEGRATOR, dv against the impulsive optimum
(``linear_dv_estimate``: HCW impulses, burn lengths ignored, aimed at the nonlinear coast
miss) and wall time per plan.

The envelope of issue 10 (a 6750-7500 km, e 0.0005-0.03, any inclination, ATO or PCO of 50 m
to 2 km in either direction, 5e-4 to 5e-3 m/s^2, windows of 0.5 to 2 orbits). An interim
sweep for the finite-burn targeting; the official envelope generator is another tool's.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/bench_stm_envelope.py [--cases 24] [--seed 10]
        [--e-max 0.03] [-v]
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np

from formation_guidance.errors import PlanningError
from formation_guidance.planning import plan_maneuver
from formation_guidance.scenario import load_scenario
from formation_guidance.two_impulse import TwoImpulseProblem
from formation_sim.offline import simulate_scenario

try:  # absent before the finite-burn targeting: run against such a tree, no dv column
    from formation_guidance.finite_burn import demand, linear_dv_estimate
except ImportError:  # pragma: no cover
    demand = linear_dv_estimate = None


def formation(rng: np.random.Generator, kind: str) -> dict:
    size = float(np.exp(rng.uniform(np.log(50.0), np.log(2000.0))))
    if kind == "ato":
        return {"type": "ato", "separation_m": size * rng.choice([-1.0, 1.0])}
    return {"type": "pco", "radius_m": size, "phase_deg": float(rng.uniform(0, 360))}


def random_case(rng: np.random.Generator, k: int, e_max: float = 0.03) -> tuple[str, dict]:
    kinds = (rng.choice(["ato", "pco"]), rng.choice(["ato", "pco"]))
    a_m, e = float(rng.uniform(6750e3, 7500e3)), float(rng.uniform(0.0005, e_max))
    a_m = max(a_m, (6378137.0 + 250e3) / (1.0 - e))  # perigee 250 km or higher
    data = {
        "name": f"env{k:03d}",
        "chief": {
            "a_m": a_m,
            "e": e,
            "i_deg": float(rng.uniform(0, 180)),
            "raan_deg": float(rng.uniform(0, 360)),
            "argp_deg": float(rng.uniform(0, 360)),
            "M_deg": float(rng.uniform(0, 360)),
        },
        "deputies": [
            {
                "name": "deputy1",
                "initial": formation(rng, kinds[0]),
                "target": formation(rng, kinds[1]),
                "thruster": {
                    "accel_max_mps2": float(np.exp(rng.uniform(np.log(5e-4), np.log(5e-3))))
                },
            }
        ],
        "maneuver": {
            "method": "stm_corrected",
            "periods": float(rng.uniform(0.5, 2.0)),
            "pos_tol_m": 2.5,
            "vel_tol_mps": 0.1,
        },
        "gravity": {"zonals": [2, 3, 4, 5, 6]},
    }
    return f"{kinds[0]}->{kinds[1]}", data


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=24)
    ap.add_argument("--seed", type=int, default=10)
    ap.add_argument("--e-max", type=float, default=0.03, help="chief e up to this (0.03)")
    ap.add_argument("-v", "--verbose", action="store_true")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    table: dict[str, list[int]] = defaultdict(lambda: [0, 0, 0, 0])  # ok, refused, bad, n
    times = []
    ratios: dict[str, list[float]] = defaultdict(list)
    for k in range(args.cases):
        cat, data = random_case(rng, k, args.e_max)
        sc = load_scenario(data)
        x = sc.initial_states()
        t = time.perf_counter()
        try:
            plan = plan_maneuver(sc.guidance_spec("deputy1"), x[0], x[1])
            outcome, why = None, ""
        except PlanningError as exc:
            plan, outcome, why = None, 1, str(exc)
        times.append(time.perf_counter() - t)
        if plan is not None:
            e = simulate_scenario(sc, [plan])["errors_vs_target"]["deputy1"]
            met = sc.guidance_spec("deputy1").meets(np.r_[e["pos_err_m"], e["vel_err_mps"]])
            outcome = 0 if met else 2
            problem = TwoImpulseProblem.from_spec(sc.guidance_spec(), x[0], x[1])
            bound = linear_dv_estimate(problem, rhs=demand(problem)) if demand else np.nan
            ratios[cat].append(plan.predicted.dv_total_mps / bound)
            tg = plan.extra.get("targeting")
            how = "impulsive" if not tg else "lvlh" if tg["lvlh_held"] else "eci"
            why = f"{len(plan.burns)} burns ({how}), dv {plan.predicted.dv_total_mps:.4f}"
            why += f" = {ratios[cat][-1]:.2f} x impulsive, Ex {e['Ex_m']:.2e}"
        table[cat][outcome] += 1
        table[cat][3] += 1
        if args.verbose:
            word = ("ok", "refused", "MISSED")[outcome]
            print(f"{data['name']} {cat:9s} {times[-1]:6.2f}s {word:8s} {why}", flush=True)
    head = f"{'category':10s} {'cases':>6s} {'planned':>8s} {'refused':>8s} {'missed':>7s}"
    print(head + "  dv/impulsive (median, max)")
    tot = np.zeros(4, int)
    for cat in sorted(table):
        ok, ref, bad, n = table[cat]
        tot += table[cat]
        r = np.array(ratios[cat]) if ratios[cat] else np.full(1, np.nan)
        print(f"{cat:10s} {n:6d} {ok:8d} {ref:8d} {bad:7d}  {np.median(r):.2f} {r.max():.2f}")
    r = np.concatenate([v for v in ratios.values()] or [np.full(1, np.nan)])
    row = f"{'all':10s} {tot[3]:6d} {tot[0]:8d} {tot[1]:8d} {tot[2]:7d}"
    print(f"{row}  {np.median(r):.2f} {r.max():.2f}")
    t = np.array(times)
    print(f"plan time: median {np.median(t):.2f} s, worst {t.max():.2f} s")


if __name__ == "__main__":
    main()
