"""The guidance node shell in this process, fed by this test's publishers: planning runs in a
worker thread while the executor keeps serving /clock and publishing status; the start
parameter path; replanning refused; a non-finite state cancels the schedule."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import yaml
from common import init_test_context, wait_for
from sample_scenarios import DEPUTY, SCENARIO

from formation_guidance.planning import plan_maneuver
from formation_guidance.scenario import load_scenario
from msgs_py import convert, qos, topics

pytestmark = pytest.mark.ros
LYAPUNOV = "sengupta_lowe_pco1000_pco2000_a0_j2j6"


@pytest.fixture()
def ros(tmp_path):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from formation_guidance.guidance_node import make_node

    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(SCENARIO))
    scenario = load_scenario(path)
    release = threading.Event()
    fail = threading.Event()
    calls = []

    def planner(*args, **kwargs):
        calls.append(kwargs)
        release.wait(timeout=60)  # the test decides when planning ends
        if fail.is_set():
            raise np.linalg.LinAlgError("Singular matrix")
        return plan_maneuver(*args, **kwargs)

    context = init_test_context()
    args = ["--ros-args", "-p", f"scenario:={path}", "-p", "autostart:=false"]
    args += ["-p", "status_wall_period_s:=0.05", "-p", "method:=stm"]
    node = make_node(context=context, cli_args=args, planner=planner)
    test = rclpy.create_node("guidance_node_test", context=context)
    table = {s.name: s for s in topics.topic_table("chief", [DEPUTY])}

    def pub(name):
        s = table[name]
        return test.create_publisher(s.msg_class, name, qos.rclpy_qos(s.qos))

    got = {"status": [], "schedule": []}

    def on_diag(msg):
        got["status"] += [
            s for s in convert.status_from_diagnostics(msg) if s["name"] == node.status_name
        ]

    for name, cb in (
        (topics.DIAGNOSTICS, on_diag),
        (topics.burn_schedule_topic(DEPUTY), got["schedule"].append),
    ):
        s = table[name]
        test.create_subscription(s.msg_class, name, cb, qos.rclpy_qos(s.qos))
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    ex.add_node(test)
    pubs = {
        n: pub(n) for n in (topics.CLOCK, topics.state_topic("chief"), topics.state_topic(DEPUTY))
    }

    def send(t: float, states: np.ndarray) -> None:
        pubs[topics.CLOCK].publish(convert.clock_from_seconds(t))
        for name, x in (("chief", states[0]), (DEPUTY, states[1])):
            pubs[topics.state_topic(name)].publish(
                convert.odometry_from_state(t, name, x[:3], x[3:])
            )

    def until(cond, timeout=30.0, what=""):
        def step():
            ex.spin_once(timeout_sec=0.02)
            return cond()

        return wait_for(step, timeout, message=lambda: f"{what}; statuses: {got['status'][-5:]}")

    wait_for(
        lambda: ex.spin_once(timeout_sec=0.02) or test.count_subscribers(topics.CLOCK) >= 1,
        30,
    )
    ns = type("Ros", (), {})()
    ns.__dict__.update(
        node=node, test=test, ex=ex, got=got, send=send, until=until, release=release,
        fail=fail, calls=calls, scenario=scenario,
    )  # fmt: skip
    try:
        yield ns
    finally:
        release.set()
        ex.shutdown()
        node.destroy_node()
        test.destroy_node()
        rclpy.try_shutdown(context=context)


def _stages(got) -> list[str]:
    return [s["values"].get("stage") for s in got["status"]]


def _until_idle_with_states(ros) -> None:
    # The wall-clock heartbeat says "idle" before any state is in; a start needs both states.
    ros.until(
        lambda: "idle" in _stages(ros.got) and ros.node.core.synchronized_states() is not None,
        what="no idle status with both states",
    )


def _set_start(node, value: bool):
    from rclpy.parameter import Parameter

    return node.set_parameters([Parameter("start", Parameter.Type.BOOL, value)])[0]


def test_executor_keeps_serving_while_planning(ros) -> None:
    x = ros.scenario.initial_states()
    ros.send(0.0, x)
    _until_idle_with_states(ros)
    result = _set_start(ros.node, True)  # the parameter path
    assert result.successful, result.reason
    ros.until(lambda: ros.calls, what="planner not called")
    # Planning is blocked in its worker; the executor still takes /clock and states and
    # keeps publishing statuses stamped with the sim time it hears.
    for t in (1.0, 2.0, 3.0):
        ros.send(t, x)
        ros.until(
            lambda t=t: any(
                s["values"].get("stage") == "planning" and float(s["values"]["t_s"]) == t
                for s in ros.got["status"]
            ),
            what=f"no planning status at t={t}",
        )
    assert not ros.got["schedule"]
    refused = _set_start(ros.node, True)
    assert not refused.successful and refused.reason.startswith("start refused: already planning")
    ros.release.set()
    ros.until(lambda: ros.got["schedule"], what="no schedule after planning")
    _, t0, burns = convert.burns_from_schedule(ros.got["schedule"][0])
    assert t0 == 0.0 and len(burns) == 2  # planned from the states it had at the start
    ros.send(4.0, x)
    ros.until(lambda: "waiting_for_burn" in _stages(ros.got), what="no execution status")
    refused = _set_start(ros.node, True)
    assert not refused.successful and "a plan is executing" in refused.reason
    ros.until(
        lambda: any(
            "start refused: a plan is executing" in s["message"] for s in ros.got["status"]
        ),
        what="refusal not on the status topic",
    )


def test_non_finite_state_cancels_the_schedule(ros) -> None:
    ros.release.set()
    x = ros.scenario.initial_states()
    ros.send(0.0, x)
    _until_idle_with_states(ros)
    assert _set_start(ros.node, True).successful
    ros.until(lambda: ros.got["schedule"], what="no schedule")
    bad = x.copy()
    bad[1, 4] = np.nan
    ros.send(10.0, bad)
    ros.until(lambda: len(ros.got["schedule"]) >= 2, what="no cancel")
    _, _, burns = convert.burns_from_schedule(ros.got["schedule"][-1])
    assert burns == []
    ros.until(
        lambda: any(
            s["message"] == "holding zero thrust: state of deputy1 is not finite"
            for s in ros.got["status"]
        ),
        what="no holding status",
    )


def test_read_only_parameters_are_refused(ros) -> None:
    from rclpy.parameter import Parameter

    r = ros.node.set_parameters([Parameter("plan_lead_s", Parameter.Type.DOUBLE, 5.0)])[0]
    assert not r.successful and r.reason == "plan_lead_s is read at start-up only"
    for name, value in (("status_period_s", 1.0), ("accel_max_mps2", 1.0)):
        r = ros.node.set_parameters([Parameter(name, Parameter.Type.DOUBLE, value)])[0]
        assert not r.successful and r.reason == f"{name} is read at start-up only"
    r = ros.node.set_parameters([Parameter("method", Parameter.Type.STRING, "bogus")])[0]
    assert not r.successful and "parameter method" in r.reason
    r = ros.node.set_parameters([Parameter("method", Parameter.Type.STRING, "stm_corrected")])[0]
    assert r.successful and ros.node.core.method == "stm_corrected"


def test_any_planner_exception_ends_planning_with_a_status(ros) -> None:
    ros.fail.set()
    ros.release.set()
    ros.send(0.0, ros.scenario.initial_states())
    _until_idle_with_states(ros)
    assert _set_start(ros.node, True).successful
    ros.until(
        lambda: any(
            s["values"].get("stage") == "failed"
            and s["message"] == "failed: LinAlgError('Singular matrix')"
            for s in ros.got["status"]
        ),
        what="no failed status",
    )
    assert not ros.got["schedule"]


def test_a_start_before_any_state_or_clock_is_refused_not_raised(ros) -> None:
    r = _set_start(ros.node, True)
    assert not r.successful and "no state of chief received yet" in r.reason
    ros.until(
        lambda: any("start refused" in s["message"] for s in ros.got["status"]),
        what="no refusal status",
    )


def test_parameter_defaults_reproduce_the_scenario_spec() -> None:
    """With a scenario and no other parameter, the node's spec is the scenario's."""
    from formation_guidance.guidance_node import ProblemParameters, spec_from_parameters

    for name, method in (("canx45_ato1000_ato500", "stm"), (LYAPUNOV, "lyapunov")):
        base = load_scenario(name).guidance_spec(None, method)
        defaults = ProblemParameters.defaults(base.deputy, method, base)
        assert spec_from_parameters(defaults, base) == base


def test_parameters_alone_make_the_scenario_spec_but_its_fixed_window() -> None:
    import dataclasses

    from formation_guidance.guidance_node import ProblemParameters, spec_from_parameters

    base = load_scenario("canx45_ato1000_ato500").guidance_spec()
    p = dataclasses.replace(
        ProblemParameters.defaults("deputy1", base.method, None),
        target_type="ato",
        target_separation_m=500.0,
        accel_max_mps2=base.accel_max_mps2,
    )
    spec = spec_from_parameters(p, None)
    assert spec.duration_s is None and spec.periods == 1.0  # the window from the chief state
    assert spec == dataclasses.replace(base, duration_s=None, periods=1.0, name="", initial=None)


def test_deactivate_mid_burn_cancels_and_reactivate_replans_from_fresh_states(ros) -> None:
    """Lifecycle deactivate while burning: an empty schedule (the sim's thrust is zero from
    its next step), the reason on /diagnostics, starts refused; activate again and a start
    plans from the states received since."""
    from rclpy.lifecycle import TransitionCallbackReturn as R

    ros.release.set()
    x = ros.scenario.initial_states()
    ros.send(0.0, x)
    _until_idle_with_states(ros)
    assert _set_start(ros.node, True).successful
    ros.until(lambda: ros.got["schedule"], what="no schedule")
    _, _, burns = convert.burns_from_schedule(ros.got["schedule"][0])
    t_mid = burns[0].t_start_s + 0.5 * burns[0].duration_s
    for t in np.arange(30.0, t_mid, 30.0):  # states keep fresh (stale_after_s 60)
        ros.send(float(t), x)
    ros.send(t_mid, x)
    ros.until(lambda: "burning" in _stages(ros.got), what="no burning status")
    assert ros.node.trigger_deactivate() == R.SUCCESS
    ros.until(lambda: len(ros.got["schedule"]) >= 2, what="no cancel")
    assert convert.burns_from_schedule(ros.got["schedule"][-1])[2] == []
    ros.until(
        lambda: any(s["message"] == "holding zero thrust: deactivated" for s in ros.got["status"]),
        what="no deactivated status",
    )
    refused = _set_start(ros.node, True)
    assert not refused.successful and refused.reason == "the node is not active"
    t_fresh = t_mid + 30.0
    ros.send(t_fresh, x)  # states keep coming while inactive
    ros.until(
        lambda: (ros.node.core.synchronized_states() or (None,))[0] == t_fresh,
        what="no fresh states",
    )
    assert ros.node.trigger_activate() == R.SUCCESS
    assert _set_start(ros.node, True).successful
    ros.until(lambda: len(ros.got["schedule"]) >= 3, what="no new plan")
    _, t0, burns = convert.burns_from_schedule(ros.got["schedule"][-1])
    assert t0 == t_fresh and burns and len(ros.calls) == 2


def test_deactivate_while_planning_discards_the_plan(ros) -> None:
    from rclpy.lifecycle import TransitionCallbackReturn as R

    x = ros.scenario.initial_states()
    ros.send(0.0, x)
    _until_idle_with_states(ros)
    assert _set_start(ros.node, True).successful
    ros.until(lambda: ros.calls, what="planner not called")
    assert ros.node.trigger_deactivate() == R.SUCCESS
    ros.release.set()  # the plan finishes after the hold: it must not be published
    ros.until(lambda: "holding" in _stages(ros.got), what="no holding status")
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        ros.ex.spin_once(timeout_sec=0.05)
    assert not ros.got["schedule"]
    assert ros.node.trigger_cleanup() == R.SUCCESS  # releases everything; configure again
    assert ros.node.trigger_configure() == R.SUCCESS
    assert ros.node.trigger_shutdown() == R.SUCCESS


def test_a_guidance_that_hears_nothing_says_so_with_the_publisher_counts(tmp_path) -> None:
    import rclpy
    from common import TEST_DOMAIN_ID
    from rclpy.executors import SingleThreadedExecutor

    from formation_guidance.guidance_node import make_node

    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(SCENARIO))
    context = init_test_context()
    args = ["--ros-args", "-p", f"scenario:={path}", "-p", "stale_after_wall_s:=0.5"]
    node = make_node(context=context, cli_args=args)
    test = rclpy.create_node("deaf_guidance_test", context=context)
    heard: list[dict] = []
    spec = topics.TopicIndex.of("chief", [DEPUTY]).get(topics.Role.DIAGNOSTICS)
    test.create_subscription(
        spec.msg_class,
        spec.name,
        lambda m: heard.extend(
            s for s in convert.status_from_diagnostics(m) if s["name"].endswith("/input")
        ),
        qos.rclpy_qos(spec.qos),
    )
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    ex.add_node(test)
    try:
        wait_for(lambda: ex.spin_once(timeout_sec=0.05) or heard, 30)
        end = time.monotonic() + 1.5  # said once, not at every watchdog tick
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
    finally:
        ex.shutdown()
        node.destroy_node()
        test.destroy_node()
        rclpy.try_shutdown(context=context)
    assert len(heard) == 1 and heard[0]["level"] == 1, heard  # WARN
    msg = heard[0]["message"]
    assert "nothing heard for" in msg
    for topic in (topics.state_topic("chief"), topics.state_topic(DEPUTY), topics.CLOCK):
        assert f"{topic} 0" in msg, msg
    assert f"ROS domain {TEST_DOMAIN_ID}" in msg
