"""Soak over DDS: the CanX-4&5 campaign (scenario ``canx45_campaign``; Eyer & Damaren 2009,
Section 1; issue 16 item 7) flown by the real nodes: formation-sim, formation-guidance and
formation-recorder as separate processes, the sim in lockstep with the guidance, as fast as
possible (formation_sim/mission_dds.py).

Prints, each against its target: per reconfiguration the plan window, planned delta-v and the
errors at t_f against the tolerances (2.5 m, 0.1 m/s per axis); steps and wall time; per
process the RSS at warm-up (once the first reconfiguration is over), the largest after it and
the last, with the growth (target < 10 %); per per-step topic the messages and distinct sim
times in the bag against the steps of the run, and the bag check. Exit 0 only when all hold.
Four formations are joined by three reconfigurations; there is no initial acquisition.

Run: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST .venv/bin/python benchmarks/bench_soak_dds.py
[--orbits 50] [--step 60] [--out DIR] [--domain N]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import yaml

from formation_guidance.mission import with_coasts
from formation_guidance.scenario import load_scenario
from formation_sim.mission import CAMPAIGN
from formation_sim.mission_dds import MissionFlight, fly_mission_dds

MEMORY_LIMIT = 0.10


def report(f: MissionFlight) -> bool:
    """Print every figure against its target; True when all are met."""
    sc = f.scenario
    print(f"soak over DDS: {sc.name}, step {f.step_s:g} s, lockstep, as fast as possible")
    print(f"{'reconfiguration':<24}{'t0 s':>11}{'t_f s':>11}{'dv plan':>10}{'Ex m':>11}"
          f"{'Ev m/s':>11}  met (tol 2.5 m, 0.1 m/s per axis)")  # fmt: skip
    phases = f.phases()
    for p in phases:
        print(
            f"{p['scenario']:<24}{p['t0_s']:>11.1f}{p['t_final_s']:>11.1f}"
            f"{p['dv_planned_mps']:>10.5f}{p['achieved_Ex_m']:>11.3e}"
            f"{p['achieved_Ev_mps']:>11.3e}  {p['met']}"
        )
    n = len(sc.mission.phases)
    print(f"reconfigurations met: {sum(p['met'] for p in phases)} of {n} (target: {n} of {n})")
    print(f"guidance: {f.guidance_status.get('message', 'no status')}")
    print(f"sim: {f.sim_status.get('message', 'no status')}; exit codes {f.codes} "
          "(target: all 0)")  # fmt: skip
    planned = sum(float(p["dv_planned_mps"]) for p in phases)
    dv_ok = abs(f.dv_delivered_mps() - planned) <= 1e-6 * max(planned, 1e-9)
    print(f"delta-v delivered by the sim {f.dv_delivered_mps():.6f} m/s, planned "
          f"{planned:.6f} m/s (target: equal)")  # fmt: skip
    per_step_ms = 1e3 * f.flight_wall_s / max(f.steps - 1, 1)
    print(f"steps {f.steps}, sim time {sc.t_final_s:.1f} s ({sc.t_final_s / sc.period_s:.1f} "
          f"orbits); flight wall (first to last step in the bag) {f.flight_wall_s:.1f} s, "
          f"{per_step_ms:.2f} ms/step, {sc.t_final_s / f.flight_wall_s:.0f} x real time; "
          f"processes start to stop {f.wall_s:.1f} s")  # fmt: skip
    growth = f.memory_growth()
    mem_ok = f.warm_wall_ns is not None
    for m in f.memory:
        warm, peak, last, g = (
            m.growth(f.warm_wall_ns) if f.warm_wall_ns is not None else (0, 0, 0, float("nan"))
        )
        mem_ok = mem_ok and g < MEMORY_LIMIT
        print(f"RSS {m.name:<9} warm-up {warm / 1024:7.1f} MiB, largest after {peak / 1024:7.1f}"
              f" MiB, last {last / 1024:7.1f} MiB: growth {100 * g:6.2f} % (target < "
              f"{100 * MEMORY_LIMIT:g} %), {len(m.samples)} samples")  # fmt: skip
    for t in f.topics:
        print(f"bag {t.topic:<24} {t.messages:>7} messages, {t.stamps:>6} sim times of "
              f"{t.expected} steps{'' if t.complete else '  INCOMPLETE'} (largest gap "
              f"{t.largest_gap_s:g} s)")  # fmt: skip
    lost = sum(t.expected - t.stamps for t in f.topics)
    refused = f.sim_status.get("values", {}).get("refused_messages", "?")
    print(f"messages lost (sim times missing over the per-step topics): {lost} (target 0); "
          f"refused by the sim: {refused} (target 0)")  # fmt: skip
    print(f"bag {f.bag}: {f.total_messages} messages; check "
          f"{'OK' if f.bag_ok else 'FAILED: ' + '; '.join(f.bag_problems[:3])}")  # fmt: skip
    ok = f.all_met and mem_ok and f.bag_complete and f.clean_exit and bool(growth) and dv_ok
    ok = ok and lost == 0 and refused == "0"
    print("PASS" if ok else "FAIL")
    return ok


def run(orbits: float, step_s: float, out: Path, domain: int | None) -> int:
    sc = load_scenario(CAMPAIGN)
    data = with_coasts(sc, orbits) if orbits != 50.0 else dict(sc.source)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "mission.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    flight = fly_mission_dds(path, out / "flight", step_s=step_s, domain_id=domain)
    return 0 if report(flight) else 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--orbits", type=float, default=50.0, help="orbits in each formation")
    ap.add_argument("--step", type=float, default=60.0, help="sim step (s)")
    ap.add_argument("--out", type=Path, default=None, help="folder for logs and the bag")
    ap.add_argument("--domain", type=int, default=None, help="ROS_DOMAIN_ID (default: inherited)")
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.out is not None:
        return run(args.orbits, args.step, args.out, args.domain)
    with tempfile.TemporaryDirectory() as tmp:
        return run(args.orbits, args.step, Path(tmp), args.domain)


if __name__ == "__main__":
    sys.exit(main())
