"""Coast benchmark: a 20-orbit two-spacecraft J2-J6 coast (benchmarks/coast20_j2j6.yaml).

Prints (issue 14 item 5):
- in-process: median wall time of the propagation (``propagate``) for the numpy DOP853 at
  the plan tolerance (what ``formation simulate`` flies by default) and for the compiled
  Taylor kernel (heyoka, extra ``fast``; what ``formation simulate --integrator taylor``
  flies), each with its final position difference from a tight reference (this module's
  DOP853 in extended precision, rtol 1e-17, or scipy DOP853 at rtol 1e-13 with
  ``--quick-reference``);
- whole process: median wall time and CPU time (user + sys of the child) of
  ``formation simulate`` as a subprocess (several runs), for both integrators, and the ratio
  to Basilisk's RK4 at 1 s on the same run (4.5 s measured on this machine, issue 14;
  Basilisk is not installed here, so that figure is quoted, not re-measured). The load
  average is printed: on a loaded machine wall times stretch, CPU times much less.

Run: ``.venv/bin/python benchmarks/bench_coast.py [--runs 7]``. Timings on a shared machine
are noisy: compare ratios and medians.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from _timing import median_time

from formation_guidance.planning import PLAN_INTEGRATOR
from formation_guidance.propagator import (
    IntegratorSettings,
    extended_precision_available,
    propagate,
    propagate_reference,
)
from formation_guidance.scenario import load_scenario
from formation_guidance.taylor_kernel import available as taylor_available

SCENARIO = Path(__file__).with_name("coast20_j2j6.yaml")
BASILISK_RK4_1S_S = 4.5  # issue 14: Basilisk RK4 at 1 s, same run, this machine
TAYLOR = IntegratorSettings("taylor", rtol=1e-15)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="runs per timing (median)")
    ap.add_argument(
        "--quick-reference", action="store_true", help="scipy DOP853 rtol 1e-13 as reference"
    )
    args = ap.parse_args()
    sc = load_scenario(SCENARIO)
    y0, t1, g = sc.initial_states(), sc.t_final_s, sc.gravity
    print(f"20-orbit coast: {t1:.0f} s, 2 spacecraft, J2-J6")
    if args.quick_reference or not extended_precision_available():
        ref_name = "scipy DOP853 rtol 1e-13"
        tight = IntegratorSettings("scipy_dop853", rtol=1e-13, atol=1e-8)
        ref = propagate(y0, 0.0, t1, g, (), tight).final
    else:
        ref_name = "extended-precision DOP853 rtol 1e-17"
        ref = propagate_reference(y0, 0.0, t1, g)
    print(f"reference: {ref_name}")
    cases = [("numpy DOP853 rtol 1e-12 (plan integrator)", PLAN_INTEGRATOR, "dop853")]
    if taylor_available():
        propagate(y0, 0.0, 1.0, g, (), TAYLOR)  # compile (first run on a machine) or load
        cases.append(("Taylor kernel (heyoka) tol 1e-15", TAYLOR, "taylor"))
    else:
        print("heyoka not installed (extra 'fast'): Taylor kernel skipped")
    print("\nin-process propagation (median of runs):")
    for label, settings, _ in cases:
        runs = args.runs if settings.method == "taylor" else max(3, args.runs // 2)
        wall, traj = median_time(lambda s=settings: propagate(y0, 0.0, t1, g, (), s), runs)
        err = float(np.abs(traj.final[:, :3] - ref[:, :3]).max())
        print(f"  {label:44s} {wall * 1e3:9.2f} ms   |dr| vs reference {err:.2e} m")
    print(
        f"\nwhole process, `formation simulate` (median of runs; load {os.getloadavg()[0]:.1f}):"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}

    def child(cmd: list[str]) -> tuple[float, float]:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.perf_counter()
        subprocess.run(cmd, env=env, check=True, capture_output=True)
        wall = time.perf_counter() - t
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        return wall, cpu

    for _label, _, name in cases:
        cmd = [sys.executable, "-m", "formation_guidance.cli", "simulate", str(SCENARIO)]
        cmd += ["-o", os.devnull, "--integrator", name]
        child(cmd)  # warm the file cache
        runs = [child(cmd) for _ in range(args.runs)]
        wall = statistics.median(r[0] for r in runs)
        cpu = statistics.median(r[1] for r in runs)
        print(
            f"  --integrator {name:8s} wall {wall:6.3f} s "
            f"({BASILISK_RK4_1S_S / wall:5.1f}x faster "
            f"than Basilisk RK4 1 s, {BASILISK_RK4_1S_S} s), CPU {cpu:6.3f} s "
            f"({BASILISK_RK4_1S_S / cpu:5.1f}x)"
        )
    wall, cpu = child([sys.executable, "-c", "import numpy"])
    print(f"  (python + numpy start-up alone: wall {wall:.3f} s, CPU {cpu:.3f} s)")


if __name__ == "__main__":
    main()
