"""The guidance node in mode collocation, in this process, fed by this test's publishers:
it publishes its deputy's planned control as ECI acceleration commands (issue 13)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml
from common import init_test_context, start_test_node, stop_process, wait_for

from formation_guidance.collocation_plan import CollocationGuidanceExecutive, plan_collocation
from formation_guidance.propagator import propagate
from formation_guidance.scenario import load_scenario
from msgs_py import convert, qos, topics

pytestmark = pytest.mark.ros
DEPUTY = "sv2"


def test_collocation_mode_commands_the_planned_control(tmp_path) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from formation_guidance.collocation_node import CollocationGuidanceNode
    from formation_guidance.guidance_node import make_node

    data = copy.deepcopy(load_scenario("lim_bang_case1_triangle").source)
    data["maneuver"]["collocation_nodes"] = 7
    path = tmp_path / "case1.yaml"
    path.write_text(yaml.safe_dump(data))
    sc = load_scenario(path)
    plans, _ = plan_collocation(sc)
    t = 0.3 * sc.t_final_s
    states = propagate(sc.initial_states(), 0.0, t, sc.gravity).final
    want = CollocationGuidanceExecutive(plans, DEPUTY)
    want.on_state("chief", t, states[0])
    want.on_state(DEPUTY, t, states[2])
    expected = want.step(t).accel_eci_mps2
    assert np.linalg.norm(expected) > 0

    context = init_test_context()
    args = ["--ros-args", "-p", f"scenario:={path}", "-p", f"deputy:={DEPUTY}"]
    node = make_node(context=context, cli_args=args)
    test = rclpy.create_node("collocation_node_test", context=context)
    try:
        assert isinstance(node, CollocationGuidanceNode)
        table = {s.name: s for s in topics.topic_table("chief", [DEPUTY])}
        got = []
        s = table[topics.accel_cmd_topic(DEPUTY)]
        test.create_subscription(s.msg_class, s.name, got.append, qos.rclpy_qos(s.qos))
        pubs = {}
        for name in (topics.CLOCK, topics.state_topic("chief"), topics.state_topic(DEPUTY)):
            spec = table[name]
            pubs[name] = test.create_publisher(spec.msg_class, name, qos.rclpy_qos(spec.qos))
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(node)
        ex.add_node(test)

        def send_and_spin() -> bool:
            pubs[topics.CLOCK].publish(convert.clock_from_seconds(t))
            for name, x in (("chief", states[0]), (DEPUTY, states[2])):
                pubs[topics.state_topic(name)].publish(
                    convert.odometry_from_state(t, name, x[:3], x[3:])
                )
            for _ in range(5):
                ex.spin_once(timeout_sec=0.02)
            return bool(got)

        wait_for(send_and_spin, 30.0, message="no accel_cmd from the collocation node")
        cmd = got[-1]
        np.testing.assert_allclose(
            [cmd.vector.x, cmd.vector.y, cmd.vector.z], expected, rtol=1e-9, atol=1e-12
        )
        ex.shutdown()
    finally:
        node.destroy_node()
        test.destroy_node()
        rclpy.try_shutdown(context=context)


@pytest.mark.slow
def test_collocation_over_dds_lands_the_deputies_on_their_planned_states(tmp_path) -> None:
    """formation-sim and one formation-guidance per deputy (mode collocation) as separate
    processes in lockstep: every deputy ends near its planned final state."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from formation_guidance.frames import relative_state

    data = copy.deepcopy(load_scenario("lim_bang_case1_triangle").source)
    data["maneuver"]["collocation_nodes"] = 7
    path = tmp_path / "case1.yaml"
    path.write_text(yaml.safe_dump(data))
    sc = load_scenario(path)
    plans, _ = plan_collocation(sc)
    names = [d.name for d in sc.deputies]
    guidance = [
        start_test_node(
            f"guidance_{n}",
            "formation_guidance.guidance_node",
            {"scenario": str(path), "deputy": n, "lockstep": True},
            log_dir=tmp_path,
        )
        for n in names
    ]
    sim = None
    context = init_test_context()
    node = rclpy.create_node("collocation_listener", context=context)
    last: dict[str, object] = {}
    table = {s.name: s for s in topics.topic_table(sc.chief_name, names)}
    for n in [sc.chief_name, *names]:
        s = table[topics.state_topic(n)]
        node.create_subscription(
            s.msg_class,
            s.name,
            lambda m, n=n: last.__setitem__(n, convert.state_from_odometry(m)),  # the latest
            qos.rclpy_qos(s.qos),
        )
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    try:
        for g, n in zip(guidance, names, strict=True):
            g.wait_ready(
                lambda n=n: (
                    ex.spin_once(timeout_sec=0.05)
                    or node.count_publishers(topics.accel_cmd_topic(n)) >= 1
                ),
                90,
            )
        sim = start_test_node(
            "sim",
            "formation_sim.sim_node",
            {
                "scenario": str(path),
                "step_s": 20.0,
                "lockstep": True,  # waits for every deputy's guidance by default
                "hold_timeout_s": 90.0,
                "min_subscribers": len(names) + 1,  # every guidance and this test
            },
            log_dir=tmp_path,
        )

        def at_end():
            ex.spin_once(timeout_sec=0.05)
            ts = [last[n].t_s for n in (sc.chief_name, *names) if n in last]
            return len(ts) == len(names) + 1 and min(ts) >= sc.t_final_s - 1e-6

        def heard() -> str:
            times = {n: getattr(last.get(n), "t_s", None) for n in (sc.chief_name, *names)}
            sim_log = (tmp_path / "sim.log").read_text()[-2000:]
            return f"last state times heard: {times}\n{sim_log}"

        wait_for(at_end, 180, message=heard)
        wait_for(lambda: sim.poll() is not None, 30, message="sim did not exit")
        assert sim.returncode == 0, (tmp_path / "sim.log").read_text()[-2000:]
    finally:
        for p in (sim, *guidance):
            stop_process(p, timeout=10)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    chief = last[sc.chief_name]
    assert chief.t_s == pytest.approx(sc.t_final_s, abs=1e-6)
    for p in plans:
        s = last[p.deputy]
        rel = relative_state(chief.vector, s.vector, sc.gravity)
        miss = np.linalg.norm(rel[:3] - p.target_lvlh_final[:3])
        start = np.array(p.extra["collocation"]["x_lvlh_nodes"][0][:3])
        travel = np.linalg.norm(p.target_lvlh_final[:3] - start)
        assert miss < 0.05 * travel, (p.deputy, miss, travel)
