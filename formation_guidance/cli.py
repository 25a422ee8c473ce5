"""The ``formation`` command: demo, plan, simulate, scenarios, bag (DESIGN.md contracts)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from formation_guidance import methods
from formation_guidance.errors import FormationError


def _cmd_scenarios(_args: argparse.Namespace) -> int:
    from formation_guidance.scenario import builtin_scenarios, load_scenario

    for name, path in builtin_scenarios().items():
        sc = load_scenario(path)
        desc = sc.source.get("description", "")
        print(f"{name:32s} {sc.maneuver.method:14s} {desc}")
    return 0


def _cmd_plan(args: argparse.Namespace) -> int:
    from formation_guidance.offline import plan_scenario, plans_json
    from formation_guidance.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    plans = plan_scenario(scenario, args.method)
    text = json.dumps(plans_json(plans), indent=2) + "\n"
    if args.output:
        Path(args.output).write_text(text)
    else:
        sys.stdout.write(text)
    for p in plans:
        ev = p.predicted
        met = ev.meets(scenario.maneuver.pos_tol_m, scenario.maneuver.vel_tol_mps)
        print(
            f"{p.deputy}: {p.method}, {len(p.burns)} burns, dv={ev.dv_total_mps:.5f} m/s, "
            f"Ex={ev.Ex_m:.4f} m, constraints {'met' if met else 'NOT met'}",
            file=sys.stderr,
        )
    if plans and "separation" in plans[0].extra:
        sep = plans[0].extra["separation"]
        pairs = ", ".join(
            f"{a['a']}-{a['b']} {a['distance_m']:.2f} m at {a['t_s']:.0f} s" for a in sep["pairs"]
        )
        print(f"closest approaches (keep-out {sep['keep_out_m']:g} m): {pairs}", file=sys.stderr)
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from formation_guidance.planning import plan_from_dict
    from formation_guidance.scenario import load_scenario
    from formation_sim.offline import simulate_scenario

    scenario = load_scenario(args.scenario)
    plans = None
    if args.plan and args.method:
        raise FormationError("--method: not with --plan (a plan names its method)")
    if args.plan:
        data = json.loads(Path(args.plan).read_text())
        plans = [plan_from_dict(d) for d in data.get("plans", [data])]
    integrator = None  # dop853: the plans' own (PLAN_INTEGRATOR), which reproduces predictions
    if _simulate_integrator(args.integrator, scenario, plans, args.method) == "taylor":
        from formation_guidance.propagator import TAYLOR_INTEGRATOR

        integrator = TAYLOR_INTEGRATOR
    result = simulate_scenario(scenario, plans, args.method, integrator)
    text = json.dumps(result, indent=2) + "\n"
    if args.output:
        Path(args.output).write_text(text)
    else:
        sys.stdout.write(text)
    for dep, err in result["errors_vs_target"].items():
        print(
            f"{dep}: {result['method']}, dv={result['dv_used_mps'][dep]:.5f} m/s, "
            f"Ex={err['Ex_m']:.4f} m",
            file=sys.stderr,
        )
    return 0


def _simulate_integrator(choice: str, scenario, plans, method: str | None) -> str:
    """``--integrator auto``: a coast (no burns flown, so no plan prediction to reproduce) flies
    the compiled Taylor kernel when heyoka is installed (20 orbits in ms instead of ~0.5 s,
    1e-6 m from an extended-precision reference: benchmarks/bench_coast.py); burns fly the
    numpy DOP853 their plans predict with. Otherwise the named integrator."""
    if choice != "auto":
        return choice
    if plans is not None:
        coast = not any(p.burns for p in plans)
    else:
        coast = methods.method(method or scenario.maneuver.method, "method").kind == "coast"
    if not coast:
        return "dop853"
    from formation_guidance.taylor_kernel import available

    return "taylor" if available() else "dop853"


def _cmd_elements(args: argparse.Namespace) -> int:
    import math

    import numpy as np

    from formation_guidance.elements import elements_from_eci
    from formation_guidance.mean_elements import mean_from_osculating

    x = np.array(args.eci, dtype=float)
    if not np.all(np.isfinite(x)) or np.linalg.norm(x[:3]) == 0:
        raise FormationError("--eci: need a finite state with r != 0")
    osc = elements_from_eci(x[:3], x[3:])
    if not 0 <= osc.e < 1:
        raise FormationError(f"--eci: not an elliptic orbit (e = {osc.e:.4g})")
    mean = mean_from_osculating(osc)
    keys = ("a_m", "e", "i_deg", "raan_deg", "argp_deg", "M_deg")

    def row(el):
        v = el.as_array()
        pairs = zip(keys, v, strict=True)
        return {k: float(math.degrees(c) if k.endswith("_deg") else c) for k, c in pairs}

    out = {"osculating": row(osc), "brouwer_mean": row(mean)}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{'':14s}" + "".join(f"{k:>16s}" for k in keys))
        for name, r in out.items():
            print(f"{name:14s}" + "".join(f"{r[k]:16.9g}" for k in keys))
    return 0


def _parse_formation(text: str):
    """--formation ato:SEP_M | pco:RADIUS_M:PHASE_DEG | delta:DI,DRAAN,DARGP,DM (rad)."""
    import math

    from formation_guidance.relative_orbits import FormationSpec

    kind, _, rest = text.partition(":")
    try:
        if "nan" in rest.lower() or "inf" in rest.lower():
            raise ValueError
        if kind == "ato":
            return FormationSpec("ato", {"separation_m": float(rest)})
        if kind == "pco":
            r, phase = rest.split(":")
            if not float(r) > 0:
                raise ValueError
            return FormationSpec(
                "pco", {"radius_m": float(r), "phase_rad": math.radians(float(phase))}
            )
        if kind == "delta":
            v = [float(x) for x in rest.split(",")]
            if len(v) != 4:
                raise ValueError
            return FormationSpec(
                "delta", dict(zip(("di", "draan", "dargp", "dM"), v, strict=True))
            )
    except ValueError:
        pass
    raise FormationError(
        f"--formation: {text!r} is not ato:SEP_M, pco:RADIUS_M:PHASE_DEG (radius > 0) or "
        "delta:DI,DRAAN,DARGP,DM (rad)"
    )


def _cmd_design(args: argparse.Namespace) -> int:
    import math

    import numpy as np

    from formation_guidance.elements import OrbitalElements
    from formation_guidance.formation_design import DESIGN_METHODS, design_deputy
    from formation_guidance.gravity import GravityModel
    from formation_guidance.mean_elements import eci_from_mean_elements

    if (args.chief_elements is None) == (args.chief_eci is None):
        raise FormationError("--chief-elements / --chief-eci: give exactly one of them")
    if args.method not in DESIGN_METHODS:
        raise FormationError(f"--method: one of {' | '.join(DESIGN_METHODS)}, got {args.method!r}")
    formation = _parse_formation(args.formation)
    model = GravityModel.with_degrees([2, 3, 4, 5, 6])
    j2 = model.zonals[2]
    if args.chief_elements is not None:
        a, e, i, raan, argp, M = args.chief_elements
        if not (np.all(np.isfinite(args.chief_elements)) and a > 0 and 0 <= e < 1):
            raise FormationError("--chief-elements: need finite values, A_M > 0, 0 <= E < 1")
        mean = OrbitalElements(a, e, *(math.radians(x) for x in (i, raan, argp, M)))
        try:
            chief = np.concatenate(eci_from_mean_elements(mean, model.mu, j2, model.re_m))
        except FormationError as exc:
            raise FormationError(f"--chief-elements: {exc}") from None
    else:
        chief = np.array(args.chief_eci, dtype=float)
        if not np.all(np.isfinite(chief)) or np.linalg.norm(chief[:3]) == 0:
            raise FormationError("--chief-eci: need a finite state with r != 0")
        if chief[3:] @ chief[3:] / 2 - model.mu / np.linalg.norm(chief[:3]) >= 0:
            raise FormationError("--chief-eci: not an elliptic orbit (energy >= 0)")
    from formation_guidance.mean_elements import MeanElementsError, mean_elements_from_eci

    option = "--chief-elements" if args.chief_elements is not None else "--chief-eci"
    try:  # the chief's own mean elements: a bad chief is named by its option
        mean_elements_from_eci(chief[:3], chief[3:], model.mu, j2, model.re_m)
    except MeanElementsError as exc:
        raise FormationError(f"{option}: {exc}") from None
    d = design_deputy(chief, formation, args.method, model)
    out = d.to_json()
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"formation design: {args.formation} by {args.method} (J2-J6 gravity, Brouwer mean)")
    for who in ("chief", "deputy"):
        r, v = out[who]["r_eci_m"], out[who]["v_eci_mps"]
        print(f"  {who:8s} r_eci_m   " + " ".join(f"{x:+16.3f}" for x in r))
        print(f"  {'':8s} v_eci_mps " + " ".join(f"{x:+16.6f}" for x in v))
    rel = out["relative_lvlh"]
    print("  relative r_m      " + " ".join(f"{x:+16.3f}" for x in rel["r_m"]))
    print("  (LVLH)   v_mps    " + " ".join(f"{x:+16.6f}" for x in rel["v_mps"]))
    keys = ("a_m", "e", "i_deg", "raan_deg", "argp_deg", "M_deg")
    print(f"  {'mean':8s}" + "".join(f"{k:>16s}" for k in keys))
    for who, row in out["mean_elements"].items():
        print(f"  {who:8s}" + "".join(f"{row[k]:16.9g}" for k in keys))
    drift = out["predicted_drift_m_per_orbit"]
    print(
        f"  predicted drift   along-track {drift['along_track']:+.4g} m/orbit, "
        f"cross-track {drift['cross_track']:.4g} m/orbit (mean rates, Eqs 2.15)"
    )
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from formation_guidance.demo import run_demo

    return run_demo(
        args.scenario,
        args.bag,
        args.sim_step,
        not args.no_plots,
        lockstep=args.lockstep,
        real_time_factor=args.rtf,
    )


def _cmd_campaign(args: argparse.Namespace) -> int:
    if args.campaign_command == "run":
        from formation_sim.campaign import (
            format_summary,
            load_campaign,
            run_campaign,
            write_results,
        )

        campaign = load_campaign(args.campaign)
        result = run_campaign(campaign, args.executor, args.workers, args.scheduler)
        path = write_results(result, campaign, args.output)
        print(format_summary(result.summary))
        print(f"rows: {args.output}  summary: {path}", file=sys.stderr)
        return 0
    from formation_sim.campaign_report import write_report

    for path in write_report(args.results, args.out_dir, args.studies):
        print(path)
    return 0


def _add_campaign_commands(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="campaign_command", required=True)
    run = sub.add_parser("run", help="fly a campaign file's samples, write Parquet + summary")
    run.add_argument("campaign", help="campaign YAML (docs/campaign.md)")
    run.add_argument("-o", "--output", required=True, help="results Parquet path")
    run.add_argument(
        "--executor", default="local", choices=("local", "processes", "dask"), help="default local"
    )
    run.add_argument("--workers", type=int, default=None, help="processes / Dask workers")
    run.add_argument("--scheduler", default=None, help="Dask scheduler address tcp://HOST:PORT")
    rep = sub.add_parser("report", help="histograms and the Eyer & Damaren studies, PNG")
    rep.add_argument("results", help="results Parquet written by `formation campaign run`")
    rep.add_argument("--out-dir", default=None, help="PNG folder (default: OUT_report)")
    rep.add_argument(
        "--studies",
        default="table6,pareto,map",
        help="comma list of table6, pareto, map, robust, or none (default table6,pareto,map)",
    )


def _cmd_bag(args: argparse.Namespace) -> int:
    from formation_guidance.bag_cli import run_bag_command

    return run_bag_command(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="formation", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("demo", help="fly a scenario with sim, guidance and recorder over DDS")
    p.add_argument("--scenario", default="canx45_ato1000_ato500", help="built-in name or path")
    p.add_argument(
        "--bag", default=None, help="bag folder to write (default out/<scenario>_<time>)"
    )
    p.add_argument("--sim-step", type=float, default=10.0, help="sim step (s), default 10")
    p.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")
    p.add_argument(
        "--lockstep",
        action="store_true",
        default=None,
        help="the sim steps only when every guidance node answered (deterministic; "
        "the default for continuous methods)",
    )
    p.add_argument(
        "--no-lockstep",
        dest="lockstep",
        action="store_false",
        help="no lockstep: the sim runs paced (continuous methods) or as fast as possible",
    )
    p.add_argument(
        "--rtf", type=float, default=0.0, help="real-time factor, e.g. 1 ... 1000 (0: AFAP)"
    )
    p.set_defaults(func=_cmd_demo)
    p = sub.add_parser("plan", help="plan a scenario offline (no ROS), write plan JSON")
    p.add_argument("scenario", help="built-in name or path")
    impulsive = methods.names("impulsive") + methods.names("formation")
    p.add_argument(
        "--method",
        default=None,
        choices=impulsive,
        help=f"{' | '.join(impulsive)} (default: the scenario's)",
    )
    p.add_argument("-o", "--output", default=None, help="plan JSON path (default stdout)")
    p.set_defaults(func=_cmd_plan)
    p = sub.add_parser("simulate", help="fly a scenario offline in the J2-J6 truth model")
    p.add_argument("scenario", help="built-in name or path")
    p.add_argument("--plan", default=None, help="plan JSON to fly (default: plan it now)")
    p.add_argument(
        "--method",
        default=None,
        choices=methods.names(),
        help=f"{' | '.join(methods.names())} (default: the scenario's; not with --plan)",
    )
    p.add_argument("-o", "--output", default=None, help="result JSON path (default stdout)")
    p.add_argument(
        "--integrator",
        default="auto",
        choices=("auto", "dop853", "taylor"),
        help="auto (default: taylor for a coast when heyoka is installed, else dop853) | "
        "dop853 (the plans' own) | taylor (compiled, extra 'fast'; ~100x faster on long coasts)",
    )
    p.set_defaults(func=_cmd_simulate)
    p = sub.add_parser("elements", help="osculating and Brouwer mean elements of an ECI state")
    p.add_argument(
        "--eci",
        nargs=6,
        type=float,
        required=True,
        metavar=("RX", "RY", "RZ", "VX", "VY", "VZ"),
        help="m, m/s",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_elements)
    p = sub.add_parser("design", help="a deputy's initial state for a formation (no ROS)")
    p.add_argument(
        "--chief-elements",
        nargs=6,
        type=float,
        default=None,
        metavar=("A_M", "E", "I_DEG", "RAAN_DEG", "ARGP_DEG", "M_DEG"),
        help="the chief's Brouwer mean elements",
    )
    p.add_argument(
        "--chief-eci",
        nargs=6,
        type=float,
        default=None,
        metavar=("RX", "RY", "RZ", "VX", "VY", "VZ"),
        help="the chief's ECI state, m and m/s",
    )
    p.add_argument(
        "--formation",
        required=True,
        help="ato:SEP_M | pco:RADIUS_M:PHASE_DEG | delta:DI,DRAAN,DARGP,DM (rad, mean)",
    )
    p.add_argument("--method", required=True, help="hcw | table32 | vadali1 | vadali2")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_design)
    p = sub.add_parser("scenarios", help="list the built-in scenarios")
    p.set_defaults(func=_cmd_scenarios)
    p = sub.add_parser("campaign", help="Monte Carlo campaigns: run (Parquet) and report (PNG)")
    _add_campaign_commands(p)
    p.set_defaults(func=_cmd_campaign)
    p = sub.add_parser("bag", help="inspect, check, plot, export or diff a recorded bag")
    from formation_guidance.bag_cli import add_bag_commands

    add_bag_commands(p)
    p.set_defaults(func=_cmd_bag)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except FormationError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (OSError, json.JSONDecodeError, UnicodeDecodeError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
