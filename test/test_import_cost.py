"""What `formation simulate` / `formation plan` import (issue 14 item 5): heavy modules are
loaded only where they are used, so a coast or a flown plan starts in ~0.3 s instead of
~1.2 s (scipy.integrate alone cost 0.4-0.6 s at module load). Each command runs in a fresh
interpreter and reports which heavy modules ended up in sys.modules; no timing is asserted,
so the test does not depend on machine speed (benchmarks/bench_coast.py measures that)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
HEAVY = (
    "scipy",
    "scipy.integrate",
    "scipy.optimize",
    "scipy.special",
    "scipy.ndimage",
    "matplotlib",
    "pyarrow",
    "dask",
    "heyoka",
    "numba",
    "rclpy",
)
# What a plan legitimately needs: the planners' and the closest-approach minimisers.
PLAN_USES = {"scipy", "scipy.optimize", "scipy.special"}
CHIEF = {"perigee_alt_m": 550000, "e": 0.025, "i_deg": 97.6, "raan_deg": 99.56}
SCENARIO = {
    "name": "import_cost",
    "chief": {**CHIEF, "argp_deg": 0, "M_deg": 0},
    "deputies": [
        {
            "name": "deputy1",
            "initial": {"type": "ato", "separation_m": 1000},
            "target": {"type": "ato", "separation_m": 900},
            "thruster": {"accel_max_mps2": 0.0008475},
        }
    ],
    # Fixed impulse times: the planner corrects once instead of searching (fast).
    "maneuver": {"method": "stm_corrected", "duration_s": 1500, "t1_s": 10.0, "t2_s": 1100.0},
    "gravity": {"zonals": [2, 3, 4, 5, 6]},
}
CONTINUOUS = {
    "name": "import_cost_lyapunov",
    "chief": {"a_m": 7100000, "e": 0.005, "i_deg": 70, "raan_deg": 0, "argp_deg": 0, "M_deg": 0},
    "deputies": [
        {
            "name": "deputy1",
            "initial": {"type": "pco_elements", "radius_m": 1000, "phase_deg": 0},
            "target": {"type": "pco_elements", "radius_m": 1100, "phase_deg": 0},
            "thruster": {"accel_max_mps2": 0.01},
        }
    ],
    "maneuver": {"method": "lyapunov", "duration_s": 30, "control_period_s": 10},
    "gravity": {"zonals": [2, 3, 4, 5, 6]},
}
CHILD = f"""
import json, sys
from formation_guidance import cli
rc = cli.main(sys.argv[1:]) if sys.argv[1:] else 0
print(json.dumps({{"rc": rc, "loaded": [m for m in {HEAVY!r} if m in sys.modules]}}))
"""
IMPORT_ONLY = (
    "import formation_guidance.offline, formation_guidance.planning, formation_guidance.scenario,"
    " formation_sim.offline, formation_sim.closed_loop, formation_guidance.continuous_guidance\n"
)


def _run(*argv: str, prelude: str = "") -> set[str]:
    """Heavy modules loaded by one `formation` command in a fresh interpreter."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run(
        [sys.executable, "-c", prelude + CHILD, *argv],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["rc"] == 0, out.stderr
    return set(report["loaded"])


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("import_cost")
    paths = {"scenario": d / "s.yaml", "continuous": d / "c.yaml"}
    paths["scenario"].write_text(yaml.safe_dump(SCENARIO))
    paths["continuous"].write_text(yaml.safe_dump(CONTINUOUS))
    return {**paths, "dir": d}


@pytest.fixture(scope="module")
def planned(files) -> tuple[set[str], Path]:
    """(heavy modules `formation plan` loaded, the plan it wrote)."""
    plan = files["dir"] / "plan.json"
    return _run("plan", str(files["scenario"]), "-o", str(plan)), plan


def test_the_command_modules_import_nothing_heavy() -> None:
    """The CLI, scenario, planning (planners are loaded per method), offline flight and the
    continuous executives' modules: no scipy, plotting, Parquet, Dask, heyoka or ROS."""
    assert _run(prelude=IMPORT_ONLY) == set()


def test_the_node_shells_import_nothing_heavy_but_ros() -> None:
    """The demo starts these as processes: the guidance node loads the continuous executives
    (low_thrust's shooting solver among them) and plans with scipy only when a plan is asked."""
    nodes = "import formation_guidance.guidance_node, formation_sim.sim_node\n"
    assert _run(prelude=nodes) <= {"rclpy"}


def test_plan_imports_only_what_planning_uses(planned) -> None:
    loaded, _ = planned
    assert loaded <= PLAN_USES, loaded - PLAN_USES
    assert "scipy.integrate" not in loaded


def test_flying_a_plan_and_coasting_import_nothing_heavy(files, planned) -> None:
    _, plan = planned
    flown = files["dir"] / "flown.json"
    assert _run("simulate", str(files["scenario"]), "--plan", str(plan), "-o", str(flown)) == set()
    coast = ["simulate", str(files["scenario"]), "--method", "none", "--integrator", "dop853"]
    assert _run(*coast, "-o", str(files["dir"] / "coast.json")) == set()


def test_continuous_flight_imports_no_scipy(files) -> None:
    out = files["dir"] / "lyapunov.json"
    assert _run("simulate", str(files["continuous"]), "-o", str(out)) == set()


def test_a_coast_flies_the_taylor_kernel_by_default_and_agrees_with_numpy(files) -> None:
    """--integrator auto: a coast has no plan prediction to reproduce, so it flies the
    compiled kernel when heyoka is installed; the numpy DOP853 stays the reference."""
    pytest.importorskip("heyoka")
    coast = ["simulate", str(files["scenario"]), "--method", "none"]
    auto, ref = files["dir"] / "auto.json", files["dir"] / "ref.json"
    assert _run(*coast, "-o", str(auto)) == {"heyoka"}
    assert _run(*coast, "--integrator", "dop853", "-o", str(ref)) == set()
    got, want = (json.loads(p.read_text())["final"] for p in (auto, ref))
    for name in want:
        diff = np.subtract(got[name]["r_eci_m"], want[name]["r_eci_m"])
        assert 0 < np.abs(diff).max() < 1e-3  # a different integrator, agreeing to 1 mm
