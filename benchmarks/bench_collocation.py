"""Solve time of the three Lim & Bang 2008 cases (issue 13 target: <= 10 s each at mu = 0).

    .venv/bin/python benchmarks/bench_collocation.py [--runs 5]

Per case (the built-in scenarios lim_bang_case*): the median and worst wall time of
``collocation.solve`` over ``--runs`` runs at mu = 0 (the start search included), SLSQP
iterations, total fuel, the largest constraint residual (scaled by the radius) and the least
separation at the nodes and on the interpolated trajectory; then one run of each of the
paper's mu, lambda variants (warm started from mu = 0) with its time and whether the fuel
ratios came out as lambda_p (to 1e-3).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from formation_guidance.collocation import solve, with_weights
from formation_guidance.collocation_plan import problem_from_scenario
from formation_guidance.scenario import load_scenario

CASES = ("lim_bang_case1_triangle", "lim_bang_case2_pentagon", "lim_bang_case3_square")
# The mu, lambda_p columns of Tables 2-4 after mu = 0.
VARIANTS = {
    CASES[0]: ((1.2, (1, 1, 1)), (2.0, (1, 1, 1)), (2.0, (1, 1.2, 1))),
    CASES[1]: ((0.5, (1,) * 5), (2.0, (1,) * 5), (2.0, (1, 1.1, 0.9, 1, 1.1))),
    CASES[2]: ((2.0, (1,) * 4), (1.2, (1, 1.1, 0.9, 1.1)), (2.0, (0.9, 1.1, 0.9, 1.0))),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    print(f"{'case':26s} {'median_s':>8s} {'worst_s':>8s} {'iter':>5s} {'fuel_m2/s3':>11s} "
          f"{'resid':>8s} {'sep_node_m':>10s} {'sep_interp_m':>12s}")  # fmt: skip
    for name in CASES:
        prob = problem_from_scenario(load_scenario(name))
        walls, sol = [], None
        for _ in range(args.runs):
            t = time.perf_counter()
            sol = solve(prob)
            walls.append(time.perf_counter() - t)
        print(
            f"{name:26s} {statistics.median(walls):8.3f} {max(walls):8.3f} {sol.iterations:5d} "
            f"{sol.fuel_si.sum():11.4e} {sol.max_violation:8.1e} "
            f"{sol.min_node_separation_m:10.1f} {sol.min_interp_separation_m:12.1f}"
        )
        for mu, lam in VARIANTS[name]:
            t = time.perf_counter()
            v = solve(with_weights(prob, mu, tuple(map(float, lam))), warm=sol)
            wall = time.perf_counter() - t
            f = v.fuel_scaled
            met = np.allclose(f / f[0] * lam[0], lam, rtol=1e-3)
            print(
                f"  mu={mu:3.1f} lambda={lam}: {wall:6.3f} s, {v.iterations} iterations, "
                f"total {v.fuel_si.sum():.4e} m^2/s^3, residual {v.max_violation:.1e}, "
                f"ratios {'met' if met else 'NOT met'} ({np.round(f / f[0], 4).tolist()})"
            )


if __name__ == "__main__":
    main()
