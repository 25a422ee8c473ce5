"""Sengupta 2003 Sec. 5.4.3 / Table 5.4: Lyapunov reconfiguration in the J2-J6 truth model.

Prints per case TCR, position/velocity error against the desired relative orbit and V after
1, 2, 3 orbits, the largest step increase of V, and the thesis's optimal two-impulse delta-v
(Tables 5.1, 5.2; quoted, not recomputed). Writes theta-h projections (Figs 5.8, 5.13) and
control histories (Fig. 5.10) as PNG. Usage:
    python reports/lyapunov_report.py [--cases lowe|highe|all] [--accel-max A] [--out DIR]
                                      [--method lyapunov|mean_oe_feedback] [--match TEXT]
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from formation_guidance.flight_summary import SENGUPTA_TWO_IMPULSE_MPS
from formation_guidance.scenario import builtin_scenarios, load_scenario
from formation_sim.closed_loop import fly_continuous


def run_case(name: str, accel_max: float | None, out: Path, method: str | None = None) -> None:
    sc = load_scenario(name)
    if accel_max is not None:
        d = sc.deputies[0]
        sc = dataclasses.replace(
            sc,
            deputies=(
                dataclasses.replace(
                    d, thruster=dataclasses.replace(d.thruster, accel_max_mps2=accel_max)
                ),
            ),
        )
    run = fly_continuous(sc, method=method)
    T = sc.period_s
    V, pos, vel = run.series("V"), run.series("pos_err_m"), run.series("vel_err_mps")
    rises = np.diff(V) / V[:-1]
    tag = "lowe" if "lowe" in name else "highe"
    a0 = 90 if "_a90_" in name else 0
    print(
        f"\n{name}  [{method or sc.maneuver.method}]"
        + (f"  (accel_max {accel_max:g} m/s^2)" if accel_max else "")
    )
    table = 1 if tag == "lowe" else 2
    u_max = max(float(v.get("u_mps2", 0.0)) for v in run.values)
    n_sat = sum(1 for v in run.values if v.get("saturated"))
    print(
        f"  TCR = {run.dv_used_mps:.4f} m/s   optimal two-impulse (thesis Table 5.{table}): "
        f"{SENGUPTA_TWO_IMPULSE_MPS[(tag, a0)]:.3f} m/s"
    )
    print(f"  max |u| = {u_max:.3g} m/s^2, saturated steps {n_sat} of {len(run.values)}")
    for k in (1, 2, 3):
        i = int(np.argmin(np.abs(run.t_s - k * T)))
        print(
            f"  after {k} orbit(s): pos err {pos[i]:.4g} m, vel err {vel[i]:.4g} m/s, "
            f"V {V[i]:.4g} m^2/s^2"
        )
    k = int(np.argmax(rises))
    print(
        f"  V: largest step increase {rises[k]:+.3g} (relative) at t = {run.t_s[k + 1] / T:.2f}"
        f" orbits where V = {V[k]:.3g}; V(0) = {V[0]:.4g}; steps with V rising: "
        f"{int(np.sum(rises > 0))} of {len(rises)}"
    )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    ax[0].plot(run.rel_deputy_lvlh[:, 1] / 1e3, run.rel_deputy_lvlh[:, 2] / 1e3, label="deputy")
    ax[0].plot(
        run.rel_desired_lvlh[:, 1] / 1e3, run.rel_desired_lvlh[:, 2] / 1e3, "--", label="desired"
    )
    ax[0].set(
        xlabel="y (theta) km", ylabel="z (h) km", title="projected relative orbit", aspect="equal"
    )
    ax[0].legend()
    u = np.array(
        [[float(v.get(f"u_{c}_mps2", 0.0)) for c in ("r", "theta", "h")] for v in run.values]
    )
    for j, c in enumerate(("u_r", "u_theta", "u_h")):
        ax[1].plot(run.t_s / T, u[:, j], label=c)
    ax[1].set(xlabel="orbits", ylabel="m/s^2", title="control (deputy LVLH)")
    ax[1].legend()
    fig.suptitle(name)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    tail = (f"_{method}" if method else "") + (f"_sat{accel_max:g}" if accel_max else "")
    fig.savefig(out / f"{name}{tail}.png", dpi=90)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--cases", default="all", choices=("lowe", "highe", "all"))
    p.add_argument("--accel-max", type=float, default=None, help="saturate at this m/s^2")
    p.add_argument("--out", default="out/lyapunov_report")
    p.add_argument("--match", default="", help="only scenarios whose name contains this")
    p.add_argument(
        "--method",
        default=None,
        choices=("lyapunov", "mean_oe_feedback"),
        help="override the scenarios' method (mean_oe_feedback: Schaub et al. 2000)",
    )
    args = p.parse_args()
    for name in builtin_scenarios():
        wanted = args.cases == "all" or f"_{args.cases}_" in name
        if name.startswith("sengupta_") and wanted and args.match in name:
            run_case(name, args.accel_max, Path(args.out), args.method)


if __name__ == "__main__":
    main()
