"""The Simulator core (no ROS) stepping one orbit at 10 s steps: wall time per orbit and per
step for the CanX-4&5 pair and the twelve-deputy PCO ring, with held commands and the
navigation error model. This is the work formation-sim does per step besides DDS.

Run: ``.venv/bin/python benchmarks/bench_simulator.py``. Median of several runs.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from formation_guidance.scenario import load_scenario
from formation_sim.simulator import NavigationError, SimSettings, Simulator

RUNS = 5
STEP_S = 10.0


def _orbit(name: str, commanded: bool) -> tuple[float, int]:
    sc = load_scenario(name)
    sim = Simulator(sc, SimSettings(step_s=STEP_S))
    nav = NavigationError.from_scenario(sc)
    n_steps = int(sc.period_s // STEP_S)
    t = time.perf_counter()
    for k in range(n_steps):
        if commanded:
            for d in sc.deputies:
                sim.set_command(d.name, sim.t_s, np.array([1e-5, 2e-5 * (k % 3), 0.0]), "eci")
        nav.measure(sim.t_s, sim.states)
        sim.step()
    return time.perf_counter() - t, n_steps


def main() -> None:
    print(f"one orbit at {STEP_S:g} s steps, DOP853 rtol 1e-12 (SIM_INTEGRATOR); median of {RUNS}")
    print(
        f"{'scenario':22s} {'deputies':>8s} {'commands':>9s} {'wall s/orbit':>13s} {'ms/step':>8s}"
    )
    for name in ("canx45_ato1000_ato500", "pco_ring12_coast"):
        n_dep = len(load_scenario(name).deputies)
        for commanded in (False, True):
            runs = [_orbit(name, commanded) for _ in range(RUNS)]
            wall = statistics.median(r[0] for r in runs)
            steps = runs[0][1]
            print(
                f"{name:22s} {n_dep:8d} {'held' if commanded else 'none':>9s} "
                f"{wall:13.3f} {1e3 * wall / steps:8.2f}"
            )


if __name__ == "__main__":
    main()
