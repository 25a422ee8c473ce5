"""Success table of a planner across the guidance envelope (docs/envelope.md, issue 10).

    .venv/bin/python benchmarks/bench_envelope.py [--cases 100] [--seed 2026]
        [--category low_e|high_e|all] [--method stm_corrected] [--workers 2]

Per category of case (formation change, thrust band, window band): the share of cases whose
plan, flown again in the J2-J6 truth model (``formation_sim.envelope.run_case``), meets its
tolerances; refusals naming the physics; refusals that do not (optimiser complaints); plans
that miss; dv against the HCW two-impulse optimum over (t1, t2) (median and worst of
dv / dv_ref over met cases with dv_ref > 1 mm/s); and time per plan (median, worst),
measured inside the worker around the planner alone. ``--cases`` is per category.
"""

from __future__ import annotations

import argparse
import collections
import statistics
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor

from formation_guidance.envelope import CATEGORIES, KINDS, envelope_scenarios
from formation_sim.envelope import CaseResult, run_case

THRUST_BANDS = ((5e-4, 1e-3), (1e-3, 2.5e-3), (2.5e-3, 5e-3))
WINDOW_BANDS = ((0.5, 1.0), (1.0, 1.5), (1.5, 2.0))
MIN_REF_MPS = 1e-3  # below this the ratio measures J2 drift, not the manoeuvre


def _run(args: tuple[dict, str | None]) -> CaseResult:
    return run_case(*args)


def _row(label: str, rs: list[CaseResult]) -> str:
    n = len(rs)
    if n == 0:
        return f"{label:24s} {0:5d}"
    count = collections.Counter(r.outcome for r in rs)
    ratios = [
        r.dv_mps / r.dv_ref_mps for r in rs if r.outcome == "met" and r.dv_ref_mps > MIN_REF_MPS
    ]
    times = [r.plan_s for r in rs]
    rmed = f"{statistics.median(ratios):6.3f}" if ratios else f"{'-':>6s}"
    rmax = f"{max(ratios):6.3f}" if ratios else f"{'-':>6s}"
    return (
        f"{label:24s} {n:5d} {100 * count['met'] / n:6.1f} {count['refused']:5d} "
        f"{count['unphysical']:6d} {count['missed']:6d} {count['error']:5d} {rmed} {rmax} "
        f"{statistics.median(times):6.2f} {max(times):6.2f}"
    )


def _bands(
    rs: list[CaseResult], bands: tuple[tuple[float, float], ...], key: Callable, fmt: str
) -> list[str]:
    """One row per band [lo, hi) (the last one closed)."""
    top = bands[-1][1]
    return [
        _row(fmt.format(lo, hi), [r for r in rs if lo <= key(r) < hi or key(r) == hi == top])
        for lo, hi in bands
    ]


def table(title: str, rs: list[CaseResult]) -> str:
    head = (
        f"{title:24s} {'cases':>5s} {'met%':>6s} {'refus':>5s} {'unphys':>6s} {'missed':>6s} "
        f"{'error':>5s} {'dv/ref':>6s} {'worst':>6s} {'t_med':>6s} {'t_max':>6s}"
    )
    lines = [head, "-" * len(head)]
    lines += [_row(k, [r for r in rs if r.kind == k]) for k in KINDS]
    lines += _bands(rs, THRUST_BANDS, lambda r: r.accel_mps2, "accel {:.1e}-{:.1e}")
    lines += _bands(rs, WINDOW_BANDS, lambda r: r.periods, "window {:.1f}-{:.1f} orbits")
    lines.append(_row("all", rs))
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=100, help="cases per category")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--category", choices=(*CATEGORIES, "all"), default="all")
    ap.add_argument("--method", default=None, help="planner (default: the envelope's)")
    ap.add_argument("--workers", type=int, default=2, help="processes (1: in this one)")
    ap.add_argument("--messages", type=int, default=5, help="most common messages shown")
    args = ap.parse_args()
    categories = CATEGORIES if args.category == "all" else (args.category,)
    for category in categories:
        jobs = [(m, args.method) for m in envelope_scenarios(args.cases, args.seed, category)]
        if args.workers > 1:
            with ProcessPoolExecutor(args.workers) as pool:
                rs = list(pool.map(_run, jobs, chunksize=1))
        else:
            rs = [_run(j) for j in jobs]
        print(table(f"{category} seed {args.seed}", rs))
        msgs = collections.Counter(
            r.message.split(" at t = ")[0] for r in rs if r.outcome not in ("met",)
        )
        for msg, count in msgs.most_common(args.messages):
            print(f"  {count:4d} x {msg[:100]}")
        print()


if __name__ == "__main__":
    main()
