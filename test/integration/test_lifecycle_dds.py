"""Managed (lifecycle) nodes over DDS: formation-sim and formation-guidance started with
``managed`` true, driven by this test through the standard change_state/get_state services.

The flight (Lyapunov, lockstep, a short window) is: configure both, activate guidance and
sim; mid-flight deactivate the sim (sim time stops), deactivate the guidance (zero thrust
commanded, the reason on /diagnostics), activate the sim (it coasts on: the inactive
guidance still acks each step), later reactivate the guidance (it commands again from fresh
states). The sim's own dv ledger at the end must equal the dv of the commands this test
heard, each held from its stamp to the next: so the zero command held from the next sim
step on, and no thrust was applied while the guidance was inactive.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
import yaml
from common import init_test_context, start_test_node, stop_process, wait_for

from formation_guidance.scenario import load_scenario
from msgs_py import convert, qos, topics

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DURATION_S = 600.0
STEP_S = 10.0
GUIDANCE = "formation_guidance/deputy1"
ACK_ID = "lifecycle_test"


@pytest.fixture()
def scenario_file(tmp_path):
    data = load_scenario("sengupta_lowe_pco1000_pco2000_a0_j2j6").source
    data = {**data, "maneuver": {**data["maneuver"], "duration_s": DURATION_S}}
    data["maneuver"].pop("periods")
    path = tmp_path / "lyap.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_lifecycle_deactivate_holds_and_reactivate_resumes(scenario_file, tmp_path) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from msgs_py.lifecycle_client import LifecycleClient, LifecycleError

    common = {"scenario": str(scenario_file), "managed": True, "lockstep": True}
    guidance = start_test_node(
        "guidance", "formation_guidance.guidance_node", common, log_dir=tmp_path
    )
    sim = start_test_node(
        "sim",
        "formation_sim.sim_node",
        {
            **common,
            "step_s": STEP_S,
            "min_subscribers": 2,
            "hold_until_command": True,
            # This test takes part in the lockstep too, to stop the sim at known times.
            "lockstep_nodes": [GUIDANCE, ACK_ID],
            "lockstep_timeout_s": 120.0,
        },
        log_dir=tmp_path,
    )
    context = init_test_context()
    node = rclpy.create_node("lifecycle_test", context=context)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    table = topics.TopicIndex.of("chief", ["deputy1"])
    clock: list[float] = []
    ack_until = [150.0]  # this test acks sim times up to here: the sim waits after it
    ack_spec = table.get(topics.Role.LOCKSTEP_ACK)
    ack_pub = node.create_publisher(ack_spec.msg_class, ack_spec.name, qos.rclpy_qos(ack_spec.qos))

    def on_clock(msg) -> None:
        t = convert.seconds_from_clock(msg)
        clock.append(t)
        if t <= ack_until[0]:
            ack_pub.publish(convert.ack_from_time(t, ACK_ID))

    cmds: dict[float, np.ndarray] = {}
    statuses: dict[str, list[dict]] = {"formation_sim": [], GUIDANCE: []}

    def on_diag(msg) -> None:
        for s in convert.status_from_diagnostics(msg):
            statuses.get(s["name"], []).append(s)

    def on_cmd(msg) -> None:
        t, _frame, a = convert.vector_from_accel_cmd(msg)
        cmds[t] = a

    keep_all = topics.QosSpec(history="keep_all")  # this test must not miss a command
    for role, cb, spec_qos in (
        (topics.Role.CLOCK, on_clock, None),
        (topics.Role.DIAGNOSTICS, on_diag, keep_all),
        (topics.Role.STATE, lambda m: None, None),  # counted by the sim's min_subscribers
    ):
        spec = table.get(role, "chief" if role == topics.Role.STATE else None)
        node.create_subscription(
            spec.msg_class, spec.name, cb, qos.rclpy_qos(spec_qos or spec.qos)
        )
    spec = table.get(topics.Role.ACCEL_CMD, "deputy1")
    node.create_subscription(spec.msg_class, spec.name, on_cmd, qos.rclpy_qos(keep_all))
    g = LifecycleClient(node, ex, "formation_guidance", alive=guidance.running)
    s = LifecycleClient(node, ex, "formation_sim", alive=sim.running)

    def logs() -> str:
        return "\n".join(p.log_tail() for p in (guidance, sim))

    def spin_until(cond, timeout, what):
        def step():
            ex.spin_once(timeout_sec=0.05)
            return cond()

        return wait_for(step, timeout, message=lambda: f"{what}\n{logs()}")

    def t_now() -> float:
        return clock[-1] if clock else -1.0

    try:
        assert g.get_state(60) == "unconfigured"
        assert s.get_state(60) == "unconfigured"
        time.sleep(0.5)
        assert not clock and not cmds  # unconfigured: nothing published
        with pytest.raises(LifecycleError, match="activate failed"):
            s.change_state("activate")  # not configured yet: refused
        for c in (g, s):
            c.change_state("configure")
            assert c.get_state() == "inactive"
        g.change_state("activate")
        s.change_state("activate")
        assert s.get_state() == "active"
        # The sim waits at 160 s for this test's ack: deactivate it there.
        spin_until(lambda: t_now() >= 160.0, 60, "the sim did not step")
        s.change_state("deactivate")
        spin_until(lambda: any("inactive" in x["message"] for x in statuses["formation_sim"]),
                   10, "no inactive status from the sim")  # fmt: skip
        ack_until[0] = 1e9  # ... and let it go: an inactive sim still does not step
        ack_pub.publish(convert.ack_from_time(160.0, ACK_ID))
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        assert t_now() == 160.0
        ack_until[0] = 300.0

        # Deactivate the guidance: zero thrust from here, the reason on /diagnostics.
        g.change_state("deactivate")
        assert g.get_state() == "inactive"
        spin_until(
            lambda: any("deactivated" in x["message"] for x in statuses[GUIDANCE]),
            10,
            "no deactivated status",
        )
        t_off = max(cmds)
        assert t_off == 160.0 and np.all(cmds[t_off] == 0.0)
        s.change_state("activate")  # the sim coasts on; the inactive guidance acks
        spin_until(lambda: t_now() >= 310.0, 60, "the sim did not coast on")
        assert all(np.all(a == 0.0) for t, a in cmds.items() if t >= t_off)

        # Reactivate the guidance: it commands again, from the states of now.
        t_react = t_now()
        g.change_state("activate")
        ack_until[0] = 1e9
        ack_pub.publish(convert.ack_from_time(t_react, ACK_ID))
        spin_until(lambda: sim.poll() is not None, 60, "sim did not finish")
        assert sim.returncode == 0, logs()
        spin_until(
            lambda: any(x["message"] == "finished" for x in statuses["formation_sim"]),
            10,
            "no finished status",
        )
    except LifecycleError as exc:  # name what the nodes said, not only the service
        raise AssertionError(f"{exc}\n{logs()}") from exc
    finally:
        for p in (sim, guidance):
            stop_process(p, timeout=10)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    resumed = [t for t, a in cmds.items() if t > t_off and np.any(a != 0.0)]
    assert resumed and min(resumed) == t_react + STEP_S, (t_react, sorted(resumed)[:3])
    # The sim's ledger against the commands as heard, each held until the next one.
    stamps = sorted(cmds)
    expected = sum(
        float(np.linalg.norm(cmds[t0])) * (min(t1, DURATION_S) - t0)
        for t0, t1 in zip(stamps, [*stamps[1:], DURATION_S], strict=True)
    )
    final = next(x for x in statuses["formation_sim"] if x["message"] == "finished")
    dv = float(final["values"]["deputy1.dv_used_mps"])
    # /diagnostics prints 9 significant digits (convert._fmt); one step of thrust while
    # inactive would add ~1e-2 relative.
    assert dv == pytest.approx(expected, rel=1e-8), (dv, expected)
    assert expected > 0


def test_lifecycle_deactivate_mid_burn_and_replan(tmp_path) -> None:
    """Two-impulse guidance over DDS: deactivated (change_state) in the middle of its first
    burn, the schedule is cancelled at that sim step (the sim's dv ledger holds the first
    plan's burns up to there, nothing after); reactivated, it plans again from the states of
    that moment, and the ledger adds exactly the new plan's burns."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sample_scenarios import SCENARIO

    from msgs_py.lifecycle_client import LifecycleClient

    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(SCENARIO))
    t_end = SCENARIO["maneuver"]["duration_s"]
    common = {"scenario": str(path), "managed": True, "lockstep": True}
    guidance = start_test_node(
        "guidance", "formation_guidance.guidance_node", common, log_dir=tmp_path
    )
    sim = start_test_node(
        "sim",
        "formation_sim.sim_node",
        {
            **common,
            "step_s": STEP_S,
            "min_subscribers": 2,
            "hold_until_schedule": True,
            "lockstep_nodes": [GUIDANCE, ACK_ID],
            "lockstep_timeout_s": 120.0,
        },
        log_dir=tmp_path,
    )
    context = init_test_context()
    node = rclpy.create_node("lifecycle_burn_test", context=context)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    table = topics.TopicIndex.of("chief", ["deputy1"])
    clock: list[float] = []
    schedules: list[tuple[float, list]] = []
    sim_status: list[dict] = []
    ack_until = [0.0]
    ack_spec = table.get(topics.Role.LOCKSTEP_ACK)
    ack_pub = node.create_publisher(ack_spec.msg_class, ack_spec.name, qos.rclpy_qos(ack_spec.qos))

    def on_clock(msg) -> None:
        t = convert.seconds_from_clock(msg)
        clock.append(t)
        if t <= ack_until[0]:
            ack_pub.publish(convert.ack_from_time(t, ACK_ID))

    def on_schedule(msg) -> None:
        _, t0, burns = convert.burns_from_schedule(msg)
        schedules.append((t0, burns))

    def on_diag(msg) -> None:
        sim_status.extend(s for s in convert.status_from_diagnostics(msg)
                          if s["name"] == "formation_sim")  # fmt: skip

    for spec, cb in (
        (table.get(topics.Role.CLOCK), on_clock),
        (table.get(topics.Role.BURN_SCHEDULE, "deputy1"), on_schedule),
        (table.get(topics.Role.DIAGNOSTICS), on_diag),
        (table.get(topics.Role.STATE, "chief"), lambda m: None),
    ):
        node.create_subscription(spec.msg_class, spec.name, cb, qos.rclpy_qos(spec.qos))
    g = LifecycleClient(node, ex, "formation_guidance", alive=guidance.running)
    s = LifecycleClient(node, ex, "formation_sim", alive=sim.running)

    def spin_until(cond, timeout, what):
        def step():
            ex.spin_once(timeout_sec=0.05)
            return cond()

        logs = lambda: "\n".join(p.log_tail() for p in (guidance, sim))  # noqa: E731
        return wait_for(step, timeout, message=lambda: f"{what}\n{logs()}")

    def go_to(t: float) -> None:
        """Let the sim run to sim time t and wait there for this test's ack."""
        ack_until[0] = t - 0.5 * STEP_S
        if clock:
            ack_pub.publish(convert.ack_from_time(clock[-1], ACK_ID))
        spin_until(lambda: clock and clock[-1] >= t, 60, f"the sim did not reach {t}")

    try:
        for c in (g, s):
            c.change_state("configure", 60)
        g.change_state("activate")
        s.change_state("activate")
        spin_until(lambda: schedules, 60, "no plan")
        first = schedules[0][1]
        b0 = first[0]
        steps_inside = [k * STEP_S for k in range(1, int(t_end / STEP_S))
                        if b0.t_start_s < k * STEP_S < b0.t_end_s]  # fmt: skip
        assert steps_inside, f"first burn {b0} spans no sim step: use a shorter step_s"
        t_stop = steps_inside[len(steps_inside) // 2]
        go_to(t_stop)
        assert clock[-1] == t_stop
        g.change_state("deactivate")  # mid-burn: cancel now
        spin_until(lambda: len(schedules) >= 2, 10, "no cancel")
        assert schedules[1][1] == []
        t_fresh = t_stop + 10 * STEP_S
        go_to(t_fresh)  # the inactive guidance acks each step: the sim coasts on
        g.change_state("activate")  # plans again, on the next states
        ack_until[0] = 1e9
        ack_pub.publish(convert.ack_from_time(clock[-1], ACK_ID))
        spin_until(lambda: sim.poll() is not None, 120, "sim did not finish")
        assert sim.returncode == 0
        spin_until(lambda: any(x["message"] == "finished" for x in sim_status), 10, "no end")
    finally:
        for p in (sim, guidance):
            stop_process(p, timeout=10)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert len(schedules) == 3, schedules
    t0_new, second = schedules[2]
    assert t0_new >= t_fresh and second  # planned from the states of after the reactivation
    expected = sum(p.dv_mps for b in first if (p := b.within(0.0, t_stop)) is not None)
    expected += sum(p.dv_mps for b in second if (p := b.within(t0_new, t_end)) is not None)
    final = next(x for x in sim_status if x["message"] == "finished")
    dv = float(final["values"]["deputy1.dv_used_mps"])
    assert dv == pytest.approx(expected, rel=1e-8), (dv, expected)  # 9 digits on /diagnostics
    full_first = sum(b.dv_mps for b in first)
    assert expected < full_first  # the cancel cut the first burn short
