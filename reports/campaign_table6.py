"""Eyer & Damaren 2009 Table 6 as a campaign, both ways a shifted burn can be executed, for
the paper method on CanX-4&5 1000 m ATO -> 500 m ATO: the impulse held in the LVLH frame of
the new start time, and the scheduled ECI direction held (what the simulator does with a
late schedule); for our stm plan and for a plan at the paper's own times (4.35, 4768.73 s).
Then two checks on the paper's second-impulse row (60.2 / 61.3 m): burn 2 shifted with its
end held (its duration changed by the shift), and the first burn clipped at t0.

    .venv/bin/python reports/campaign_table6.py          # ~10-30 s (plans the stm method)
"""

from __future__ import annotations

import dataclasses

import numpy as np

from formation_guidance.planning import plan_maneuver, plan_two_impulse
from formation_sim.campaign import fly, parse_campaign
from formation_sim.campaign_report import PAPER_TABLE6, table6

NAME = "canx45_ato1000_ato500"


def _print(title: str, t6: dict) -> None:
    print(f"\n{title}: t1, t2 = {t6['t_imp_s'][0]:.2f}, {t6['t_imp_s'][1]:.2f} s")
    rows = [("LVLH held", t6["lvlh_held_Ex_m"]), ("ECI held", t6["eci_held_Ex_m"]),
            ("paper", PAPER_TABLE6[NAME])]  # fmt: skip
    for k, dt1 in enumerate(t6["shifts_s"]):
        cells = "   ".join(
            f"{label} " + " ".join(f"{v[k][j]:6.2f}" for j in range(3)) for label, v in rows
        )
        clip = " (t1 held at t0 in LVLH)" if any(t6["lvlh_t1_held_at_t0"][k]) else ""
        print(f"  dt1 {dt1:+4.0f}: {cells}{clip}")
    print("  columns dt2 = -10, 0, +10 s")


def main() -> None:
    camp = parse_campaign({"campaign": {"scenario": NAME, "method": "stm", "samples": 1}})
    sc = camp.scenario
    x = sc.initial_states()
    spec = sc.guidance_spec("deputy1", "stm")
    plans = {
        "stm plan (our optimum)": plan_maneuver(spec, x[0], x[1]),
        "plan at the paper's times": plan_two_impulse(spec, x[0], x[1], 4.35, 4768.73),
    }
    for title, plan in plans.items():
        _print(title, table6(camp, plan))
        b1, b2 = plan.burns
        sets = [
            [b1.on(1), dataclasses.replace(b2, t_start_s=b2.t_start_s + d,
                                           duration_s=b2.duration_s - d).on(1)]
            for d in (-10.0, 10.0)
        ]  # fmt: skip
        targets = np.broadcast_to(plan.target_lvlh_final, (2, 6))
        states0 = np.broadcast_to(x, (2, 2, 6)).copy()
        err, dv, _ = fly(camp, states0, sets, targets, 0.0, plan.t_final_s)
        ex = np.linalg.norm(err[:, :3], axis=1)
        print(
            f"  burn 2 start -/+10 s with its end held (ECI direction): Ex {ex[0]:.2f} / "
            f"{ex[1]:.2f} m (dv {dv[0]:.4f} / {dv[1]:.4f} m/s, nominal "
            f"{plan.predicted.dv_total_mps:.4f})"
        )


if __name__ == "__main__":
    main()
