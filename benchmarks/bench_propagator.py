"""Propagator benchmark: one CanX-4&5 orbit, chief + deputy, two finite burns, J2-J6.

Prints, per integrator: median wall time per orbit over several runs, RHS evaluations
(state-stack evaluations; a Picard pass over 25 nodes counts 25) and vectorised RHS calls,
the final position error against two references, and the speed ratio to the paper-style
baseline, a fixed-step RK4 at 0.1 s with burns switched at step boundaries, run in the same
process. References: scipy DOP853 at rtol 1e-13 (the issue's "tight reference") and this
module's DOP853 in extended precision (numpy longdouble, rtol 1e-17), which shows the
float64 round-off of the former. Then the ensemble: 1000 one-orbit cases with random burn
times and vectors in one call, against the single-case default propagator.

Run: ``.venv/bin/python benchmarks/bench_propagator.py [--runs 7] [--cases 1000]``.
Timings on a shared machine are noisy: compare the ratios, and the medians of several runs.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _timing import median_time

from formation_guidance.propagator import (
    ENSEMBLE_INTEGRATOR,
    Burn,
    IntegratorSettings,
    extended_precision_available,
    propagate,
    propagate_ensemble,
    propagate_reference,
)
from formation_guidance.scenario import load_scenario

BURNS = (
    Burn(1, 4.35, 51.57, (4e-4, 6e-4, 3e-4)),
    Burn(1, 4768.73, 51.54, (-5e-4, 2e-4, -6e-4)),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="runs per timing (median)")
    ap.add_argument("--cases", type=int, default=1000, help="ensemble size")
    ap.add_argument(
        "--rk4-reference",
        action="store_true",
        help="also compare against RK4 at 0.01 s with exact burn splits (slow, minutes)",
    )
    args = ap.parse_args()

    sc = load_scenario("canx45_ato1000_ato500")
    y0 = sc.initial_states()
    T = sc.period_s
    g = sc.gravity
    ref_x = propagate_reference(y0, 0.0, T, g, BURNS)
    if not extended_precision_available():
        print("warning: numpy longdouble is float64 here, the extended reference is not")
    tight = IntegratorSettings("scipy_dop853", rtol=1e-13, atol=1e-8)
    ref_s = propagate(y0, 0.0, T, g, BURNS, tight).final

    def err(a, b) -> float:
        return float(np.abs(a[:, :3] - b[:, :3]).max())

    if args.rk4_reference:
        t = time.perf_counter()
        ref_rk4 = propagate(y0, 0.0, T, g, BURNS, IntegratorSettings("rk4", step_s=0.01)).final
        default = propagate(y0, 0.0, T, g, BURNS).final
        print(
            f"RK4 0.01 s exact splits ({time.perf_counter() - t:.0f} s): vs extended "
            f"{err(ref_rk4, ref_x):.2e} m, vs scipy 1e-13 {err(ref_rk4, ref_s):.2e} m, "
            f"vs default {err(ref_rk4, default):.2e} m"
        )

    print(f"one orbit ({T:.1f} s), chief + 1 deputy, 2 finite burns, J2-J6; median of {args.runs}")
    print(f"scipy DOP853 rtol 1e-13 vs extended-precision DOP853: {err(ref_s, ref_x):.2e} m")
    base = IntegratorSettings("rk4_quantised", step_s=0.1)
    t_base, tr_base = median_time(lambda: propagate(y0, 0.0, T, g, BURNS, base), 1)
    rows = [
        ("picard (default)", IntegratorSettings(), args.runs),
        ("dop853 batched rtol 1e-13", IntegratorSettings("dop853", rtol=1e-13, atol=1e-8), 3),
        ("dop853 batched rtol 1e-11", IntegratorSettings("dop853", rtol=1e-11, atol=1e-5), 3),
        ("scipy dop853 rtol 1e-11", IntegratorSettings("scipy_dop853", rtol=1e-11, atol=1e-5), 3),
        ("scipy dop853 rtol 1e-13", tight, 3),
        ("rk4 1 s, burns split exactly", IntegratorSettings("rk4", step_s=1.0), 1),
    ]
    head = f"{'integrator':32s} {'wall s':>8s} {'RHS evals':>9s} {'calls':>6s}"
    print(f"{head} {'err vs ext m':>12s} {'err vs scipy':>12s} {'x faster':>8s}")
    results = [
        (name, s, *median_time(lambda s=s: propagate(y0, 0.0, T, g, BURNS, s), n))
        for name, s, n in rows
    ]
    results.append(("rk4 0.1 s, switched at steps", base, t_base, tr_base))
    for name, _s, wall, tr in results:
        print(
            f"{name:32s} {wall:8.4f} {tr.rhs_evals:9d} {tr.info['rhs_calls']:6d} "
            f"{err(tr.final, ref_x):12.2e} {err(tr.final, ref_s):12.2e} {t_base / wall:8.0f}"
        )

    m = args.cases
    rng = np.random.default_rng(1)
    amax = sc.deputies[0].thruster.accel_max_mps2
    cases = []
    for _ in range(m):
        d1, d2 = (rng.normal(size=3) for _ in range(2))
        cases.append(
            [
                Burn(
                    1,
                    rng.uniform(0, 1500),
                    rng.uniform(5, 60),
                    tuple(amax * d1 / np.linalg.norm(d1)),
                ),
                Burn(
                    1,
                    rng.uniform(3000, 5800),
                    rng.uniform(5, 60),
                    tuple(amax * d2 / np.linalg.norm(d2)),
                ),
            ]
        )
    print(f"\nensemble: {m} one-orbit cases (random burn times, durations, directions)")
    t_single = time.perf_counter()
    single = np.array([propagate(y0, 0.0, T, g, c).final for c in cases])
    t_single = time.perf_counter() - t_single
    print(f"{'integrator':32s} {'wall s':>8s} {'max pos diff vs single m':>25s}")
    print(f"{'single-case picard, a loop':32s} {t_single:8.3f} {0.0:25.2e}")
    for name, s, n in (
        (f"ensemble default ({ENSEMBLE_INTEGRATOR.method} rtol 1e-13)", None, 3),
        ("ensemble picard", IntegratorSettings(), 1),
    ):
        wall, out = median_time(lambda s=s: propagate_ensemble(y0, 0.0, T, g, cases, s), n)
        diff = float(np.abs(out[..., :3] - single[..., :3]).max())
        print(f"{name:32s} {wall:8.3f} {diff:25.2e}")


if __name__ == "__main__":
    main()
