"""Wall time of the Eyer & Damaren 2009 optimisations, median of several runs.

    .venv/bin/python benchmarks/bench_stm.py [--repeat 3]

Per manoeuvre: the paper method (grid + SQP), the corrected re-optimisation and the chord
correction at the paper's Table 4 times (to Ex < 1e-3 m), each with its number of
nonlinear propagations, and the time of one propagation. Targets (issue 4): <= 3 s,
<= 5 s, <= 8 propagations. A fresh problem per run, so the chief ephemeris is included.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from formation_guidance.scenario import load_scenario
from formation_guidance.stm_corrected import correct_impulses, optimize_corrected
from formation_guidance.stm_paper import optimize_stm
from formation_guidance.two_impulse import TwoImpulseProblem

CASES = {
    "canx45_ato1000_ato500": (4.35, 4768.73),
    "canx45_ato500_pco50": (854.15, 5183.20),
    "canx45_pco50_pco100": (0.57, 1639.69),
}


def _timed(fn, repeat: int) -> tuple[float, int]:
    times, props = [], 0
    for _ in range(repeat):
        t0 = time.perf_counter()
        props = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), props


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(
        f"{'manoeuvre':24s} {'1 prop (s)':>10s} {'stm (s)':>8s} {'props':>5s} "
        f"{'corr (s)':>8s} {'props':>5s} {'chord props':>11s}"
    )
    for name, t_paper in CASES.items():
        sc = load_scenario(name)

        def problem(sc=sc):
            x = sc.initial_states()
            return TwoImpulseProblem.from_spec(sc.guidance_spec("deputy1"), x[0], x[1])

        p = problem()
        u = p.linear_impulses(*t_paper)
        p.overshoot([(t_paper, u)])  # warm-up (ephemeris)
        t_one, _ = _timed(lambda p=p, u=u, t=t_paper: len(p.overshoot([(t, u)])), args.repeat)
        t_stm, n_stm = _timed(lambda: optimize_stm(problem()).propagations, args.repeat)
        t_cor, n_cor = _timed(lambda: optimize_corrected(problem()).propagations, args.repeat)
        chord = correct_impulses(problem(), t_paper, tol_m=1e-3, vel_tol_mps=np.inf)
        print(
            f"{name:24s} {t_one:10.4f} {t_stm:8.2f} {n_stm:5d} {t_cor:8.2f} {n_cor:5d} "
            f"{chord.propagations:11d}"
        )


if __name__ == "__main__":
    main()
