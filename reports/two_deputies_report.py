"""Issue 10's two-deputy case (200 m -> 400 m PCOs, phases 0 and 180 deg, one orbit): does
`formation plan` plan it, and the closest approach of every pair, at 1e-3 m/s^2 (the issue's
thrust) and 3e-3 m/s^2.

    .venv/bin/python reports/two_deputies_report.py
"""

from __future__ import annotations

import copy

import yaml

from formation_guidance.errors import PlanningError
from formation_guidance.offline import plan_scenario
from formation_guidance.scenario import builtin_scenarios, load_scenario

CASE = "two_deputies_pco200_pco400"


def main() -> None:
    base = yaml.safe_load(builtin_scenarios()[CASE].read_text())
    for accel in (1e-3, 3e-3):
        data = copy.deepcopy(base)
        for d in data["deputies"]:
            d["thruster"]["accel_max_mps2"] = accel
        sc = load_scenario(data)
        try:
            plans = plan_scenario(sc)
        except PlanningError as exc:
            print(f"{accel:.0e} m/s^2: refused: {exc}")
            continue
        for p in plans:
            ev = p.predicted
            met = ev.meets(sc.maneuver.pos_tol_m, sc.maneuver.vel_tol_mps)
            print(
                f"{accel:.0e} m/s^2: {p.deputy} {p.method} dv={ev.dv_total_mps:.4f} m/s "
                f"Ex={ev.Ex_m:.2e} m {'met' if met else 'NOT met'}"
            )
        for a in plans[0].extra["separation"]["pairs"]:
            print(f"    {a['a']}-{a['b']}: {a['distance_m']:.2f} m at t = {a['t_s']:.1f} s")


if __name__ == "__main__":
    main()
