"""Cost of one Lyapunov control evaluation (Sengupta 2003 Eqs 5.17), median of runs; with
``--targets``, both continuous methods flown offline (fly_continuous, J2-J6 truth, 3 orbits)
on the issue 10 cases: final position / velocity error against the desired state, dv, the
time the status turned converged, and (mean_oe_feedback) the largest mean-element error.
Usage: python benchmarks/bench_lyapunov.py [--targets]
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np

from formation_guidance.continuous_guidance import ContinuousConfig, ContinuousGuidanceExecutive
from formation_guidance.lyapunov import lyapunov_control
from formation_guidance.scenario import load_scenario


def _leo(initial: dict, target: dict, e: float, a_m: float, i_deg: float, accel: float):
    return load_scenario(
        {
            "name": "bench",
            "chief": {
                "a_m": a_m,
                "e": e,
                "i_deg": i_deg,
                "raan_deg": 30,
                "argp_deg": 40,
                "M_deg": 10,
            },
            "deputies": [
                {"initial": initial, "target": target, "thruster": {"accel_max_mps2": accel}}
            ],
            "maneuver": {"method": "lyapunov", "periods": 3, "control_period_s": 10},
            "gravity": {"zonals": [2, 3, 4, 5, 6]},
        }
    )


def target_cases() -> dict:
    ato300 = {"type": "ato", "separation_m": 300}
    return {
        "1 km -> 2 km pco_elements (a 7100 km, e 0.005, i 70)": load_scenario(
            "sengupta_lowe_pco1000_pco2000_a0_j2j6"
        ),
        "ATO 300 -> PCO 150, ISS-like, 2e-3": _leo(
            ato300, {"type": "pco", "radius_m": 150}, 0.0005, 6778e3, 51.6, 2e-3
        ),
        "ATO 300 -> elements_delta di 0.002, dM -0.003 deg": _leo(
            ato300,
            {"type": "elements_delta", "di_deg": 0.002, "dM_deg": -0.003},
            0.0005,
            6778e3,
            51.6,
            2e-3,
        ),
        "PCO 500 -> PCO 1000, e 0.1, a 7800 km": _leo(
            {"type": "pco", "radius_m": 500},
            {"type": "pco", "radius_m": 1000},
            0.1,
            7800e3,
            51.6,
            2e-3,
        ),
    }


def targets() -> None:
    from formation_sim.closed_loop import fly_continuous

    names = ("da_rel", "dP1", "dP2", "dQ1", "dQ2", "dl")
    for label, sc in target_cases().items():
        print(label)
        for method in ("lyapunov", "mean_oe_feedback"):
            t0 = time.perf_counter()
            run = fly_continuous(sc, method=method)
            wall = time.perf_counter() - t0
            last = run.values[-1]
            inside = last["within_tol_s"]
            conv = run.t_s[-1] - inside if inside >= 0.1 * sc.period_s else float("nan")
            oe = max(abs(last[k]) for k in names) if method == "mean_oe_feedback" else np.nan
            print(
                f"  {method:17s} pos err {last['pos_err_m']:9.4g} m  vel err "
                f"{last['vel_err_mps']:9.3g} m/s  dv {run.dv_used_mps:6.3f} m/s  converged at "
                f"{conv / sc.period_s:5.2f} orbits  max |d_oe| {oe:8.2g}  ({wall:.1f} s)"
            )


def main() -> None:
    if "--targets" in sys.argv[1:]:
        targets()
        return
    sc = load_scenario("sengupta_lowe_pco1000_pco2000_a0_j2j6")
    spec = sc.guidance_spec("deputy1")
    ex = ContinuousGuidanceExecutive(spec, ContinuousConfig.from_spec(spec))
    s = sc.initial_states()
    ex.on_state("chief", 0.0, s[0])
    ex.on_state("deputy1", 0.0, s[1])
    ex.step(0.0)
    xs = ex.desired.state(0.0)
    p = ex._perturbations(s[1], xs)
    args = (tuple(s[1]), tuple(xs), tuple(p[0]), tuple(p[1]), ex.gains, sc.gravity.mu)
    n = 2000
    law, with_grav = [], []
    for _ in range(7):
        t0 = time.perf_counter()
        for _ in range(n):
            lyapunov_control(*args)
        law.append((time.perf_counter() - t0) / n * 1e6)
        t0 = time.perf_counter()
        for _ in range(n):
            pp = ex._perturbations(s[1], xs)
            lyapunov_control(s[1], xs, pp[0], pp[1], ex.gains, sc.gravity.mu)
        with_grav.append((time.perf_counter() - t0) / n * 1e6)
    print(
        f"control law (Eqs 5.17, V, errors), given perturbations: {statistics.median(law):.1f} us"
    )
    print(f"  plus J2-J6 perturbation of both:  {statistics.median(with_grav):.1f} us")
    print(f"  (median of 7 runs of {n}; target <= 50 us per law evaluation)")


if __name__ == "__main__":
    main()
