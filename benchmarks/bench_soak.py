"""Soak in one process: the CanX-4&5 campaign (scenario ``canx45_campaign``; Eyer & Damaren
2009, Section 1; issue 16 item 7): 1000 m ATO for 50 orbits -> 500 m ATO, 50 orbits -> 50 m
PCO, 50 orbits -> 100 m PCO, 50 orbits, the sim core and the mission executive alternating
step by step (lockstep) as fast as possible, every step recorded to a bag. The same flight
with the real nodes over DDS is benchmarks/bench_soak_dds.py.

Prints per reconfiguration the window, planned and delivered delta-v, the achieved errors at
t_f and whether the tolerances were met; then steps, wall time, the process's peak RSS after
warm-up (the first reconfiguration) and at the end with the growth, and the bag check. Exit 0
only when every reconfiguration met its tolerances, memory grew < 10 % and the bag is
complete.

Run: ``.venv/bin/python benchmarks/bench_soak.py [--orbits 50] [--step 60] [--bag DIR]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from formation_guidance.mission import with_coasts
from formation_guidance.scenario import load_scenario
from formation_sim.mission import CAMPAIGN, fly_mission
from msgs_py import bag_check
from msgs_py.bag import BagWriter, bag_summary
from msgs_py.bag_tools import StateRecorder

NAMES = ("chief", "deputy1")


def run(orbits: float, step_s: float, bag: Path) -> int:
    sc = load_scenario(with_coasts(load_scenario(CAMPAIGN), orbits))
    wall0 = time.perf_counter()
    with BagWriter(bag) as writer:
        rec = StateRecorder(writer, NAMES)
        result = fly_mission(sc, step_s=step_s, hook=rec)
    wall = time.perf_counter() - wall0
    print(f"soak (one process): {CAMPAIGN}, {orbits:g} orbits per formation, step {step_s:g} s")
    print(f"{'reconfiguration':<24}{'t0 s':>10}{'t_f s':>10}{'dv plan':>10}{'dv flown':>10}"
          f"{'Ex m':>11}{'Ev m/s':>11}  met (tol 2.5 m, 0.1 m/s per axis)")  # fmt: skip
    for p in result.phases:
        o = p.outcome
        print(
            f"{o.name:<24}{o.t0_s:>10.1f}{o.t_final_s:>10.1f}{o.dv_planned_mps:>10.5f}"
            f"{p.dv_used_mps:>10.5f}{o.pos_err_m:>11.3e}{o.vel_err_mps:>11.3e}  {o.met}"
        )
    print(f"reconfigurations met: {sum(p.met for p in result.phases)} of {result.n_phases} "
          f"(target: all)")  # fmt: skip
    growth = result.memory_growth
    print(f"steps {result.steps}, sim time {result.t_end_s:.1f} s "
          f"({result.t_end_s / sc.period_s:.1f} orbits), wall {wall:.1f} s")  # fmt: skip
    mib0, mib1 = result.rss_kib_after_warmup / 1024, result.rss_kib_end / 1024
    print(f"peak RSS after warm-up {mib0:.1f} MiB, at the end {mib1:.1f} MiB: "
          f"growth {100 * growth:.2f} % (target < 10 %)")  # fmt: skip
    counts = bag_summary(bag).counts
    expected = result.steps + 1
    complete = all(counts.get(t) == expected for t in rec.topics)
    report = bag_check.check_bag(bag)
    state = "complete" if complete else "INCOMPLETE"
    print(f"bag {bag}: {sum(counts.values())} messages, {expected} per topic expected: "
          f"{state}; check {'OK' if report.ok else 'FAILED'}")  # fmt: skip
    ok = result.all_met and growth < 0.10 and complete and report.ok
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--orbits", type=float, default=50.0, help="orbits in each formation")
    ap.add_argument("--step", type=float, default=60.0, help="sim step (s)")
    ap.add_argument("--bag", type=Path, default=None, help="bag folder (default: a temp one)")
    args = ap.parse_args()
    if args.bag is not None:
        return run(args.orbits, args.step, args.bag)
    with tempfile.TemporaryDirectory() as tmp:
        return run(args.orbits, args.step, Path(tmp) / "soak")


if __name__ == "__main__":
    sys.exit(main())
