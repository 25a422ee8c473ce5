"""Cost of one Lyapunov control evaluation (Sengupta 2003 Eqs 5.17), median of runs."""

from __future__ import annotations

import statistics
import time

from formation_guidance.continuous_guidance import ContinuousConfig, ContinuousGuidanceExecutive
from formation_guidance.lyapunov import lyapunov_control
from formation_guidance.scenario import load_scenario


def main() -> None:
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
