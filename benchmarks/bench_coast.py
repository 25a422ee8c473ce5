"""Coast benchmark: a 20-orbit two-spacecraft J2-J6 coast (benchmarks/coast20_j2j6.yaml).

Prints (issue 14 item 5), each figure against its target:
- in-process: median wall time of the propagation (``propagate``) for the numpy DOP853 at
  the plan tolerance (the reference path, what flies plans) and for the compiled Taylor
  kernel (heyoka, extra ``fast``; what ``formation simulate`` flies for a coast by default,
  ``--integrator auto``), each with its final position difference from a tight reference
  (this module's DOP853 in extended precision, rtol 1e-17, or scipy DOP853 at rtol 1e-13
  with ``--quick-reference``); target <= 20 ms within 1 mm;
- whole process: median wall time and CPU time (user + sys of the child) of
  ``formation simulate`` as a subprocess (several runs), for every ``--integrator`` choice,
  and the ratio to Basilisk's RK4 at 1 s on the same run (4.5 s measured on this machine,
  issue 14; Basilisk is not installed here, so that figure is quoted, not re-measured);
  targets 7x (<= 0.64 s) and 15x (<= 0.30 s). Where the environment sets
  PYTHONDONTWRITEBYTECODE (this workplace does) each choice is also run with a bytecode
  cache, as an installed package has. The load average is printed: on a loaded machine
  wall times stretch, CPU times much less (the fastest run is printed beside the median).

Run: ``.venv/bin/python benchmarks/bench_coast.py [--runs 7]``. Timings on a shared machine
are noisy: compare ratios and medians.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _timing import median_time

from formation_guidance.planning import PLAN_INTEGRATOR
from formation_guidance.propagator import (
    TAYLOR_INTEGRATOR,
    IntegratorSettings,
    extended_precision_available,
    propagate,
    propagate_reference,
)
from formation_guidance.scenario import load_scenario
from formation_guidance.taylor_kernel import available as taylor_available
from formation_sim.offline import simulate_scenario

SCENARIO = Path(__file__).with_name("coast20_j2j6.yaml")
BASILISK_RK4_1S_S = 4.5  # issue 14: Basilisk RK4 at 1 s, same run, this machine
TARGET_INPROCESS_S = 0.020  # issue 14: in-process coast
TARGET_DR_M = 1e-3  # issue 14: agreement with a tight reference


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
        propagate(
            y0, 0.0, 1.0, g, (), TAYLOR_INTEGRATOR
        )  # compile (first run on a machine) or load
        cases.append(("Taylor kernel (heyoka) tol 1e-15", TAYLOR_INTEGRATOR, "taylor"))
    else:
        print("heyoka not installed (extra 'fast'): Taylor kernel skipped")
    print("\nin-process propagation (median of runs):")
    for label, settings, name in cases:
        runs = args.runs if settings.method == "taylor" else max(3, args.runs // 2)
        wall, traj = median_time(lambda s=settings: propagate(y0, 0.0, t1, g, (), s), runs)
        err = float(np.abs(traj.final[:, :3] - ref[:, :3]).max())
        ok = wall <= TARGET_INPROCESS_S and err <= TARGET_DR_M
        verdict = f"[{_verdict(ok)}]" if name == "taylor" else "(reference path)"
        print(f"  {label:44s} {wall * 1e3:9.2f} ms   |dr| vs reference {err:.2e} m   {verdict}")
    if taylor_available():
        # The whole offline flight of `formation simulate` (its default for a coast), kernel
        # already loaded: propagation, LVLH finals, result dict.
        wall, res = median_time(
            lambda: simulate_scenario(sc, None, None, TAYLOR_INTEGRATOR), args.runs
        )
        got = np.array([res["final"][n]["r_eci_m"] for n in sc.spacecraft_names])
        err = float(np.abs(got - ref[:, :3]).max())
        ok = wall <= TARGET_INPROCESS_S and err <= TARGET_DR_M
        label = "simulate_scenario, Taylor (the default coast)"
        verdict = f"[{_verdict(ok)}]"
        print(f"  {label:44s} {wall * 1e3:9.2f} ms   |dr| vs reference {err:.2e} m   {verdict}")
    print(f"  target: <= {TARGET_INPROCESS_S * 1e3:.0f} ms, |dr| <= {TARGET_DR_M * 1e3:.0f} mm")
    _whole_process(args.runs)


def _whole_process(n_runs: int) -> None:
    """`formation simulate` as a subprocess, every --integrator choice; the first line per
    choice runs in this environment as it is, the second (when this environment sets
    PYTHONDONTWRITEBYTECODE, so that every module of the package is compiled from source at
    every start) with a bytecode cache as an installed package has (pip writes one), kept
    in a temporary PYTHONPYCACHEPREFIX so the source tree stays clean."""
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root)}
    envs = [("as run here", env)]
    tmp = tempfile.TemporaryDirectory(prefix="bench_coast_pyc_")
    if os.environ.get("PYTHONDONTWRITEBYTECODE"):
        cached = {k: v for k, v in env.items() if k != "PYTHONDONTWRITEBYTECODE"}
        envs.append(("bytecode cached", {**cached, "PYTHONPYCACHEPREFIX": tmp.name}))
    print(
        f"\nwhole process, `formation simulate {SCENARIO.relative_to(root)}` "
        f"(median of {n_runs} runs; load {os.getloadavg()[0]:.1f}); targets: "
        f"<= {BASILISK_RK4_1S_S / 7:.2f} s (7x Basilisk's RK4 at 1 s, {BASILISK_RK4_1S_S} s), "
        f"<= {BASILISK_RK4_1S_S / 15:.2f} s (15x):"
    )

    def child(cmd: list[str], child_env: dict[str, str]) -> tuple[float, float]:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.perf_counter()
        subprocess.run(cmd, env=child_env, check=True, capture_output=True)
        wall = time.perf_counter() - t
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        return wall, cpu

    choices = ["auto", "dop853"] + (["taylor"] if taylor_available() else [])
    for name in choices:
        cmd = [sys.executable, "-m", "formation_guidance.cli", "simulate", str(SCENARIO)]
        cmd += ["-o", os.devnull] + ([] if name == "auto" else ["--integrator", name])
        flag = "(default)" if name == "auto" else f"--integrator {name}"
        for label, child_env in envs:
            child(cmd, child_env)  # warm the file cache (and the bytecode cache)
            runs = [child(cmd, child_env) for _ in range(n_runs)]
            wall = statistics.median(r[0] for r in runs)
            cpu = statistics.median(r[1] for r in runs)
            print(
                f"  {flag:20s} {label:15s} wall {wall:6.3f} s = "
                f"{BASILISK_RK4_1S_S / wall:5.1f}x faster than Basilisk "
                f"[7x {_verdict(wall <= BASILISK_RK4_1S_S / 7)}, "
                f"15x {_verdict(wall <= BASILISK_RK4_1S_S / 15)}]   "
                f"CPU {cpu:6.3f} s ({BASILISK_RK4_1S_S / cpu:5.1f}x); "
                f"fastest run {min(r[0] for r in runs):6.3f} s"
            )
    if taylor_available():
        label, child_env = envs[-1]
        phases = [_phases(child_env) for _ in range(n_runs)]
        start = [child([sys.executable, "-c", "pass"], child_env)[0] for _ in range(n_runs)]
        parts = [("interpreter", statistics.median(start))]
        parts += [(k, statistics.median(p[k] for p in phases)) for k in phases[0]]
        print(f"  where the default run's time goes ({label}, medians, in-process clock):")
        print("    " + ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in parts))
    tmp.cleanup()


PHASES = """
import json, sys, time
t = [time.perf_counter()]
import numpy
t.append(time.perf_counter())
from formation_guidance import cli
from formation_guidance.propagator import TAYLOR_INTEGRATOR as taylor, propagate
from formation_guidance.scenario import load_scenario
from formation_sim.offline import simulate_scenario
t.append(time.perf_counter())
import heyoka
t.append(time.perf_counter())
sc = load_scenario(sys.argv[1])
t.append(time.perf_counter())
propagate(sc.initial_states(), 0.0, 1.0, sc.gravity, (), taylor)
t.append(time.perf_counter())
result = simulate_scenario(sc, None, None, taylor)
t.append(time.perf_counter())
text = json.dumps(result, indent=2)
t.append(time.perf_counter())
names = ["numpy", "package modules", "heyoka", "scenario", "kernel from cache", "coast",
         "JSON"]
print(json.dumps({n: b - a for n, a, b in zip(names, t, t[1:])}))
"""


def _phases(env: dict[str, str]) -> dict[str, float]:
    """Seconds of each phase of a default coast run, timed inside a fresh interpreter."""
    cmd = [sys.executable, "-c", PHASES, str(SCENARIO)]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def _verdict(ok: bool) -> str:
    return "met" if ok else "NOT met"


if __name__ == "__main__":
    main()
