"""Clean errors from every executable (issue 16 item 6): a parameter of the wrong type, a
missing or malformed ``--params-file``, an unknown parameter (a typo, or a parameter of
another mode), out-of-range values and an unwritable bag path each end the process with one
line naming the problem and exit code 2, never a traceback."""

from __future__ import annotations

import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from common import ros_test_env

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
GOLDEN = str(REPO / "bags" / "canx45_stm")
# executable module, a float parameter of it, parameters it needs to get that far
EXECUTABLES = {
    "formation-sim": ("formation_sim.sim_node", "step_s", []),
    "formation-guidance": ("formation_guidance.guidance_node", "stale_after_s", []),
    "formation-recorder": ("msgs_py.recorder_node", "discovery_period_s", []),
    "formation-player": ("msgs_py.player_node", "rate", ["-p", f"bag:={GOLDEN}"]),
    "formation-viz": ("formation_guidance.viz_node", "publish_every_s", []),
}


def _run(module: str, *ros_args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", module, "--ros-args", *ros_args],
        env=ros_test_env(),
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=60,
    )


def _one_line_exit_2(p: subprocess.CompletedProcess, *expected: str) -> None:
    err = p.stderr.strip()
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr and len(err.splitlines()) == 1, p.stderr
    for text in expected:
        assert text in err, (text, err)


CASES = ["type", "missing", "malformed", "unknown"]
OUT_OF_RANGE = [
    ("formation_sim.sim_node", ["-p", "hold_timeout_s:=-5.0"], "hold_timeout_s"),
    ("formation_sim.sim_node", ["-p", "t_end_s:=.nan"], "t_end_s"),
    ("formation_sim.sim_node", ["-p", "integrator:=rk45"], "parameter integrator"),
    ("formation_guidance.guidance_node", ["-p", "stale_after_s:=-5.0"], "stale_after_s"),
    # a requested deadline/lease shorter than the publisher offers would never match
    (
        "formation_guidance.guidance_node",
        ["-p", "state_deadline_s:=0.1"],
        "state_deadline_s: 0 (off) or >= 0.5 (what the sim offers)",
    ),
    ("formation_sim.sim_node", ["-p", "cmd_lease_s:=.nan"], "cmd_lease_s: 0 (off) or >="),
    # control_period_s belongs to the continuous methods, not to stm_corrected
    (
        "formation_guidance.guidance_node",
        ["-p", "method:=stm_corrected", "-p", "control_period_s:=10.0"],
        "unknown parameter control_period_s",
    ),
    ("msgs_py.recorder_node", ["-p", "bag:=/proc/no/such/bag"], "cannot be written"),
]
SIDE_BY_SIDE = 4  # processes at a time


def _bad_parameter(exe: str, case: str, tmp: Path) -> tuple[str, list[str], list[str]]:
    """(module, its --ros-args, what its one error line must name) of one case."""
    module, number, needed = EXECUTABLES[exe]
    if case == "type":
        args, expected = ["-p", f"{number}:=ten"], [number, "'ten'"]
    elif case == "missing":
        args, expected = ["--params-file", str(tmp / "absent.yaml")], ["absent.yaml"]
    elif case == "malformed":
        bad = tmp / "bad.yaml"
        bad.write_text("formation_sim:\n  ros__parameters: [\n")
        args, expected = ["--params-file", str(bad)], ["bad.yaml", "not YAML"]
    else:
        args, expected = ["-p", "stepp_s:=10.0"], ["unknown parameter stepp_s"]
    return module, [*needed, *args], expected


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[object, tuple[subprocess.CompletedProcess, list[str]]]:
    """Every case below run once, SIDE_BY_SIDE processes at a time: each is an executable
    started on its own, sharing nothing with the others, so only the wall time changes."""
    jobs = {}
    for exe in sorted(EXECUTABLES):
        for case in CASES:
            tmp = tmp_path_factory.mktemp(f"{exe}-{case}")
            module, args, expected = _bad_parameter(exe, case, tmp)
            jobs[(exe, case)] = (module, args, tmp, expected)
    for k, (module, args, expected) in enumerate(OUT_OF_RANGE):
        jobs[k] = (module, args, tmp_path_factory.mktemp(f"range{k}"), [expected])
    with ThreadPoolExecutor(SIDE_BY_SIDE) as pool:
        futures = {
            key: pool.submit(_run, module, *args, cwd=tmp)
            for key, (module, args, tmp, _) in jobs.items()
        }
        return {key: (f.result(), jobs[key][3]) for key, f in futures.items()}


@pytest.mark.parametrize("exe", sorted(EXECUTABLES))
@pytest.mark.parametrize("case", CASES)
def test_bad_parameters_give_one_line_and_exit_2(exe: str, case: str, runs) -> None:
    proc, expected = runs[(exe, case)]
    _one_line_exit_2(proc, *expected)


@pytest.mark.parametrize("k", range(len(OUT_OF_RANGE)), ids=[a[-1] for _, a, _ in OUT_OF_RANGE])
def test_out_of_range_and_other_mode_values_are_refused(k: int, runs) -> None:
    proc, expected = runs[k]
    _one_line_exit_2(proc, *expected)
