"""Drift per orbit of formations started by each design method, coasted in THE propagator.

Sections (each prints its figures):

- ``flight``: that scenario flown 3 orbits offline (the thesis's runs converge in ~3): the
  drift of its final states once control stops (before/after with ``--one-shot``).
- ``vadali``: Vadali 1999 Examples 1 and 2 (method 1 in both forms, method 2).

- ``golden``: the golden Lyapunov bag's scenario (bags/sengupta_lyapunov): drift of its
  pco_elements initial (1 km) and desired (2 km, truth) motions, and of the bag's final
  chief/deputy states once control stops, coasted 5 orbits under J2-J6. Run it once with
  this checkout and once with ``PYTHONPATH=<old checkout>`` and ``--bag <old bag>`` for a
  before/after comparison.
- ``designs``: along-track and cross-track drift per orbit of PCOs started with HCW
  conditions, Sengupta Table 3.2, Vadali 1999 method 1 and method 2 for the thesis cases,
  under J2-J6 and J2 only.

Usage:
    python reports/formation_drift_report.py [--section golden|flight|vadali|designs|all]
        [--bag DIR] [--orbits N] [--cases low|all] [--one-shot] [--plots DIR]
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


def flight(orbits: float) -> None:
    """The golden bag's scenario flown for 3 orbits (Table 5.4 case 1, offline closed loop):
    drift of the final chief/deputy states once control stops."""
    import dataclasses

    from formation_sim.closed_loop import fly_continuous

    sc = load_scenario(ROOT / "bags" / "sengupta_lyapunov.scenario.yaml")
    sc = dataclasses.replace(sc, maneuver=dataclasses.replace(sc.maneuver, periods=3.0))
    run = fly_continuous(sc)
    xf = run.states_eci[-1]
    err = np.linalg.norm(run.rel_deputy_lvlh[-1, :3] - run.rel_desired_lvlh[-1, :3])
    d = coast_drift(xf[0], xf[1], sc.gravity, int(orbits), t0_s=float(run.t_s[-1]))
    print(
        f"\nLyapunov flight, 3 orbits (dv {run.dv_used_mps:.5f} m/s, final position error "
        f"{err:.3f} m), final state coasted {orbits:g} orbits in J2-J6: {_fmt(d)} m per orbit"
    )


def vadali_examples() -> None:
    """Vadali 1999 Examples 1 and 2: method 1 (both forms) and method 2."""
    from formation_guidance.vadali_design import (
        GeometricDifferences,
        energy_hz,
        eq17_18_differences,
        method1_state,
        method2_state,
    )

    j2 = GravityModel.with_degrees([2])
    ex1 = np.array([5883739.7, 2274250.9, 2524067.2, -3927.3, 4546.9, 5053.3])
    d1 = GeometricDifferences(*np.radians([0.002, 0.005, 0.01, -0.01]))  # degrees, see docs
    print("\nVadali 1999 Example 1 (differences read as degrees), km and km/s:")
    print("  paper     dr [-1.320 -0.1061 -0.511]  dv [-1.08e-3 0.377e-3 1.15e-3]")
    for form in (False, True):
        x, chief, _ = method1_state(ex1, d1, j2, energy_form=form)
        dr, dv = (x - ex1)[:3] / 1e3, (x - ex1)[3:] / 1e3
        name = "Eqs 17-18" if form else "Eqs 20-21"
        dr_s = np.array2string(dr, precision=5)
        dv_s = np.array2string(dv, formatter={"float": lambda v: f"{v:.4e}"})
        print(f"  {name} dr {dr_s}  dv {dv_s}")
        E0, H0 = energy_hz(ex1, j2)
        E1, H1 = energy_hz(x, j2)
        dE, dHz = eq17_18_differences(chief, d1.di, j2)
        print(
            f"            true dE {E1 - E0:.5f} (Eq. 17: {dE:.5f}) m^2/s^2, "
            f"dH_z {H1 - H0:.1f} (Eq. 18: {dHz:.1f}) m^2/s"
        )
    print(
        f"  chief mean a {chief.a_m:.1f} m (paper 7152991.7), e {chief.e:.5f} (.0499), "
        f"i {chief.i_rad:.5f} (0.8377)"
    )
    from formation_guidance.elements import elements_from_eci
    from formation_guidance.mean_elements import mean_elements_from_eci

    plus = mean_elements_from_eci(ex1[:3], np.array([3927.3, 4546.9, 5053.3]))
    print(f"  with v_x printed as +3.9273 km/s instead: mean e {plus.e:.4f}, a {plus.a_m:.0f} m")
    ex2 = np.array([7300e3, 0.0, 0.0, 0.0, 600.0, 8000.0])
    m2 = mean_elements_from_eci(ex2[:3], ex2[3:])
    one_shot = mean_elements._brouwer_map(
        elements_from_eci(ex2[:3], ex2[3:]), mean_elements.J2_EARTH, mean_elements.R_EARTH, -1.0
    )
    print(
        f"\nVadali 1999 Example 2 mean elements: a {m2.a_m:.2f} m (paper 8876786), e {m2.e:.6f} "
        f"(0.1781), i {m2.i_rad:.7f} (1.49589); one-shot inverse a {one_shot.a_m:.2f} m"
    )
    x1, chief, _ = method1_state(ex2, GeometricDifferences(di=np.arctan(1 / 8876.786)), j2)
    sol = method2_state(ex2, x1, j2)
    print("\nVadali 1999 Example 2: 10 orbits of J2, y at k t_f and orbit-averaged, m per orbit")
    print(
        f"  method 2: t_f {sol.t_f_s:.2f} s, {sol.iterations} Newton steps, residual at t_f "
        f"{np.array2string(sol.residual, precision=4)}"
    )
    for name, x in (("method 1", x1), ("method 2", sol.deputy_x0)):
        d = coast_drift(ex2, x, j2, 10, period_s=sol.t_f_s)
        print(
            f"  {name}: strobe@t_f {d.along_track_strobe_m:+.6f}  orbit-averaged "
            f"{d.along_track_m:+.4f}  cross {d.cross_track_m:+.4f}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--section", choices=["golden", "flight", "vadali", "designs", "all"], default="all"
    )
    ap.add_argument("--bag", type=Path, default=ROOT / "bags" / "sengupta_lyapunov")
    ap.add_argument("--orbits", type=float, default=5.0)
    ap.add_argument("--cases", choices=["low", "all"], default="low")
    ap.add_argument(
        "--plots", type=Path, default=None, help="write relative-orbit PNGs here (reports/out)"
    )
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
    if args.section in ("flight", "all"):
        flight(args.orbits)
    if args.section in ("vadali", "all"):
        vadali_examples()
    if args.section in ("designs", "all"):
        designs(args.orbits, args.cases, args.plots)


# Thesis cases (Sengupta 2003 Ch. 3-4): chief mean elements (a_m, e, i_deg, M_deg), rho, alpha0.
LOW_E = [((7100e3, 0.005, 70.0, 0.0), rho, a0) for rho in (1000.0, 2000.0) for a0 in (0.0, 90.0)]
HIGH_E = [
    ((12000e3, 0.4, 70.0, 180.0), 100e3, 0.0),  # apogee
    ((12000e3, 0.4, 70.0, 0.0), 100e3, 0.0),  # perigee
    ((42095.7e3, 0.8182, 50.0, 180.0), 20e3, 0.0),  # apogee
]


def _plot(name: str, xc: np.ndarray, rows: dict, orbits: int, out: Path) -> None:
    """Relative orbits of each design coasted in J2-J6 (like Sengupta Figs 3.4-3.9): y-x
    and z-y in the chief's LVLH frame."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from formation_guidance.frames import relative_state
    from formation_guidance.propagator import propagate

    T = 2 * np.pi / np.sqrt(J2J6.mu / np.linalg.norm(xc[:3]) ** 3)
    t = np.linspace(0.0, orbits * T, orbits * 120 + 1)
    fig, ax = plt.subplots(1, 2, figsize=(11, 5))
    for method, d in rows.items():
        tr = propagate(np.array([xc, d.deputy_x]), 0.0, t[-1], J2J6, t_eval=t)
        rel = np.array([relative_state(x[0], x[1], J2J6) for x in tr.states])
        ax[0].plot(rel[:, 1], rel[:, 0], lw=0.8, label=method)
        ax[1].plot(rel[:, 1], rel[:, 2], lw=0.8, label=method)
    ax[0].set(xlabel="y along-track (m)", ylabel="x radial (m)", title=name)
    ax[1].set(xlabel="y along-track (m)", ylabel="z cross-track (m)")
    ax[0].legend()
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / f"{name}.png", dpi=110)
    plt.close(fig)
    print(f"  wrote {out / (name + '.png')}")


def designs(orbits: float, cases: str, plots: Path | None = None) -> None:
    from formation_guidance.elements import OrbitalElements
    from formation_guidance.errors import FormationError
    from formation_guidance.formation_design import DESIGN_METHODS, design_deputy
    from formation_guidance.mean_elements import eci_from_mean_elements
    from formation_guidance.relative_orbits import FormationSpec

    j2 = GravityModel.with_degrees([2])
    print(
        f"\ndesigns: drift in m per orbit (orbit-averaged along-track y, per-orbit peak |z|; "
        f"strobe: y at k T), J2-J6 over {orbits:g} orbits, J2 alone over 10 orbits"
    )
    for (a, e, i_deg, M_deg), rho, a0 in LOW_E + (HIGH_E if cases == "all" else []):
        chief_mean = OrbitalElements(a, e, np.radians(i_deg), 0.0, 0.0, np.radians(M_deg))
        xc = np.concatenate(eci_from_mean_elements(chief_mean, J2J6.mu, J2J6.zonals[2]))
        f = FormationSpec("pco", {"radius_m": rho, "phase_rad": np.radians(a0)})
        print(
            f"\n  a = {a / 1e3:g} km, e = {e:g}, i = {i_deg:g} deg, M0 = {M_deg:g} deg, "
            f"PCO rho = {rho:g} m, alpha0 = {a0:g} deg"
        )
        print(
            f"  {'method':8s} {'J2-J6 along':>12s} {'cross':>9s} {'strobe':>9s} | "
            f"{'J2 along':>10s} {'cross':>9s} {'strobe':>9s} {'strobe@t_f':>11s}  "
            f"{'|r0| m':>9s}"
        )
        t_f = None
        rows = {}
        for method in DESIGN_METHODS:
            try:
                d = design_deputy(xc, f, method, J2J6)
            except FormationError as exc:
                print(f"  {method:8s} failed: {exc}")
                continue
            t_f = d.info.get("t_f_s", t_f)
            rows[method] = d
            if "residual" in d.info:
                res = np.array2string(d.info["residual"], precision=4)
                print(f"  vadali2: t_f {t_f:.2f} s, LVLH state at t_f minus at 0: {res}")
        if plots is not None:
            keep = {m: d for m, d in rows.items() if np.linalg.norm(d.relative_lvlh[:3]) < 3 * rho}
            _plot(
                f"design_a{a / 1e3:g}_e{e:g}_rho{rho:g}_alpha{a0:g}", xc, keep, int(orbits), plots
            )
        for method, d in rows.items():
            k6 = coast_drift(xc, d.deputy_x, J2J6, int(orbits))
            k2 = coast_drift(xc, d.deputy_x, j2, 10)
            st = (
                coast_drift(xc, d.deputy_x, j2, 10, period_s=t_f).along_track_strobe_m
                if t_f
                else np.nan
            )
            print(
                f"  {method:8s} {k6.along_track_m:+12.4f} {k6.cross_track_m:+9.4f} "
                f"{k6.along_track_strobe_m:+9.4f} | {k2.along_track_m:+10.4f} "
                f"{k2.cross_track_m:+9.4f} {k2.along_track_strobe_m:+9.4f} {st:+11.5f}  "
                f"{np.linalg.norm(d.relative_lvlh[:3]):9.1f}"
            )


if __name__ == "__main__":
    main()
