"""Sim, guidance and recorder as separate processes over DDS (through ``formation demo``),
then the bag read back with independent decoders: topics, types, counts, monotonic stamps."""

from __future__ import annotations

import copy
import itertools
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from common import ros_test_env, run_demo
from rosbags.highlevel import AnyReader
from sample_scenarios import SCENARIO

from msgs_py.bag import read_messages
from msgs_py.topics import topic_table

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
STEP_S = 10.0  # formation_guidance.demo.SIM_STEP_S
SHORT_SCENARIO = SCENARIO
DURATION_S = SHORT_SCENARIO["maneuver"]["duration_s"]


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> tuple[subprocess.CompletedProcess, Path]:
    tmp = tmp_path_factory.mktemp("flight")
    scenario = tmp / "short.yaml"
    scenario.write_text(yaml.safe_dump(SHORT_SCENARIO))
    bag = tmp / "bag"
    proc = run_demo(scenario, bag, tmp)
    return proc, bag


def test_demo_flight_meets_constraints(flown) -> None:
    proc, _ = flown
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "constraints       met" in proc.stdout
    assert "result            OK" in proc.stdout


def test_bag_has_every_topic_with_its_type(flown) -> None:
    _, bag = flown
    expected = {s.name: s.type_name for s in topic_table("chief", ["deputy1"])}
    with AnyReader([bag]) as reader:
        seen = {c.topic: c.msgtype for c in reader.connections}
    assert seen.keys() >= expected.keys() - {"/deputy1/accel_cmd", "/lockstep/ack"}
    for topic, type_name in seen.items():
        assert expected[topic] == type_name


def test_bag_counts_and_monotonic_stamps(flown) -> None:
    _, bag = flown
    n_steps = int(DURATION_S / STEP_S)
    stamps: dict[str, list[float]] = {}
    log_times: list[int] = []
    with AnyReader([bag]) as reader:
        for conn, t_log, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            log_times.append(t_log)
            if conn.topic == "/clock":
                stamps.setdefault(conn.topic, []).append(msg.clock.sec + msg.clock.nanosec * 1e-9)
            elif conn.topic.endswith(("state", "state_truth")):
                h = msg.header.stamp
                stamps.setdefault(conn.topic, []).append(h.sec + h.nanosec * 1e-9)
    assert log_times == sorted(log_times)
    for topic in (
        "/clock",
        "/chief/state",
        "/deputy1/state",
        "/chief/state_truth",
        "/deputy1/state_truth",
        "/deputy1/relative_state",
    ):
        ts = stamps[topic]
        # The sim publishes t = 0 while it holds for the plan, then once per step.
        running = [t for t in ts if t > 0]
        assert len(running) == n_steps, topic
        assert all(b > a for a, b in itertools.pairwise(running)), topic
        assert running[-1] == pytest.approx(DURATION_S)


def test_bag_schedule_decodes_with_mcap_ros2(flown) -> None:
    _, bag = flown
    schedules = [m for m in read_messages(bag, topics=["/deputy1/burn_schedule"])]
    assert len(schedules) == 1
    msg = schedules[0].message
    assert msg.joint_names == ["deputy1"]
    assert len(msg.points) == 4  # two burns, each a start and an end point


@pytest.mark.slow
def test_demo_in_lockstep_meets_constraints_and_acks_every_step(tmp_path) -> None:
    scenario = tmp_path / "short.yaml"
    scenario.write_text(yaml.safe_dump(SHORT_SCENARIO))
    bag = tmp_path / "bag"
    proc = run_demo(scenario, bag, tmp_path, "--lockstep", "--no-plots")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "result            OK" in proc.stdout
    sim_log = (tmp_path / "bag_logs" / "sim.log").read_text()
    # The sim ran in lockstep with the guidance to the end: each step waited for its ack.
    assert "lockstep with formation_guidance/deputy1" in sim_log
    assert f"finished at t={DURATION_S:.1f}s" in sim_log
    assert "arrived late" not in sim_log
    # The recorder keeps the acks it heard (how early it matched the guidance's ack
    # publisher depends on discovery): each on the step grid, from the guidance.
    acks = [m.message for m in read_messages(bag, topics=["/lockstep/ack"])]
    grid = {STEP_S * k for k in range(int(DURATION_S / STEP_S) + 1)}
    for a in acks:
        assert round(a.stamp.sec + a.stamp.nanosec * 1e-9, 6) in grid
        assert a.frame_id == "formation_guidance/deputy1"


def _short(method: str) -> dict:
    data = copy.deepcopy(SHORT_SCENARIO)
    data["maneuver"]["method"] = method
    return data


def test_demo_refuses_a_method_the_node_cannot_fly_before_starting_anything(tmp_path) -> None:
    scenario = tmp_path / "baseline.yaml"
    scenario.write_text(yaml.safe_dump(_short("baseline")))
    bag = tmp_path / "bag"
    proc = run_demo(scenario, bag, tmp_path, timeout=60.0)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: maneuver.method: the guidance node")
    assert "baseline" in lines[0] and proc.stdout == ""
    assert not bag.exists() and not (tmp_path / "bag_logs").exists()  # nothing started


# The demo with its pre-flight check off, so a guidance node meets what it refuses.
_NO_PREFLIGHT = (
    "import sys; from formation_guidance import cli, demo; "
    "demo.preflight = lambda sc: [d.name for d in sc.deputies if d.target is not None]; "
    "sys.exit(cli.main(sys.argv[1:]))"
)


def test_demo_prints_the_failing_nodes_own_error_line_and_stops_the_rest(tmp_path) -> None:
    scenario = tmp_path / "baseline.yaml"
    scenario.write_text(yaml.safe_dump(_short("baseline")))
    bag = tmp_path / "bag"
    proc = subprocess.run(
        [sys.executable, "-c", _NO_PREFLIGHT, "demo", "--scenario", str(scenario),
         "--bag", str(bag), "--no-plots"],
        env=ros_test_env(), cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 1, proc.stdout + proc.stderr
    # The guidance node's own line (it refuses the method), not the symptoms downstream.
    assert "error: guidance_deputy1 exited with 2: error: parameter method:" in proc.stderr
    assert "did not finish in time" not in proc.stderr
    assert "could not read the bag" not in proc.stderr
    assert "result            FAILED (guidance_deputy1 exited)" in proc.stdout
    # The rest were stopped cleanly (SIGINT, exit 0), each log ends without a traceback.
    for log in (tmp_path / "bag_logs").glob("*.log"):
        assert "Traceback" not in log.read_text(), log.name
