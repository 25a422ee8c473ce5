"""Cost of the unit-sphere relative motion model (Sengupta 2003 Eqs 3.31-3.43): 10 orbits at
1000 points, median of runs, per model variant. Target (issue 11): <= 0.05 s.

The osculating variant calls the scalar Brouwer map (mean_elements.osculating_from_mean)
once per point and spacecraft; the others are vectorised throughout.
Usage: python benchmarks/bench_unit_sphere.py [--runs N]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from formation_guidance.elements import OrbitalElements
from formation_guidance.formation_design import add_differences, pco_element_differences
from formation_guidance.unit_sphere import (
    geometric_motion,
    unit_sphere_motion,
    unit_sphere_motion_true_anomaly,
)

TARGET_S = 0.05


def _median_s(fn, runs: int) -> float:
    fn()  # warm-up: imports, caches
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    args = ap.parse_args()
    chief = OrbitalElements(7100e3, 0.005, math.radians(70), 0.0, 0.0, 0.0)
    deputy = add_differences(chief, pco_element_differences(chief, 1e3, 0.0))
    high = OrbitalElements(42095.7e3, 0.8182, math.radians(50), 0.0, 0.0, math.pi)
    high_d = add_differences(high, pco_element_differences(high, 20e3, 0.0))
    t = np.linspace(0.0, 10 * chief.period_s(), 1000)
    f = high.nu_rad + np.linspace(0.0, 20 * math.pi, 1000)
    cases = {
        "unit sphere, mean elements, exact Kepler": lambda: unit_sphere_motion(chief, deputy, t),
        "unit sphere, mean elements, series (Eqs 3.42-3.43)": lambda: unit_sphere_motion(
            chief, deputy, t, kepler="series"
        ),
        "unit sphere, true-anomaly form (Ch. 4), e = 0.8182": lambda: (
            unit_sphere_motion_true_anomaly(high, high_d, f)
        ),
        "geometric model (Eq. 3.17), mean elements": lambda: geometric_motion(chief, deputy, t),
        "unit sphere, osculating elements (Brouwer per point)": lambda: unit_sphere_motion(
            chief, deputy, t, elements="osculating"
        ),
    }
    print(f"10 orbits at 1000 points, median of {args.runs} runs (target <= {TARGET_S} s)")
    for label, fn in cases.items():
        s = _median_s(fn, args.runs)
        verdict = "meets" if s <= TARGET_S else "misses"
        print(f"  {label:55s} {s * 1e3:8.2f} ms  {verdict} target")


if __name__ == "__main__":
    main()
