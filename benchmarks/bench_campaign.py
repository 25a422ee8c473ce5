"""Campaign benchmark (issue 14 item 6): the CanX-4&5 1000 m ATO -> 500 m ATO manoeuvre
(one orbit, J2-J6, stm_corrected), dispersed as in docs/campaign.md's example.

Prints:
1. N samples (default 10,000) without replanning, executor local (one process, vectorised
   chunks): wall time of the run (the nominal plan is made once before, timed apart);
   target <= 20 s.
2. M samples (default 1,000) replanned from each sample's dispersed navigation states with
   ``replan: correct`` (stm_corrected's chord correction at the nominal times, batched),
   executor local. Then ``--full-replan-samples`` (default 1,000) with ``replan: true`` (the
   stm_corrected planner from each sample's dispersed states, times re-optimised; each chunk
   of ``--replan-chunk`` samples planned in lockstep, ``planning.plan_maneuvers``), executor
   processes with 2 workers: wall time against the 90 s target for 1,000 (extrapolated, and
   said so, when fewer are asked for), and the workers' CPU time per sample. Then the first
   ``--check-samples`` (default 30) samples' plans in lockstep against one by one.
3. A Dask LocalCluster with 1 and then 2 workers on the same campaign as 1 (``--dask-samples``,
   default 4,000): wall times (cluster start-up excluded) and the speed-up; the process pool
   with 1 and 2 workers beside it (what the machine gives two processes at that moment);
   the data per task (pickled context shipped once, one chunk's result) and task count.

Run: ``.venv/bin/python benchmarks/bench_campaign.py [--samples 10000] [--replan-samples 1000]
[--full-replan-samples 1000] [--dask-samples 4000] [--runs 1]`` (0 skips a part). On a shared
machine compare the ratios.
"""

from __future__ import annotations

import argparse
import os
import pickle
import resource
import statistics
import time

import numpy as np
from _timing import median_time

from formation_guidance.dispersions import NAV, sample_normals
from formation_guidance.errors import PlanningError
from formation_guidance.planning import plan_maneuver, plan_maneuvers
from formation_sim.campaign import (
    Context,
    dispersed_initial,
    local_cluster,
    nominal_plan,
    parse_campaign,
    run_campaign,
    run_chunk,
)

DISPERSIONS = {
    "burn_start_s": 2.0,
    "thrust_magnitude_frac": 0.01,
    "pointing_deg": 0.1,
    "nav_pos_m": 0.5,
    "nav_vel_mps": 0.0005,
}


def _campaign(samples: int, replan: bool, chunk: int):
    return parse_campaign(
        {
            "campaign": {
                "scenario": "canx45_ato1000_ato500",
                "method": "stm_corrected",
                "samples": samples,
                "seed": 7,
                "dispersions": DISPERSIONS,
                "replan": replan,
                "chunk": chunk,
            }
        }
    )


def _quiet(_n: int) -> None:
    pass


def _outcome(s: dict) -> str:
    """What a summary says of the samples' outcome, on one line."""
    return (
        f"planned {100 * s['fraction_planned']:.1f}%; Ex p50 {s['Ex_m']['p50']:.3f} m, "
        f"p95 {s['Ex_m']['p95']:.3f} m; within tolerances {100 * s['fraction_met']:.1f}%"
    )


def _lockstep_vs_one_by_one(camp, k: int) -> None:
    """The first k samples' navigation states planned in lockstep (plan_maneuvers) and one by
    one (plan_maneuver): how far the plans are apart (both refusing counts as identical)."""
    sc = camp.scenario
    spec = sc.guidance_spec(camp.deputy, camp.method)
    ctx = Context(camp, None, sc.initial_states(), sc.deputy_index(camp.deputy))
    sig = np.tile(
        np.r_[np.full(3, DISPERSIONS["nav_pos_m"]), np.full(3, DISPERSIONS["nav_vel_mps"])], 2
    )
    navs = []
    for i in range(k):
        z = sample_normals(camp.seed, i, 2)
        navs.append(dispersed_initial(ctx, z) + sig.reshape(2, 6) * z[NAV].reshape(2, 6))
    same, dt, ddv = 0, 0.0, 0.0
    for b, nav in zip(plan_maneuvers(spec, np.array(navs)), navs, strict=True):
        try:
            one = plan_maneuver(spec, nav[0], nav[1])
        except PlanningError as exc:
            one = exc
        if isinstance(b, PlanningError) or isinstance(one, PlanningError):
            same += isinstance(b, PlanningError) and isinstance(one, PlanningError)
            continue
        t_b = np.array([x.t_start_s for x in b.burns])
        t_one = np.array([x.t_start_s for x in one.burns])
        if t_b.shape != t_one.shape:
            dt = np.inf
            continue
        same += bool(np.array_equal(t_b, t_one))
        dt = max(dt, float(np.max(np.abs(t_b - t_one))))
        ddv = max(ddv, abs(b.predicted.dv_total_mps - one.predicted.dv_total_mps))
    print(
        f"   lockstep vs one by one, first {k} samples: burn times identical in {same}/{k}; "
        f"max |burn time difference| {dt:.2g} s, max |dv difference| {ddv:.2g} m/s"
    )


def _children_cpu_s() -> float:
    """CPU seconds of this process's finished children (the pool's workers, once reaped)."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--replan-samples", type=int, default=1_000)
    ap.add_argument("--full-replan-samples", type=int, default=1_000)
    ap.add_argument("--replan-chunk", type=int, default=100)
    ap.add_argument("--check-samples", type=int, default=30)
    ap.add_argument("--dask-samples", type=int, default=4_000)
    ap.add_argument("--runs", type=int, default=1, help="runs per timing (median)")
    args = ap.parse_args()

    camp = _campaign(max(args.samples, 1), False, 500)
    t = time.perf_counter()
    nominal = nominal_plan(camp)
    print(
        f"nominal stm_corrected plan: {time.perf_counter() - t:.2f} s, "
        f"dv {nominal.predicted.dv_total_mps:.5f} m/s, Ex {nominal.predicted.Ex_m:.2e} m"
    )

    def local(c):
        return median_time(
            lambda: run_campaign(c, "local", nominal=nominal, progress=_quiet), args.runs
        )

    if args.samples:
        wall, res = local(camp)
        print(
            f"\n1. {args.samples} samples, no replanning, local: {wall:.2f} s "
            f"({args.samples / wall:.0f} samples/s; target <= 20 s for 10,000)\n"
            f"   {_outcome(res.summary)}"
        )

    if args.replan_samples:
        wall, res = local(_campaign(args.replan_samples, "correct", 500))
        print(
            f"\n2. {args.replan_samples} samples replanned (replan: correct), local: "
            f"{wall:.2f} s\n   {_outcome(res.summary)}"
        )
    if args.full_replan_samples:
        n = args.full_replan_samples
        rc = _campaign(n, True, args.replan_chunk)
        before = _children_cpu_s()
        wall, res = median_time(
            lambda: run_campaign(rc, "processes", 2, nominal=nominal, progress=_quiet), 1
        )
        cpu = _children_cpu_s() - before
        s = res.summary
        scale = 1000 / n
        how = "measured" if n == 1000 else f"extrapolated x{scale:g} from {n} samples"
        print(
            f"   {n} samples replanned (replan: true, the stm_corrected planner from each "
            f"sample's dispersed states, chunks of {args.replan_chunk} planned in lockstep), "
            f"processes x2: {wall:.1f} s\n"
            f"   1,000 samples: {wall * scale:.1f} s wall ({how}; target <= 90 s); "
            f"workers' CPU {cpu / n:.3f} s per sample (target <= ~0.18 s per sample per core), "
            f"i.e. {cpu * scale / 2:.1f} s on two free cores (load average "
            f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)\n"
            f"   {_outcome(s)}"
        )
    if args.check_samples:
        _lockstep_vs_one_by_one(_campaign(args.check_samples, True, 100), args.check_samples)

    if args.dask_samples:
        from dask.distributed import Client

        dc = _campaign(args.dask_samples, False, 500)
        runs = max(3, args.runs)
        # Both clusters up at once and the runs interleaved (1, 2, 1, 2, ...): on a shared
        # machine the load drifts, and interleaving spreads the drift over both.
        clusters = {n: local_cluster(n) for n in (1, 2)}
        try:
            for n, cluster in clusters.items():
                with Client(cluster.scheduler_address) as client:
                    client.wait_for_workers(n)
            times: dict[str, list[float]] = {"dask1": [], "dask2": [], "pool1": [], "pool2": []}
            rows = {}
            for _ in range(runs):
                for n in (1, 2):
                    addr = clusters[n].scheduler_address
                    t = time.perf_counter()
                    rows[f"dask{n}"] = run_campaign(
                        dc, "dask", scheduler=addr, nominal=nominal, progress=_quiet
                    ).rows
                    times[f"dask{n}"].append(time.perf_counter() - t)
                    t = time.perf_counter()
                    rows[f"pool{n}"] = run_campaign(
                        dc, "processes", n, nominal=nominal, progress=_quiet
                    ).rows
                    times[f"pool{n}"].append(time.perf_counter() - t)
        finally:
            for cluster in clusters.values():
                cluster.close()
        med = {k: statistics.median(v) for k, v in times.items()}
        print(
            f"\n3. {args.dask_samples} samples, medians of {runs} interleaved runs: Dask "
            f"LocalCluster 1 worker {med['dask1']:.2f} s, 2 workers {med['dask2']:.2f} s, "
            f"speed-up {med['dask1'] / med['dask2']:.2f}x; process pool {med['pool1']:.2f} s / "
            f"{med['pool2']:.2f} s, {med['pool1'] / med['pool2']:.2f}x "
            f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)"
        )
        local = run_campaign(dc, "local", nominal=nominal, progress=_quiet).rows
        same = {
            k: all(np.array_equal(r[c], local[c], equal_nan=True) for c in local)
            for k, r in rows.items()
        }
        print(f"   rows identical to the local executor's: {same}")
        sc = dc.scenario
        ctx = Context(dc, nominal, sc.initial_states(), sc.deputy_index(dc.deputy))
        t = time.perf_counter()
        rows = run_chunk(ctx, 0, dc.chunk)
        task_s = time.perf_counter() - t
        print(
            f"   per task: {dc.chunk} samples in {task_s:.2f} s; context {len(pickle.dumps(ctx))} "
            f"bytes (scattered once), result {len(pickle.dumps(rows))} bytes; "
            f"{-(-dc.samples // dc.chunk)} tasks"
        )


if __name__ == "__main__":
    main()
