"""Replay tests over the golden bags of bags/ (what each checks: bags/README.md).

1. Offline guidance: the recorded first synchronized chief/deputy states go through the same
   core the guidance node runs (GuidanceExecutive.start_planning -> compute_plan); the burns
   must match the recorded /deputy1/burn_schedule.
2. Offline sim: the recorded schedule, flown by the sim core (Simulator, the recorded step),
   must reproduce every recorded chief and deputy state.
3. Live (slow): formation-player replays /clock and the two states into a running
   formation-guidance node; the schedule it publishes, recorded by formation-recorder, must
   match the golden one (``formation bag diff`` with the tolerances below).

For the Lyapunov golden (continuous control, one command per sim step):

4. Offline guidance: the recorded states of each command's time go through the core the node
   runs (ContinuousGuidanceExecutive.step); the commands, written to a bag, must equal the
   recorded /deputy1/accel_cmd by ``formation bag diff`` within the tolerances below, and V
   must equal the recorded V of /diagnostics. A changed command is reported as the first
   divergence, at its index.
5. Offline sim: the recorded commands, held over each step by the sim core, must reproduce
   every recorded state (every command reached the sim within its step).
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from common import init_test_context, start_test_node, wait_for

from formation_guidance.impulsive_executive import GuidanceExecutive
from formation_guidance.propagator import Burn
from formation_guidance.scenario import Scenario, load_scenario
from formation_sim.simulator import SimSettings, Simulator
from msgs_py.bag import read_messages
from msgs_py.bag_check import check_bag
from msgs_py.bag_tools import diff_bags, filter_bag
from msgs_py.processes import NodeProcess
from msgs_py.topics import (
    CLOCK,
    DIAGNOSTICS,
    accel_cmd_topic,
    burn_schedule_topic,
    state_topic,
    topic_table,
)

REPO = Path(__file__).resolve().parents[2]
BAGS = REPO / "bags"
GOLDENS = ["canx45_stm_corrected", "canx45_stm"]
LYAPUNOV = "sengupta_lyapunov"
DEPUTY = "deputy1"

# Tolerances (bags/README.md). The planner and the sim are deterministic, so on one machine
# the differences are ~0; these bounds allow other BLAS/libm builds, not behaviour changes.
BURN_TIME_TOL_S = 1e-3  # burn start and duration
BURN_ACCEL_RTOL = 1e-6  # per ECI component, relative to the burn's |a|
STATE_POS_TOL_M = 1e-3
STATE_VEL_TOL_MPS = 1e-6
SCHEDULE_DIFF_RTOL = 1e-6  # formation bag diff on the live replay's schedule
SCHEDULE_DIFF_ATOL = 1e-12
# The player sees the guidance node's subscriptions before their readers have matched the
# player's writers; messages in between would be lost (volatile). Not a speed assumption:
# matching is local and quick, this is a margin for a loaded machine.
MATCH_DELAY_S = 2.0
FIRST_STATES = 40  # states per topic the live replay plays: well inside a reader's queue
# Lyapunov replay: same core, same inputs, so ~0 on one machine (bags/README.md).
CMD_RTOL = 1e-9  # per ECI component, relative (formation bag diff)
CMD_ATOL_MPS2 = 1e-15
V_RTOL = 1e-8  # /diagnostics prints V with 9 significant digits


def _scenario(name: str) -> Scenario:
    return load_scenario(BAGS / f"{name}.scenario.yaml")


def _recorded(name: str) -> tuple[dict[str, list[tuple[float, np.ndarray]]], list[Burn]]:
    """(states per spacecraft as (t, x) in bag order, the last recorded burn schedule)."""
    from msgs_py.convert import burns_from_schedule, state_from_odometry

    states: dict[str, list[tuple[float, np.ndarray]]] = {}
    burns: list[Burn] = []
    for msg in read_messages(BAGS / name):
        if msg.topic.endswith("/state"):
            s = state_from_odometry(msg.message)
            states.setdefault(s.name, []).append((s.t_s, s.vector))
        elif msg.topic == burn_schedule_topic(DEPUTY):
            burns = burns_from_schedule(msg.message)[2]
    return states, burns


def _assert_burns_match(planned: list[Burn], recorded: list[Burn]) -> None:
    assert len(planned) == len(recorded) > 0
    for p, r in zip(planned, recorded, strict=True):
        (t0, dur, acc), (r0, rdur, racc) = (
            (b.t_start_s, b.duration_s, np.asarray(b.accel_eci_mps2)) for b in (p, r)
        )
        assert abs(t0 - r0) <= BURN_TIME_TOL_S, (t0, r0)
        assert abs(dur - rdur) <= BURN_TIME_TOL_S, (dur, rdur)
        np.testing.assert_allclose(acc, racc, rtol=0, atol=BURN_ACCEL_RTOL * np.linalg.norm(racc))


@pytest.mark.parametrize("name", [*GOLDENS, LYAPUNOV])
def test_golden_bag_is_valid(name: str) -> None:
    report = check_bag(BAGS / name)
    assert report.ok, report.problems
    assert (BAGS / name / "metadata.yaml").is_file()


@pytest.mark.parametrize("name", GOLDENS)
def test_offline_guidance_reproduces_recorded_plan(name: str) -> None:
    scenario = _scenario(name)
    states, recorded_burns = _recorded(name)
    core = GuidanceExecutive(scenario.guidance_spec(DEPUTY))
    # What the node did: feed states in bag order until planning can start.
    start = None
    for (tc, xc), (td, xd) in zip(states[scenario.chief_name], states[DEPUTY], strict=False):
        core.on_state(scenario.chief_name, tc, xc)
        core.on_state(DEPUTY, td, xd)
        if (start := core.start_planning()) is not None:
            break
    assert start is not None, "no synchronized states in the bag"
    t0, states0 = start
    plan = core.compute_plan(t0, states0)
    _assert_burns_match(plan.burns, recorded_burns)


@pytest.mark.parametrize("name", GOLDENS)
def test_offline_sim_reproduces_recorded_states(name: str) -> None:
    scenario = _scenario(name)
    states, burns = _recorded(name)
    chief = [(t, x) for t, x in states[scenario.chief_name] if t > 0]
    deputy = [(t, x) for t, x in states[DEPUTY] if t > 0]
    step = chief[0][0]  # the sim publishes once per step after the t = 0 hold
    sim = Simulator(scenario, SimSettings(step_s=step, cmd_timeout_s=2 * step))
    # The recorded initial states are the scenario's (what the sim started from).
    np.testing.assert_allclose(states[DEPUTY][0][1], sim.states[1], rtol=0, atol=1e-9)
    sim.set_schedule(DEPUTY, burns)
    worst_r = worst_v = 0.0
    for (tc, xc), (td, xd) in zip(chief, deputy, strict=True):
        assert tc == td
        sim.step(min(step, tc - sim.t_s))
        assert sim.t_s == pytest.approx(tc, abs=1e-9)
        for x_rec, x_sim in ((xc, sim.states[0]), (xd, sim.states[1])):
            worst_r = max(worst_r, float(np.max(np.abs(x_rec[:3] - x_sim[:3]))))
            worst_v = max(worst_v, float(np.max(np.abs(x_rec[3:] - x_sim[3:]))))
    assert worst_r <= STATE_POS_TOL_M and worst_v <= STATE_VEL_TOL_MPS, (worst_r, worst_v)
    assert sim.t_s == pytest.approx(scenario.t_final_s, abs=1e-6)


def test_diff_of_the_two_goldens_finds_the_schedule() -> None:
    """The stm and stm_corrected flights start alike and diverge at the plan."""
    diff = diff_bags(BAGS / GOLDENS[0], BAGS / GOLDENS[1], topics=[burn_schedule_topic(DEPUTY)])
    assert diff.first is not None and diff.first.topic == burn_schedule_topic(DEPUTY)
    assert diff.first.index == 0 and diff.first.field.startswith("points[")


@pytest.mark.slow
@pytest.mark.ros
@pytest.mark.parametrize("name", GOLDENS[:1])
def test_live_guidance_node_replans_from_played_states(name: str, tmp_path: Path) -> None:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from msgs_py.qos import rclpy_qos
    from msgs_py.topics import LATCHED_QOS, STREAM_QOS

    scenario_file = BAGS / f"{name}.scenario.yaml"
    procs: list[NodeProcess] = []

    def start(module: str, params: dict[str, object]) -> NodeProcess:
        proc = start_test_node(module.rsplit(".", 1)[-1], module, params, log_dir=tmp_path)
        procs.append(proc)
        return proc

    def output() -> str:
        return "\n".join(f"--- {p.name}\n{p.log_tail()}" for p in procs)

    replayed = tmp_path / "replayed"
    schedule = burn_schedule_topic(DEPUTY)
    context = init_test_context()
    node = rclpy.create_node("replay_test_listener", context=context)
    got: list[object] = []
    node.create_subscription(MultiDOFJointTrajectory, schedule, got.append, rclpy_qos(LATCHED_QOS))
    # The node's wall-clock heartbeat says its executor spins: states played after that are
    # taken as they come, not piled up (and dropped) behind a node still starting up.
    heard: list[object] = []
    node.create_subscription(
        DiagnosticArray,
        DIAGNOSTICS,
        lambda m: heard.extend(s for s in m.status if s.name == f"formation_guidance/{DEPUTY}"),
        rclpy_qos(STREAM_QOS),
    )
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        recorder = start(
            "msgs_py.recorder_node",
            {"bag": replayed, "scenario": scenario_file, "topics": [schedule]},
        )
        # The player runs on while the guidance plans (no sim holds for the schedule), so
        # the plan is late by construction: publish it anyway, as recorded.
        start(
            "formation_guidance.guidance_node",
            {"scenario": scenario_file, "deputy": DEPUTY, "execute_late_plans": True},
        )
        wait_for(lambda: executor.spin_once(timeout_sec=0.05) or heard, 90.0, message=output)
        # Only the first states (the plan comes from them): played as fast as possible, a
        # whole flight's 200 states per topic can overflow the reader queue (keep_last 100) of
        # a node on a loaded machine before it has taken the first, and it plans later.
        first = tmp_path / "first_states"
        played = [CLOCK, state_topic("chief"), state_topic(DEPUTY)]
        filter_bag(BAGS / name, first, played, max_per_topic=FIRST_STATES)
        player = start(
            "msgs_py.player_node",
            {
                "bag": first,
                "rate": 0.0,
                "wait_for_subscribers": 1,
                "wait_timeout_s": 60.0,
                "start_delay_s": MATCH_DELAY_S,
            },
        )
        wait_for(
            lambda: executor.spin_once(timeout_sec=0.05) or got,
            90.0,
            message=output,
        )
        assert player.wait(60) == 0, output()
        assert recorder.stop(20) and recorder.returncode == 0, output()
    finally:
        for p in procs:
            p.stop(10)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    diff = diff_bags(
        BAGS / name,
        replayed,
        topics=[schedule],
        atol=SCHEDULE_DIFF_ATOL,
        rtol=SCHEDULE_DIFF_RTOL,
    )
    assert diff.equal, diff.first.describe() if diff.first else output()
    assert diff.compared == 1


def _recorded_continuous(name: str) -> tuple[dict, list, dict]:
    """(states by (spacecraft, t), commands [(t, accel ECI)], guidance status by t)."""
    from msgs_py.convert import (
        seconds_from_time,
        state_from_odometry,
        status_from_diagnostics,
        vector_from_accel_cmd,
    )

    states: dict[tuple[str, float], np.ndarray] = {}
    cmds: list[tuple[float, np.ndarray]] = []
    status: dict[float, dict] = {}
    for msg in read_messages(BAGS / name):
        m = msg.message
        if msg.topic.endswith("/state"):
            s = state_from_odometry(m)
            states[(s.name, s.t_s)] = s.vector
        elif msg.topic == accel_cmd_topic(DEPUTY):
            t, frame, a = vector_from_accel_cmd(m)
            assert frame == "eci"
            cmds.append((t, a))
        elif msg.topic == DIAGNOSTICS:
            for st in status_from_diagnostics(m):
                if st["name"] == f"formation_guidance/{DEPUTY}":
                    status[seconds_from_time(m.header.stamp)] = st
    return states, cmds, status


def _replay_continuous(name: str) -> tuple[list[tuple[float, np.ndarray]], list[tuple]]:
    """Commands and (V, recorded V) the core gives from the recorded states."""
    from formation_guidance.continuous_guidance import (
        ContinuousConfig,
        ContinuousGuidanceExecutive,
    )

    scenario = _scenario(name)
    states, cmds, status = _recorded_continuous(name)
    spec = scenario.guidance_spec(DEPUTY)
    core = ContinuousGuidanceExecutive(spec, ContinuousConfig.from_spec(spec))
    out, vs = [], []
    for t, _ in cmds:
        core.on_state(scenario.chief_name, t, states[(scenario.chief_name, t)])
        core.on_state(DEPUTY, t, states[(DEPUTY, t)])
        step = core.step(t)
        assert not step.holding, step.message
        assert status[t]["message"] == step.message
        out.append((t, step.accel_eci_mps2))
        vs.append((step.values["V"], float(status[t]["values"]["V"])))
    return out, vs


def _write_cmds(path: Path, cmds: list[tuple[float, np.ndarray]]) -> None:
    from rclpy.serialization import serialize_message

    from msgs_py.bag import BagWriter
    from msgs_py.convert import accel_cmd_from_vector

    spec = {s.name: s for s in topic_table("chief", [DEPUTY])}[accel_cmd_topic(DEPUTY)]
    with BagWriter(path) as writer:
        writer.add_topic(spec)
        for k, (t, a) in enumerate(cmds):
            writer.write(spec.name, serialize_message(accel_cmd_from_vector(t, a)), k + 1)


def test_offline_continuous_guidance_reproduces_recorded_commands(tmp_path: Path) -> None:
    replayed, vs = _replay_continuous(LYAPUNOV)
    assert len(replayed) > 150  # one command per 30 s step over one orbit
    V = np.array(vs)
    np.testing.assert_allclose(V[:, 0], V[:, 1], rtol=V_RTOL, atol=0)
    assert np.all(np.diff(V[:, 0]) < 0)  # and V decreased at every step of the flight
    bag = tmp_path / "replayed"
    _write_cmds(bag, replayed)
    topic = accel_cmd_topic(DEPUTY)
    diff = diff_bags(BAGS / LYAPUNOV, bag, topics=[topic], atol=CMD_ATOL_MPS2, rtol=CMD_RTOL)
    assert diff.equal, diff.first.describe()
    assert diff.compared == len(replayed)
    # A guidance change that alters one command is reported there, as the first divergence.
    k = len(replayed) // 2
    t, a = replayed[k]
    changed = [*replayed[:k], (t, a * (1 + 1e-06)), *replayed[k + 1 :]]
    _write_cmds(tmp_path / "changed", changed)
    diff = diff_bags(
        BAGS / LYAPUNOV, tmp_path / "changed", topics=[topic], atol=CMD_ATOL_MPS2, rtol=CMD_RTOL
    )
    assert diff.first is not None and diff.first.index == k
    assert diff.first.field.startswith("vector.")


def test_offline_sim_flies_recorded_commands_to_recorded_states() -> None:
    scenario = _scenario(LYAPUNOV)
    states, cmds, _ = _recorded_continuous(LYAPUNOV)
    step = cmds[1][0] - cmds[0][0]
    sim = Simulator(scenario, SimSettings(step_s=step, cmd_timeout_s=2 * step))
    np.testing.assert_allclose(states[(DEPUTY, 0.0)], sim.states[1], rtol=0, atol=1e-9)
    worst_r = worst_v = 0.0
    times = sorted({t for (_, t) in states})
    by_t = dict(cmds)
    for t0, t1 in itertools.pairwise(times):
        assert sim.t_s == pytest.approx(t0, abs=1e-9)
        if t0 in by_t:
            sim.set_command(DEPUTY, t0, by_t[t0], "eci")
        sim.step(t1 - t0)
        for k, sc in enumerate((scenario.chief_name, DEPUTY)):
            x_rec = states[(sc, t1)]
            worst_r = max(worst_r, float(np.max(np.abs(x_rec[:3] - sim.states[k, :3]))))
            worst_v = max(worst_v, float(np.max(np.abs(x_rec[3:] - sim.states[k, 3:]))))
    assert worst_r <= STATE_POS_TOL_M and worst_v <= STATE_VEL_TOL_MPS, (worst_r, worst_v)
    assert sim.t_s == pytest.approx(scenario.t_final_s, abs=1e-6)
