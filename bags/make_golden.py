"""Regenerate the golden bags of bags/ (what each holds and what its replay test checks:
bags/README.md).

    ROS_DOMAIN_ID=61 .venv/bin/python bags/make_golden.py [NAME ...]

For each golden: copy its scenario to ``bags/<name>.scenario.yaml`` (the replay tests use
this copy, so later edits of the built-in scenarios do not invalidate the bag), fly it with
``formation demo --sim-step 30 --no-plots`` (sim, guidance and recorder over DDS, loopback
only), and keep the replayed topics with ``msgs_py.bag_tools.filter_bag`` (zstd). The
command line and the demo's output are kept beside the bag in ``<name>.made.txt``.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import yaml

from formation_guidance.scenario import builtin_scenarios
from msgs_py.bag_check import check_bag
from msgs_py.bag_tools import filter_bag

HERE = Path(__file__).resolve().parent
SIM_STEP_S = 30.0  # coarser than the demo's 10 s: keeps each bag at tens of kB
STATES = ["/clock", "/chief/state", "/deputy1/state"]
IMPULSIVE_TOPICS = [*STATES, "/deputy1/burn_schedule"]
# The guidance node's commands and its status (V, its terms, the error states) per step.
CONTINUOUS_TOPICS = [*STATES, "/deputy1/accel_cmd", "/diagnostics"]


@dataclass(frozen=True)
class Golden:
    builtin: str  # built-in scenario it derives from
    overrides: dict  # maneuver keys replaced in the copy
    topics: list[str]
    lockstep: bool = False  # fly with ``formation demo --lockstep`` (every command on time)


GOLDENS = {
    "canx45_stm_corrected": Golden("canx45_ato1000_ato500", {}, IMPULSIVE_TOPICS),
    "canx45_stm": Golden("canx45_ato1000_ato500", {"method": "stm"}, IMPULSIVE_TOPICS),
    # One orbit of Table 5.4 case 1 (alpha0 0 -> 0) with a 30 s control period (one command
    # per sim step): a few hundred commands, tens of kB.
    "sengupta_lyapunov": Golden(
        "sengupta_lowe_pco1000_pco2000_a0_j2j6",
        {"periods": 1, "control_period_s": SIM_STEP_S},
        CONTINUOUS_TOPICS,
        lockstep=True,
    ),
}


def make(name: str) -> None:
    spec = GOLDENS[name]
    data = yaml.safe_load(builtin_scenarios()[spec.builtin].read_text())
    data["maneuver"].update(spec.overrides)
    data["name"] = name
    scenario_file = HERE / f"{name}.scenario.yaml"
    scenario_file.write_text(
        f"# Scenario of the golden bag bags/{name}/ (from built-in {spec.builtin}"
        + (f", with maneuver {spec.overrides}" if spec.overrides else "")
        + "). Written by bags/make_golden.py.\n"
        + yaml.safe_dump(data, sort_keys=False)
    )
    with tempfile.TemporaryDirectory() as tmp:
        flight = Path(tmp) / "flight"
        cmd = [
            sys.executable, "-m", "formation_guidance.cli", "demo",
            "--scenario", str(scenario_file), "--bag", str(flight),
            "--sim-step", str(SIM_STEP_S), "--no-plots",
        ] + (["--lockstep"] if spec.lockstep else [])  # fmt: skip
        # Exit 1 means the flight missed its tolerances: still a valid record to replay (plain
        # stm does, see bags/README.md); anything else is a failure to fly.
        proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True)
        sys.stdout.write(proc.stdout)
        sys.stderr.write(proc.stderr)
        if proc.returncode not in (0, 1) or not flight.is_dir():
            raise SystemExit(f"{name}: formation demo failed with exit code {proc.returncode}")
        out = HERE / name
        if out.exists():
            shutil.rmtree(out)
        counts = filter_bag(flight, out, spec.topics)
    report = check_bag(out)
    if not report.ok:
        raise SystemExit(f"{out}: {report.problems}")
    size = sum(f.stat().st_size for f in out.iterdir())
    summary = f"{out.name}: {counts}, {size / 1024:.1f} KiB"
    (HERE / f"{name}.made.txt").write_text(
        f"# How bags/{name}/ was made (bags/make_golden.py)\n"
        f"$ formation demo --scenario bags/{scenario_file.name} --bag FLIGHT "
        f"--sim-step {SIM_STEP_S:g} --no-plots{' --lockstep' if spec.lockstep else ''}\n"
        + "".join(
            ln + "\n"
            for ln in proc.stdout.splitlines()
            if not ln.startswith("  sim [") and "next:" not in ln and tmp not in ln
        )
        + f"# kept topics: {summary}\n"
    )
    print(summary)


def main(names: list[str]) -> None:
    for name in names or list(GOLDENS):
        make(name)


if __name__ == "__main__":
    main(sys.argv[1:])
