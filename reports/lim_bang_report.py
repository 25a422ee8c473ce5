"""Lim & Bang 2008 Tables 2-4 beside ours, Figs 3-5 like plots, and the plans flown in the
J2-J6 model with and without a replan halfway (issue 13).

    .venv/bin/python reports/lim_bang_report.py [--out DIR] [--no-flight]

Tables: each column's fuel per satellite and total, ours in m^2/rad^3 (the scaled problem,
lengths in m, tau = omega t; x 1e3 like the paper's tables) for the Hermite-Simpson
transcription (``hs``, what the plans use) and for the paper's printed Eqs 11 and 13
(``printed``), the paper's entry, and paper / printed. The paper's unit, "10^3 m^2/s^3",
cannot be right: |u| <= 0.003 m/s^2 over half an orbit bounds the integral of |u|^2 dt by
0.077 m^2/s^3; ours in SI (omega^3 times scaled) are printed too.

Flight: each case's mu = 0 plans flown together by the propagator in the J2-J6 model; how
far every deputy lands from its planned final state and how far the formation is from the
polygon PCO (radius, periodicity Eqs 20-21, side); then the same with a replan at half time
from the true states (8 intervals over the rest, receding horizon).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from formation_guidance.collocation import (
    CollocationSolution,
    hermite_states,
    solve,
    with_weights,
)
from formation_guidance.collocation_plan import (
    formation_errors,
    plan_collocation,
    problem_from_scenario,
)
from formation_guidance.frames import relative_state
from formation_guidance.planning import PLAN_INTEGRATOR
from formation_guidance.propagator import propagate
from formation_guidance.scenario import load_scenario

CASES = ("lim_bang_case1_triangle", "lim_bang_case2_pentagon", "lim_bang_case3_square")
# Tables 2-4: (mu, lambda_p) columns and the paper's fuel per satellite (10^3 "m^2/s^3").
PAPER = {
    CASES[0]: [
        ((0.0, (1, 1, 1)), (1.354, 2.872, 1.159)),
        ((1.2, (1, 1, 1)), (2.564, 2.821, 2.564)),
        ((2.0, (1, 1, 1)), (2.859, 2.859, 2.859)),
        ((2.0, (1, 1.2, 1)), (2.454, 2.945, 2.454)),
    ],
    CASES[1]: [
        ((0.0, (1,) * 5), (3.556, 3.776, 3.711, 3.595, 3.848)),
        ((0.5, (1,) * 5), (3.717, 3.775, 3.717, 3.717, 3.848)),
        ((2.0, (1,) * 5), (3.848,) * 5),
        ((2.0, (1, 1.1, 0.9, 1, 1.1)), (4.120, 4.531, 3.708, 4.120, 4.531)),
    ],
    CASES[2]: [
        ((0.0, (1,) * 4), (8.387, 15.790, 1.462, 5.665)),
        ((2.0, (1,) * 4), (15.032,) * 4),
        ((1.2, (1, 1.1, 0.9, 1.1)), (12.874, 14.161, 11.586, 14.161)),
        ((2.0, (0.9, 1.1, 0.9, 1.0)), (12.021, 14.692, 12.021, 13.357)),
    ],
}
TABLE = {CASES[0]: "Table 2", CASES[1]: "Table 3", CASES[2]: "Table 4"}
FIG = {CASES[0]: "fig3", CASES[1]: "fig4", CASES[2]: "fig5"}


def _column(prob, mu, lam, base):
    if mu == 0:
        return base
    return solve(with_weights(prob, mu, tuple(map(float, lam))), warm=base)


def tables() -> dict[str, tuple[CollocationSolution, CollocationSolution]]:
    """Print Tables 2-4 beside ours; return each case's (mu = 0, mu = 2 lambda = 1)."""
    out = {}
    for name in CASES:
        sc = load_scenario(name)
        prob = problem_from_scenario(sc)
        printed = dataclasses.replace(prob, transcription="printed")
        base = {"hs": solve(prob), "printed": solve(printed)}
        print(f"\n{TABLE[name]} ({name}): fuel x 1e3 m^2/rad^3 (scaled); paper x 1e3 as printed")
        kappas = []
        keep = None
        for (mu, lam), paper in PAPER[name]:
            cols = {
                k: _column(p, mu, lam, base[k]) for k, p in (("hs", prob), ("printed", printed))
            }
            hs, pr = cols["hs"], cols["printed"]
            if mu == 2.0 and all(v == 1 for v in lam):
                keep = hs
            print(f"  mu = {mu:.1f}, lambda = {lam}")
            print(
                f"    {'sat':6s} {'hs':>9s} {'printed':>9s} {'paper':>8s} {'paper/printed':>14s}"
            )
            for p in range(prob.n_sat):
                k = paper[p] / (pr.fuel_scaled[p] / 1e3)
                print(f"    {sc.deputies[p].name:6s} {hs.fuel_scaled[p] / 1e3:9.1f} "
                      f"{pr.fuel_scaled[p] / 1e3:9.1f} {paper[p]:8.3f} {k:14.4e}")  # fmt: skip
            tot_k = sum(paper) / (pr.fuel_scaled.sum() / 1e3)
            kappas.append(tot_k)
            if name == CASES[0] and mu == 0:
                # Negating every state maps the problem onto itself with sv1 and sv3 swapped
                # (their initial states are negatives, sv2 is at the origin): an optimum's
                # mirror is optimal too, with their fuels swapped.
                sw = pr.fuel_scaled[[2, 1, 0]] / 1e3
                ks = ", ".join(f"{paper[p] / sw[p]:.4e}" for p in range(3))
                print(f"    mirrored solution (sv1 <-> sv3), paper/printed per sat: {ks}")
            tot = (hs.fuel_scaled.sum() / 1e3, pr.fuel_scaled.sum() / 1e3)
            print(f"    {'total':6s} {tot[0]:9.1f} {tot[1]:9.1f} {sum(paper):8.3f} {tot_k:14.4e}")
            print(f"    hs: total {hs.fuel_si.sum():.4e} m^2/s^3 (SI), residual "
                  f"{hs.max_violation:.1e}, {hs.wall_s:.2f} s, ratios f/f1 "
                  f"{np.round(hs.fuel_scaled / hs.fuel_scaled[0], 3).tolist()}; printed: "
                  f"residual {pr.max_violation:.1e}, ratios "
                  f"{np.round(pr.fuel_scaled / pr.fuel_scaled[0], 3).tolist()}")  # fmt: skip
            print(f"    least separation (hs): nodes {hs.min_node_separation_m:.1f} m, "
                  f"interpolated {hs.min_interp_separation_m:.1f} m")  # fmt: skip
        print(f"  paper/printed totals: {', '.join(f'{k:.4e}' for k in kappas)}")
        out[name] = (base["hs"], keep)
    return out


def plots(sols: dict[str, tuple[CollocationSolution, CollocationSolution]], out: Path) -> None:
    """Figs 3-5 like: 3-D trajectories and the horizontal (y-z) plane, mu = 0 solid and
    mu = 2, lambda = 1 dotted, on the Hermite interpolant (Eq. 11)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    for name, (s0, s2) in sols.items():
        fig = plt.figure(figsize=(11, 5))
        ax3 = fig.add_subplot(1, 2, 1, projection="3d")
        ax2 = fig.add_subplot(1, 2, 2)
        taus = np.linspace(0, s0.prob.tau_f, 321)
        for sol, style in ((s0, "-"), (s2, ":")):
            if sol is None:
                continue
            tr = hermite_states(sol.prob, sol.X, sol.U, taus)
            for p in range(sol.prob.n_sat):
                c = f"C{p}"
                label = f"SV{p + 1}" if style == "-" else None
                ax3.plot(tr[p, :, 1], tr[p, :, 2], tr[p, :, 0], style, color=c, label=label)
                ax2.plot(tr[p, :, 1], tr[p, :, 2], style, color=c, label=label)
                ax2.plot(*sol.X[p, 0, 1:3], "o", color=c)
                ax2.plot(*sol.X[p, -1, 1:3], "s", color=c)
        rho = s0.prob.radius_m
        a = np.linspace(0, 2 * np.pi, 200)
        ax2.plot(rho * np.cos(a), rho * np.sin(a), "k-", lw=0.5)
        ax2.set_aspect("equal")
        ax2.set_xlabel("y (m)")
        ax2.set_ylabel("z (m)")
        ax2.legend(fontsize=8)
        ax3.set_xlabel("y (m)")
        ax3.set_ylabel("z (m)")
        ax3.set_zlabel("x (m)")
        fig.suptitle(f"{name}: mu = 0 (solid), mu = 2, lambda = 1 (dotted)")
        fig.subplots_adjust(wspace=0.35)
        path = out / f"{FIG[name]}_{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        print(f"wrote {path}")


def _fly(scenario, plans, states, t0, t1):
    burns = [b for p in plans for b in p.burns_on(scenario.deputy_index(p.deputy))]
    burns = [c for b in burns if (c := b.within(t0, t1)) is not None]
    return propagate(states, t0, t1, scenario.gravity, burns, PLAN_INTEGRATOR).final


def flight() -> None:
    """Each case flown in the J2-J6 model: once as planned, once replanned at half time."""
    print("\nFlight in the J2-J6 model (mu = 0 plans; metres)")
    print(f"  {'case':26s} {'run':10s} {'worst |r - r_plan|':>18s} {'radius':>8s} "
          f"{'periodic':>8s} {'side':>8s}")  # fmt: skip
    for name in CASES:
        sc = load_scenario(name)
        states0 = sc.initial_states()
        t1 = sc.t_final_s
        plans, sol = plan_collocation(sc)
        prob = sol.prob
        planned = np.array([p.target_lvlh_final for p in plans])
        final = _fly(sc, plans, states0, 0.0, t1)
        th = 0.5 * t1
        half = _fly(sc, plans, states0, 0.0, th)
        replans, _ = plan_collocation(sc, half, th, n_intervals=prob.n_intervals // 2)
        final_r = _fly(sc, replans, half, th, t1)
        for run, fin, target in (
            ("as planned", final, planned),
            ("replanned", final_r, np.array([p.target_lvlh_final for p in replans])),
        ):
            rel = np.array(
                [relative_state(fin[0], fin[k], sc.gravity) for k in range(1, len(fin))]
            )
            miss = np.linalg.norm(rel[:, :3] - target[:, :3], axis=1).max()
            e = formation_errors(prob, rel)
            print(f"  {name:26s} {run:10s} {miss:18.2f} {e['radius_err_m']:8.2f} "
                  f"{e['periodicity_err_m']:8.2f} {e['side_err_m']:8.2f}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="directory for the PNG figures")
    ap.add_argument("--no-flight", action="store_true", help="tables (and plots) only")
    args = ap.parse_args()
    sols = tables()
    if args.out is not None:
        plots(sols, args.out)
    if not args.no_flight:
        flight()


if __name__ == "__main__":
    main()
