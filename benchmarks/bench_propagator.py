"""One-orbit propagation of the CanX-4&5 chief and deputy with two finite burns.

Prints the median wall time over several runs, RHS evaluations and the error against a
tight reference (DOP853 rtol 1e-13). Run: ``.venv/bin/python benchmarks/bench_propagator.py``.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from formation_guidance.scenario import load_scenario
from formation_sim.propagator import Burn, IntegratorSettings, propagate

RUNS = 7


def main() -> None:
    sc = load_scenario("canx45_ato1000_ato500")
    y0 = sc.initial_states()
    T = sc.period_s
    burns = [
        Burn(1, 4.35, 51.57, (4e-4, 6e-4, 3e-4)),
        Burn(1, 4768.73, 51.54, (-5e-4, 2e-4, -6e-4)),
    ]
    ref = propagate(y0, 0.0, T, sc.gravity, burns, IntegratorSettings(rtol=1e-13, atol=1e-8))
    print(f"one orbit ({T:.1f} s), chief + 1 deputy, 2 finite burns, J2-J6; median of {RUNS}")
    print(f"{'integrator':44s} {'wall s':>9s} {'RHS':>7s} {'pos err m':>11s}")
    for settings in (
        IntegratorSettings(rtol=1e-12, atol=1e-6),
        IntegratorSettings(rtol=1e-11, atol=1e-5),
        IntegratorSettings(method="rk4", step_s=1.0),
    ):
        times = []
        for _ in range(RUNS if settings.method != "rk4" else 3):
            t = time.perf_counter()
            tr = propagate(y0, 0.0, T, sc.gravity, burns, settings)
            times.append(time.perf_counter() - t)
        err = float(np.abs(tr.final[:, :3] - ref.final[:, :3]).max())
        print(
            f"{settings.describe():44s} {statistics.median(times):9.4f} {tr.rhs_evals:7d} "
            f"{err:11.2e}"
        )


if __name__ == "__main__":
    main()
