"""Sengupta 2003 Secs 3.6 and 4.5: errors of the unit-sphere model (mean and osculating
elements) and of the linearised geometric model (Eq. 3.17) against the nonlinear propagator
(J2, and J2-J6) over 10 orbits, on the thesis's cases; PNG plots like Figs 3.4-3.9, 4.4-4.6
and 4.8-4.13, and a table beside what the thesis says of each figure.

Deputies: the chief's mean elements plus Sengupta Table 3.2 (formation_design.py); both
spacecraft start in the truth model at the Brouwer osculating state of their mean elements
(mean_elements.eci_from_mean_elements) and the models are evaluated from the same mean
elements. Low-eccentricity cases run on a time grid, the eccentric ones on a grid of the
chief's true anomaly (the Ch. 4 form; the truth is sampled at the same times).
Usage: python reports/unit_sphere_report.py [--out DIR] [--points-per-orbit N] [--no-plots]
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from formation_guidance.elements import OrbitalElements, elements_from_eci
from formation_guidance.formation_design import add_differences, pco_element_differences
from formation_guidance.frames import lvlh_from_eci
from formation_guidance.gravity import GravityModel
from formation_guidance.kepler import true_from_mean
from formation_guidance.mean_elements import eci_from_mean_elements
from formation_guidance.propagator import propagate
from formation_guidance.unit_sphere import (
    chief_time_from_true_anomaly,
    geometric_motion,
    osculating_angle_history,
    unit_sphere_motion,
    unit_sphere_motion_true_anomaly,
)

ORBITS = 10
LOW_E = OrbitalElements(7100e3, 0.005, math.radians(70), 0.0, 0.0, 0.0)
HIGH_E = OrbitalElements(42095.7e3, 0.8182, math.radians(50), 0.0, 0.0, math.pi)
MID_PERIGEE = OrbitalElements(12000e3, 0.4, math.radians(50), 0.0, 0.0, 0.0)
MID_APOGEE = OrbitalElements(12000e3, 0.4, math.radians(50), 0.0, 0.0, math.pi)
TRUTHS = {
    "J2": GravityModel.with_degrees([2]),
    "J2-J6": GravityModel.with_degrees([2, 3, 4, 5, 6]),
}
MODELS = ("unit sphere, mean", "unit sphere, osc", "geometric, mean")


@dataclass(frozen=True)
class Case:
    key: str
    chief: OrbitalElements
    rho_m: float
    alpha0_deg: float
    anomaly_grid: bool  # chief true anomaly as the independent variable (Ch. 4)


CASES = [
    Case("lowe_1km_a0", LOW_E, 1e3, 0.0, False),
    Case("lowe_1km_a90", LOW_E, 1e3, 90.0, False),
    Case("lowe_20km_a0", LOW_E, 20e3, 0.0, False),
    Case("lowe_20km_a90", LOW_E, 20e3, 90.0, False),
    Case("highe_20km_a0_apogee", HIGH_E, 20e3, 0.0, True),
    Case("highe_20km_a90_apogee", HIGH_E, 20e3, 90.0, True),
    Case("e04_100km_a0_perigee", MID_PERIGEE, 100e3, 0.0, True),
    Case("e04_100km_a90_perigee", MID_PERIGEE, 100e3, 90.0, True),
    Case("e04_100km_a0_apogee", MID_APOGEE, 100e3, 0.0, True),
    Case("e04_100km_a90_apogee", MID_APOGEE, 100e3, 90.0, True),
]

# What the thesis says of each figure (Sec. 3.6, Sec. 4.5), and the cases it is about.
THESIS = [
    (
        "Figs 3.4-3.6",
        ("lowe_1km_a0", "lowe_1km_a90"),
        "1 km, mean elements: errors 'of the order of a few meters'; alpha0 = 90 lower than "
        "alpha0 = 0; 'considerably less if osculating elements are used'",
    ),
    (
        "Figs 3.7-3.9",
        ("lowe_20km_a0", "lowe_20km_a90"),
        "20 km: y errors of unit sphere and linearised model 'almost the same'; z (and x) "
        "errors 'much larger with the linearized model' and 'no longer of zero mean'",
    ),
    (
        "Figs 4.4-4.6",
        ("highe_20km_a0_apogee", "highe_20km_a90_apogee"),
        "e = 0.8182, 20 km: osculating elements 'highly accurate'; mean-element errors "
        "'remain bounded over the period of 10 orbits' (no values printed)",
    ),
    (
        "Figs 4.8-4.13",
        tuple(c.key for c in CASES if c.key.startswith("e04")),
        "e = 0.4, 100 km: apogee establishment lower errors than perigee; apogee + osculating:"
        " x 'less than 1m', y 'of the order of a few meters'; perigee: y amplitude grows",
    ),
]


def deputy_of(case: Case) -> OrbitalElements:
    d = pco_element_differences(case.chief, case.rho_m, math.radians(case.alpha0_deg))
    return add_differences(case.chief, d)


def grid(case: Case, points_per_orbit: int) -> tuple[np.ndarray, np.ndarray | None]:
    """Times (s) and, on the true-anomaly grid, the chief's mean true anomalies (rad)."""
    n = ORBITS * points_per_orbit + 1
    if not case.anomaly_grid:
        return np.linspace(0.0, ORBITS * case.chief.period_s(), n), None
    f = case.chief.nu_rad + np.linspace(0.0, 2 * math.pi * ORBITS, n)
    return chief_time_from_true_anomaly(case.chief, f), f


def _lvlh_many(s: np.ndarray) -> np.ndarray:
    return np.array([lvlh_from_eci(x[0, :3], x[0, 3:], x[1, :3], x[1, 3:])[0] for x in s])


def run_case(case: Case, points_per_orbit: int) -> dict:
    deputy = deputy_of(case)
    t, f = grid(case, points_per_orbit)
    if f is None:
        mean = unit_sphere_motion(case.chief, deputy, t)
    else:  # Ch. 4: the chief by its true anomaly, Kepler's equation for the deputy only
        mean = unit_sphere_motion_true_anomaly(case.chief, deputy, f)
    t = np.maximum(mean.t_s, 0.0)  # Eq. 4.3 gives t(f0) = 0 to round-off, maybe -1e-13
    models = {
        MODELS[0]: mean.r_lvlh_m,
        MODELS[1]: unit_sphere_motion(case.chief, deputy, t, elements="osculating").r_lvlh_m,
        MODELS[2]: geometric_motion(case.chief, deputy, t).r_lvlh_m,
    }
    x0 = np.array([np.concatenate(eci_from_mean_elements(el)) for el in (case.chief, deputy)])
    errors = {}
    for tname, model in TRUTHS.items():
        traj = propagate(x0, 0.0, float(t[-1]), model, t_eval=t)
        ref = _lvlh_many(traj.states)
        errors[tname] = {m: r - ref for m, r in models.items()}
        if tname == "J2":
            errors["truth_J2"] = ref
    return {"t": t, "T": case.chief.period_s(), "errors": errors}


def summarise(key: str, res: dict) -> list[str]:
    """One line per truth and model: max |error| per axis over 10 orbits, the mean of z,
    the max |error| in the last orbit over that in the first (growth) and the x error at the
    start (the mean models' mean-to-osculating offset)."""
    t, T = res["t"], res["T"]
    first, last = t <= T, t >= t[-1] - T
    lines = []
    for tname in TRUTHS:
        for m in MODELS:
            e = res["errors"][tname][m]
            mx = np.abs(e).max(axis=0)
            growth = np.abs(e[last]).max() / max(np.abs(e[first]).max(), 1e-12)
            lines.append(
                f"  {key:24s} {tname:6s} {m:19s} "
                f"{mx[0]:10.3f} {mx[1]:10.3f} {mx[2]:10.3f} {e[:, 2].mean():+10.3f} {growth:8.2f}"
                f" {e[0, 0]:+9.3f}"
            )
    return lines


def theory_residual(case: Case, orbits: int = 2) -> list[str]:
    """Where the osculating model's remaining error comes from: each spacecraft's radius and
    argument of latitude from the Brouwer map of its mean-rate elements against the J2
    truth's osculating values, and the chief-deputy difference of the latter."""
    deputy = deputy_of(case)
    t = np.linspace(0.0, orbits * case.chief.period_s(), 100 * orbits + 1)
    x0 = np.array([np.concatenate(eci_from_mean_elements(el)) for el in (case.chief, deputy)])
    traj = propagate(x0, 0.0, float(t[-1]), TRUTHS["J2"], t_eval=t)
    lines, dth = [], []
    for k, (name, el) in enumerate((("chief", case.chief), ("deputy", deputy))):
        h = osculating_angle_history(el, t)
        osc = [elements_from_eci(s[:3], s[3:]) for s in traj.states[:, k]]
        theta = np.array([o.argp_rad + float(true_from_mean(o.M_rad, o.e)) for o in osc])
        d = theta - h.theta_rad
        dth.append(d - 2 * np.pi * np.round(d / (2 * np.pi)))
        r = np.linalg.norm(traj.states[:, k, :3], axis=1)
        lines.append(
            f"  {name:6s}: max |r - r_model| {np.abs(r - h.r_m).max():7.3f} m, "
            f"max |theta - theta_model| a {np.abs(dth[-1]).max() * el.a_m:7.3f} m"
        )
    de_e = (deputy.e - case.chief.e) / case.chief.e
    lines.append(
        f"  deputy - chief: max a |d theta| {np.abs(dth[1] - dth[0]).max() * case.chief.a_m:.3f}"
        f" m (de / e = {de_e:+.4f})"
    )
    return lines


def plot(results: dict, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    written = []
    axes_names = ("x", "y", "z")

    def orbits(key):
        r = results[key]
        return r["t"] / r["T"]

    def err(key, model, axis):
        return results[key]["errors"]["J2"][model][:, axis]

    def save(fig, name):
        fig.tight_layout()
        path = out / name
        fig.savefig(path, dpi=90)
        plt.close(fig)
        written.append(path)

    # Figs 3.4-3.6: 1 km, unit sphere with mean elements (osculating dotted, for reference).
    for k, ax_name in enumerate(axes_names):
        fig, axs = plt.subplots(1, 2, figsize=(10, 3.5))
        for ax, key, lab in zip(axs, ("lowe_1km_a0", "lowe_1km_a90"), ("0", "90"), strict=True):
            ax.plot(orbits(key), err(key, MODELS[0], k), "b-", label="mean elements")
            ax.plot(orbits(key), err(key, MODELS[1], k), "k:", label="osculating")
            ax.set(
                title=f"rho = 1 km, alpha0 = {lab} deg",
                xlabel="orbits",
                ylabel=f"{ax_name} error (m)",
            )
            ax.legend(fontsize=7)
        save(fig, f"fig3_{4 + k}_{ax_name}_error_1km.png")
    # Figs 3.7-3.9: 20 km, unit sphere (blue solid) vs geometric (red dashed).
    for k, ax_name in enumerate(axes_names):
        fig, axs = plt.subplots(1, 2, figsize=(10, 3.5))
        for ax, key, lab in zip(axs, ("lowe_20km_a0", "lowe_20km_a90"), ("0", "90"), strict=True):
            ax.plot(orbits(key), err(key, MODELS[0], k), "b-", label="unit sphere")
            ax.plot(orbits(key), err(key, MODELS[2], k), "r--", label="geometric (Eq. 3.17)")
            ax.set(
                title=f"rho = 20 km, alpha0 = {lab} deg",
                xlabel="orbits",
                ylabel=f"{ax_name} error (m)",
            )
            ax.legend(fontsize=7)
        save(fig, f"fig3_{7 + k}_{ax_name}_error_20km_geometric.png")
    # Figs 4.4-4.6 (e = 0.8182) and 4.8-4.13 (e = 0.4): mean (left) and osculating (right).
    groups = [
        ("fig4_{n}_{ax}_error_highe.png", (4, 5, 6), "highe_20km_a{}_apogee", "e 0.8182, 20 km"),
        (
            "fig4_{n}_{ax}_error_e04_perigee.png",
            (8, 10, 12),
            "e04_100km_a{}_perigee",
            "e 0.4 perigee",
        ),
        (
            "fig4_{n}_{ax}_error_e04_apogee.png",
            (9, 11, 13),
            "e04_100km_a{}_apogee",
            "e 0.4 apogee",
        ),
    ]
    for pattern, numbers, key_fmt, title in groups:
        for k, ax_name in enumerate(axes_names):
            fig, axs = plt.subplots(1, 2, figsize=(10, 3.5))
            for ax, model, lab in zip(
                axs, MODELS[:2], ("(a) mean", "(b) osculating"), strict=True
            ):
                for a0, style in (("0", "b-"), ("90", "r--")):
                    key = key_fmt.format(a0)
                    ax.plot(orbits(key), err(key, model, k), style, label=f"alpha0 = {a0}")
                ax.set(title=f"{title}: {lab}", xlabel="orbits", ylabel=f"{ax_name} error (m)")
                ax.legend(fontsize=7)
            save(fig, pattern.format(n=numbers[k], ax=ax_name))
    # Fig. 3.3 / 4.7 analogue: the truth's relative orbits in the theta-h plane.
    fig, axs = plt.subplots(1, 2, figsize=(8, 4))
    for ax, key in zip(axs, ("lowe_1km_a0", "highe_20km_a0_apogee"), strict=True):
        ref = results[key]["errors"]["truth_J2"]
        ax.plot(ref[:, 1], ref[:, 2], lw=0.6)
        ax.set(title=key, xlabel="y (m)", ylabel="z (m)", aspect="equal")
    save(fig, "fig3_3_4_7_relative_orbits.png")
    return written


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="reports/out", help="directory for the PNG plots")
    p.add_argument("--points-per-orbit", type=int, default=200)
    p.add_argument("--no-plots", action="store_true")
    args = p.parse_args()
    if args.points_per_orbit < 8:
        p.error("--points-per-orbit: must be at least 8")
    results = {c.key: run_case(c, args.points_per_orbit) for c in CASES}
    print(
        f"Max |error| (m) per LVLH axis over {ORBITS} orbits against the propagator "
        "(mean z error; growth = max |error| in the last orbit / in the first; x error at t = 0)"
    )
    print(
        f"  {'case':24s} {'truth':6s} {'model':19s} {'x':>10s} {'y':>10s} {'z':>10s} "
        f"{'mean z':>10s} {'growth':>8s} {'x(t=0)':>9s}"
    )
    for c in CASES:
        for line in summarise(c.key, results[c.key]):
            print(line)
    print("\nWhat the thesis says (Sengupta 2003), beside our J2 figures (max |x|, |y|, |z| m):")
    for figs, keys, says in THESIS:
        print(f"  {figs}: {says}")
        for key in keys:
            e = results[key]["errors"]["J2"]
            cells = "; ".join(
                f"{m}: " + " ".join(f"{v:.3g}" for v in np.abs(e[m]).max(axis=0)) for m in MODELS
            )
            print(f"    {key:24s} {cells}")
    key = "lowe_1km_a90"
    print(
        f"\nFirst-order theory residual, {key}, 2 orbits of J2 truth (osculating model's "
        "angle histories against the truth's osculating elements):"
    )
    for line in theory_residual(next(c for c in CASES if c.key == key)):
        print(line)
    if not args.no_plots:
        for path in plot(results, Path(args.out)):
            print(f"wrote {path}")


if __name__ == "__main__":
    main()
