"""Vadali, Schaub & Alfriend 1999 reproduced: the multi-impulse establishment (Table 1) and
the power-limited variable-Isp low-thrust example, beside the paper's values, with solve
times.

    PYTHONPATH=$PWD .venv/bin/python reports/vadali_report.py              # everything
    PYTHONPATH=$PWD .venv/bin/python reports/vadali_report.py --no-low-thrust
    PYTHONPATH=$PWD .venv/bin/python reports/vadali_report.py --starts 6

Table 1 is solved for the deputy read as "desired elements plus the stated errors" and for
the deputy vector the paper prints (docs/methods/vadali_multi_impulse.md says why both).
The low-thrust example is solved for the stated disturbance (100 m, 0.1 m/s per ECI axis)
and for one ten times smaller (docs/methods/low_thrust.md).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from formation_guidance.errors import PlanningError
from formation_guidance.kepler import true_from_mean
from formation_guidance.low_thrust import example_problem, solve_low_thrust
from formation_guidance.vadali_impulsive import (
    merged_impulses,
    solve_multi_impulse,
    table1_problem,
)

# Vadali 1999 Table 1 (km/s in the paper; m/s here) and its impulse times (s).
PAPER_TABLE1 = [
    (0.51e-4, 0.40e-4, 0.278e-2, 2.78e-3),
    (-0.57e-7, 0.442e-7, 0.758e-6, 7.62e-7),
    (0.153e-6, -0.125e-4, -0.26e-4, 2.92e-5),
    (-0.11e-7, 0.918e-8, -0.74e-8, 1.65e-8),
    (0.55e-4, -0.184e-4, 0.338e-2, 3.38e-3),
    (-0.42e-6, -0.51e-5, -0.98e-5, 1.11e-5),
]
PAPER_TIMES_S = [640.49, 813.467, 3863.48, 6014.13, 7169.23, 1047.85]
PAPER_TOTAL_MPS = 6.204
PAPER_TF_S = 11960.2
PAPER_LOW_THRUST = {"tf_s": 399.3, "fuel_kg": 0.0029, "peak_mps2": 0.0011}


def table1(starts: int) -> None:
    print("Vadali 1999 Table 1: multi-impulse establishment (mean elements, SLSQP)")
    print("paper (m/s):   #   radial    tangential  normal     total      t (s)")
    for k, (row, t) in enumerate(zip(PAPER_TABLE1, PAPER_TIMES_S, strict=True)):
        print(
            f"             {k + 1:2d} " + " ".join(f"{1e3 * v:10.6f}" for v in row) + f" {t:9.1f}"
        )
    print(f"paper total {PAPER_TOTAL_MPS:.3f} m/s, t_f {PAPER_TF_S:.0f} s")
    for printed in (False, True):
        p = table1_problem(printed_deputy=printed)
        t0 = time.perf_counter()
        sol = solve_multi_impulse(p, starts=starts)
        wall = time.perf_counter() - t0
        which = "printed deputy vector" if printed else "desired + stated errors"
        print(f"\nours ({which}); window {p.window_s:.0f} s, {starts} starts")
        print("               #   radial    tangential  normal     total      t (s)   theta (deg)")
        n = math.sqrt(p.mu / p.chief0.a_m**3)
        for k, (t, dv) in enumerate(merged_impulses(sol)):
            M = p.chief0.M_rad + n * t
            theta = math.degrees(p.chief0.argp_rad + float(true_from_mean(M, p.chief0.e))) % 360
            row = [*dv, float(np.linalg.norm(dv))]
            print(
                f"             {k + 1:2d} " + " ".join(f"{v:10.6f}" for v in row)
                + f" {t:9.1f} {theta:8.1f}"
            )  # fmt: skip
        err = 100 * (sol.dv_total_mps / PAPER_TOTAL_MPS - 1)
        print(
            f"total {sol.dv_total_mps:.3f} m/s ({err:+.1f}% vs paper; target within 5%), "
            f"t_f {sol.tf_s:.0f} s, terminal residual {sol.residual_km * 1e3:.2g} m, "
            f"{sol.iterations} SLSQP iterations, solve {wall:.1f} s"
        )


def low_thrust() -> None:
    print("\nVadali 1999 low-thrust example (Eqs 29-41, shooting on costates and t_f, SLSQP)")
    pt = PAPER_LOW_THRUST
    print(
        f"paper: t_f {pt['tf_s']} s, fuel {pt['fuel_kg']} kg, peak accel ~{pt['peak_mps2']} m/s^2,"
        " Isp 1200 s throughout"
    )
    print("assumed: m0 = 77 kg, eps = 0.5, P = 1 kW, Isp 1200-2500 s, g = 9.80665, J2 only")
    for pos, vel in ((100.0, 0.1), (10.0, 0.01)):
        p = example_problem(pos_m=pos, vel_mps=vel)
        t0 = time.perf_counter()
        try:
            s = solve_low_thrust(p)
        except PlanningError as exc:
            print(f"disturbance {pos:g} m, {vel:g} m/s per axis: {exc} "
                  f"({time.perf_counter() - t0:.1f} s)")  # fmt: skip
            continue
        print(
            f"disturbance {pos:g} m, {vel:g} m/s per axis: t_f {s.tf_s:.1f} s, fuel "
            f"{s.fuel_kg:.5f} kg, peak accel {s.peak_accel_mps2:.5f} m/s^2, Isp "
            f"{s.isp_range_s[0]:.0f}-{s.isp_range_s[1]:.0f} s, terminal residual "
            f"{s.residual_km * 1e3:.2g} m, lambda_m(t_f) {s.lam_m_final:.6f}, "
            f"{s.iterations} SLSQP iterations, solve {time.perf_counter() - t0:.1f} s"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=4, help="SLSQP starts for Table 1")
    ap.add_argument("--no-low-thrust", action="store_true")
    args = ap.parse_args()
    table1(args.starts)
    if not args.no_low_thrust:
        low_thrust()


if __name__ == "__main__":
    main()
