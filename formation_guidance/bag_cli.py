"""``formation bag info|check|plot|export|diff BAG``: the CLI wiring of msgs_py.bag_tools,
bag_check and bag_plot.

No rclpy: everything reads the bag files directly.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_bag_commands(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bag_command", required=True)
    p = sub.add_parser("info", help="duration, topics, types, counts and rates")
    p.add_argument("bag", help="bag folder or .mcap file")
    p = sub.add_parser(
        "check", help="validate CRCs and schemas, decode every message with two decoders"
    )
    p.add_argument("bag", help="bag folder or .mcap file")
    p = sub.add_parser("plot", help="LVLH trajectory (x-y, y-z), control and delta-v PNGs")
    p.add_argument("bag", help="bag folder or .mcap file")
    p.add_argument("-o", "--output", default=None, help="folder (default <bag>_plots)")
    p.add_argument("--scenario", default=None, help="overlay this scenario's target orbits")
    p = sub.add_parser("export", help="one CSV per topic")
    p.add_argument("bag", help="bag folder or .mcap file")
    p.add_argument("-o", "--output", default=None, help="folder (default <bag>_csv)")
    p.add_argument("--topics", nargs="*", default=[], help="only these topics")
    p = sub.add_parser(
        "recover", help="a valid bag of what is readable from a damaged one (a killed recorder)"
    )
    p.add_argument("bag", help="bag folder or .mcap file")
    p.add_argument("-o", "--output", default=None, help="bag folder (default <bag>_recovered)")
    p = sub.add_parser("diff", help="compare two bags message by message; first divergence")
    p.add_argument("bag", help="bag A")
    p.add_argument("other", help="bag B")
    p.add_argument("--topics", nargs="*", default=[], help="only these topics")
    p.add_argument("--atol", type=float, default=0.0, help="absolute tolerance on numbers")
    p.add_argument("--rtol", type=float, default=0.0, help="relative tolerance on numbers")


def _sibling(bag: str, suffix: str) -> Path:
    p = Path(bag)
    return p.parent / f"{p.stem if p.is_file() else p.name}{suffix}"


def run_bag_command(args: argparse.Namespace) -> int:
    """Exit codes: 0 fine; 1 check failed or bags differ; 2 bad arguments or unreadable bag."""
    from formation_guidance.errors import BagError
    from msgs_py import bag_check, bag_tools

    try:
        if args.bag_command == "info":
            print(bag_tools.format_info(bag_tools.bag_info(args.bag)))
            return 0
        if args.bag_command == "check":
            report = bag_check.check_bag(args.bag)
            note = bag_tools.recovery_note(args.bag)
            if report.ok:
                print(
                    f"{args.bag}: OK ({report.files} file(s), {report.schemas} schemas, "
                    f"{report.messages} messages decoded by mcap_ros2 and rosbags, CRCs valid)"
                    + (f"; {note}" if note else "")
                )
                return 0
            print(f"{args.bag}: FAILED, {len(report.problems)} problem(s):", file=sys.stderr)
            for problem in report.problems:
                print(f"  {problem}", file=sys.stderr)
            return 1
        if args.bag_command == "plot":
            from msgs_py.bag_plot import plot_flight

            targets = None
            if args.scenario:
                from formation_guidance.scenario import load_scenario
                from formation_guidance.viz import target_orbits

                targets = target_orbits(load_scenario(args.scenario))
            out = args.output or _sibling(args.bag, "_plots")
            for path in plot_flight(args.bag, out, targets):
                print(path)
            return 0
        if args.bag_command == "export":
            out = args.output or _sibling(args.bag, "_csv")
            for path in bag_tools.export_csv(args.bag, out, args.topics):
                print(path)
            return 0
        if args.bag_command == "recover":
            out = args.output or _sibling(args.bag, "_recovered")
            print(bag_tools.recover_bag(args.bag, out).describe())
            return 0
        if args.bag_command == "diff":
            diff = bag_tools.diff_bags(args.bag, args.other, args.topics, args.atol, args.rtol)
            if diff.equal:
                print(f"no divergence: {diff.compared} messages compared")
                return 0
            assert diff.first is not None
            print(f"first divergence: {diff.first.describe()}")
            print(f"  messages per topic: A {diff.counts_a}  B {diff.counts_b}")
            return 1
    except BagError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a damaged file raises whatever layer fails (mcap, zstd, cdr)
        bags = " ".join([args.bag] + ([args.other] if args.bag_command == "diff" else []))
        print(
            f"error: cannot read the bag: {type(exc).__name__}: {exc} "
            f"(run 'formation bag check' on {bags} for details)",
            file=sys.stderr,
        )
        return 2
    raise AssertionError(f"unhandled bag command {args.bag_command}")
