"""Drift per orbit of formations started by each design method, coasted in THE propagator.

Sections (each prints its figures):

- ``golden``: the golden Lyapunov bag's scenario (bags/sengupta_lyapunov): drift of its
  pco_elements initial (1 km) and desired (2 km, truth) motions, and of the bag's final
  chief/deputy states once control stops, coasted 5 orbits under J2-J6. Run it once with
  this checkout and once with ``PYTHONPATH=<old checkout>`` and ``--bag <old bag>`` for a
  before/after comparison.
- ``designs``: along-track and cross-track drift per orbit of PCOs started with HCW
  conditions, Sengupta Table 3.2, Vadali 1999 method 1 and method 2 for the thesis cases,
  under J2-J6 and J2 only.

Usage:
    python reports/formation_drift_report.py [--section golden|designs|all] [--bag DIR]
                                              [--orbits N] [--cases low|all]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from formation_guidance import mean_elements
from formation_guidance.continuous_guidance import ContinuousConfig
from formation_guidance.formation_design import coast_drift, desired_initial
from formation_guidance.gravity import GravityModel
from formation_guidance.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
J2J6 = GravityModel.with_degrees([2, 3, 4, 5, 6])


def _fmt(d) -> str:
    return f"along {d.along_track_m:+9.3f}  cross {d.cross_track_m:8.3f}"


def _bag_final_states(bag: Path) -> tuple[np.ndarray, np.ndarray]:
    from msgs_py.bag import read_messages
    from msgs_py.convert import state_from_odometry

    last: dict[str, tuple[float, np.ndarray]] = {}
    for msg in read_messages(bag):
        if msg.topic.endswith("/state"):
            s = state_from_odometry(msg.message)
            last[s.name] = (s.t_s, s.vector)
    (tc, xc), (td, xd) = last["chief"], last["deputy1"]
    assert abs(tc - td) < 1e-6, (tc, td)
    return xc, xd


def golden(bag: Path, orbits: float) -> None:
    sc = load_scenario(ROOT / "bags" / "sengupta_lyapunov.scenario.yaml")
    x0 = sc.initial_states()
    model = sc.gravity
    print(f"golden sengupta_lyapunov: coasted {orbits:g} orbits in J2-J6, m per orbit")
    d = coast_drift(x0[0], x0[1], model, orbits)
    print(f"  initial pco_elements 1 km:   {_fmt(d)}")
    spec = sc.guidance_spec("deputy1")
    cfg = ContinuousConfig.from_spec(spec)
    mean0, xdes = desired_initial(x0[0], spec.target, 0.0, model, cfg.desired_at_orbits)
    if xdes is None:
        from formation_guidance.mean_elements import eci_from_mean_elements

        j2 = model.zonals.get(2, 0.0)
        xdes = np.concatenate(eci_from_mean_elements(mean0, model.mu, j2, model.re_m))
    d = coast_drift(x0[0], xdes, model, orbits)
    print(f"  desired pco_elements 2 km:   {_fmt(d)}")
    xc, xd = _bag_final_states(bag)
    d = coast_drift(xc, xd, model, orbits)
    print(f"  bag final state ({bag.name}): {_fmt(d)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--section", choices=["golden", "designs", "all"], default="all")
    ap.add_argument("--bag", type=Path, default=ROOT / "bags" / "sengupta_lyapunov")
    ap.add_argument("--orbits", type=float, default=5.0)
    ap.add_argument("--cases", choices=["low", "all"], default="low")
    ap.add_argument(
        "--one-shot",
        action="store_true",
        help="use the one-shot inverse (J2 sign flipped, the conversion before issue 11)",
    )
    args = ap.parse_args()
    if args.one_shot:
        one_shot = mean_elements._brouwer_map

        def _one_shot(el, j2=mean_elements.J2_EARTH, re_m=mean_elements.R_EARTH, **_):
            return one_shot(el, j2, re_m, -1.0)

        # mean_elements_from_eci (every caller's entry) looks the inverse up at call time.
        mean_elements.mean_from_osculating = _one_shot
    if args.section in ("golden", "all"):
        golden(args.bag, args.orbits)
    if args.section in ("designs", "all"):
        designs(args.orbits, args.cases)


def designs(orbits: float, cases: str) -> None:
    print("designs: not yet")


if __name__ == "__main__":
    main()
