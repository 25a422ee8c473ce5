"""Cost of the Brouwer mean-element conversion: the exact (iterated) inverse against the
one-shot inverse it replaced (the map with J2's sign flipped), per call (median of runs over
random LEO states), how far apart they are in a, the forward map, and the Lyapunov closed
loop (fly_continuous, the golden bag's scenario: one orbit, 30 s control period, one
conversion per step) with either inverse, and the J3 long-period terms' check.
Usage: python benchmarks/bench_mean_elements.py
"""

from __future__ import annotations

import math
import statistics
import time
from pathlib import Path

import numpy as np

from formation_guidance import mean_elements as me
from formation_guidance.elements import OrbitalElements, eci_from_elements, elements_from_eci
from formation_guidance.scenario import load_scenario
from formation_sim.closed_loop import fly_continuous

ROOT = Path(__file__).resolve().parent.parent


def _states(n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(7)
    out = []
    while len(out) < n:
        i = rng.uniform(0.05, 3.0)
        if abs(1 - 5 * math.cos(i) ** 2) < me.CRITICAL_MARGIN:
            continue
        el = OrbitalElements(
            rng.uniform(6.7e6, 7.6e6), rng.uniform(0, 0.02), i, *rng.uniform(0, 2 * math.pi, 3)
        )
        out.append(eci_from_elements(el))
    return out


def _per_call(fn, items, repeats: int = 5) -> float:
    runs = []
    for _ in range(repeats):
        t = time.perf_counter()
        for x in items:
            fn(x)
        runs.append((time.perf_counter() - t) / len(items))
    return statistics.median(runs)


def _one_shot(el: OrbitalElements, j2: float = me.J2_EARTH, re_m: float = me.R_EARTH, **_):
    return me._brouwer_map(el, j2, re_m, -1.0)


def j3_check() -> None:
    """The mean e-vector of one orbit flown 15 orbits under J2 + J3, against the same mean
    elements flown under J2 alone (J2-squared secular errors cancel): J2 map vs J3 terms."""
    from formation_guidance.constants import J_ZONAL
    from formation_guidance.gravity import GravityModel
    from formation_guidance.propagator import propagate

    j3 = J_ZONAL[3]
    m0 = OrbitalElements(7000e3, 0.01, math.radians(50), 0.3, 0.0, 0.0)
    t = np.linspace(0.0, 15 * m0.period_s(), 15 * 12 + 1)

    def track(zonals: dict, j3_map: float) -> np.ndarray:
        x0 = np.concatenate(me.eci_from_mean_elements(m0, j3=j3_map))
        tr = propagate(x0, 0.0, t[-1], GravityModel(zonals=zonals), t_eval=t)
        out = []
        for s in tr.states:
            m = me.mean_elements_from_eci(s[0, :3], s[0, 3:], j3=j3_map)
            out.append(m.e * np.array([math.cos(m.argp_rad), math.sin(m.argp_rad)]))
        return np.array(out)

    ref = track({2: me.J2_EARTH}, 0.0)
    for name, j3_map in (("J2 map", 0.0), ("J3 long-period terms", j3)):
        err = np.abs(track({2: me.J2_EARTH, 3: j3}, j3_map) - ref).max()
        print(f"  J2+J3 flight vs J2 flight, 15 orbits, max mean e-vector diff, {name}: {err:.3g}")


def main() -> None:
    states = _states(300)
    osc = [elements_from_eci(r, v) for r, v in states]
    exact_fn = me.mean_from_osculating
    t_exact = _per_call(exact_fn, osc)
    t_one = _per_call(_one_shot, osc)
    means = [exact_fn(o) for o in osc]
    t_fwd = _per_call(me.osculating_from_mean, means)
    da = max(abs(exact_fn(o).a_m - _one_shot(o).a_m) for o in osc)
    resid = max(
        abs(me.osculating_from_mean(m).a_m - o.a_m) for m, o in zip(means, osc, strict=True)
    )
    print(f"{len(osc)} random LEO states (a 6700-7600 km, e < 0.02, any i off the critical band)")
    print(f"  osc -> mean, exact (iterated):  {t_exact * 1e6:8.1f} us per call")
    print(f"  osc -> mean, one-shot:          {t_one * 1e6:8.1f} us per call")
    print(f"  mean -> osc (forward map):      {t_fwd * 1e6:8.1f} us per call")
    print(f"  ratio exact / one-shot:         {t_exact / t_one:8.2f}")
    print(f"  max |a_one-shot - a_exact|:     {da:8.2f} m")
    print(f"  max |a of F(mean) - a_osc|:     {resid:8.2e} m (exact inverse residual)")

    sc = load_scenario(ROOT / "bags" / "sengupta_lyapunov.scenario.yaml")
    walls = {}
    for name, fn in (("exact", exact_fn), ("one-shot", _one_shot)):
        me.mean_from_osculating = fn  # mean_elements_from_eci looks it up at call time
        t = time.perf_counter()
        run = fly_continuous(sc)
        walls[name] = time.perf_counter() - t
        print(
            f"  Lyapunov loop, {name:8s}: {walls[name]:6.2f} s wall for {len(run.t_s)} steps "
            f"(dv {run.dv_used_mps:.5f} m/s)"
        )
    me.mean_from_osculating = exact_fn
    print(f"  loop ratio exact / one-shot:    {walls['exact'] / walls['one-shot']:8.2f}")
    j3_check()


if __name__ == "__main__":
    main()
