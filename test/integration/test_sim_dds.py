"""formation-sim over DDS as a separate process: lockstep with N deputies (bit for bit equal
to the offline Simulator), formation-guidance answering in lockstep, the lockstep timeout,
and a propagation failure (ERROR on /diagnostics, non-zero exit, a clean bag)."""

from __future__ import annotations

import copy
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from common import init_test_context, start_test_node, stop_process, wait_for

from formation_guidance.scenario import load_scenario
from formation_sim.simulator import NavigationError, SimSettings, Simulator
from msgs_py import convert, qos, topics
from msgs_py.processes import NodeProcess

pytestmark = pytest.mark.ros

RING = "pco_ring12_coast"
DRIVER_ID = "test_driver"


def _start(module: str, params: dict[str, object], log: Path) -> NodeProcess:
    return start_test_node(log.stem, module, params, log_dir=log.parent)


class Listener:
    """A test-process node that keeps every state, ack and sim status it hears."""

    def __init__(self, names: list[str], auto_ack: bool = False) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.names = names
        self.auto_ack = auto_ack  # ack each time once all its states are in (a lockstep node)
        self.context = init_test_context()
        self.node = rclpy.create_node("sim_dds_test", context=self.context)
        self.states: dict[tuple[str, str], dict[float, np.ndarray]] = {}
        self.covariance: dict[str, float] = {}
        self.statuses: list[dict] = []
        table = {s.name: s for s in topics.topic_table(names[0], names[1:])}
        for name in names:
            for kind, topic in (
                ("nav", topics.state_topic(name)),
                ("truth", topics.state_truth_topic(name)),
            ):
                spec = table[topic]
                self.node.create_subscription(
                    spec.msg_class,
                    topic,
                    lambda m, key=(name, kind): self._on_state(key, m),
                    qos.rclpy_qos(spec.qos),
                )
        diag = table[topics.DIAGNOSTICS]
        self.node.create_subscription(
            diag.msg_class,
            diag.name,
            lambda m: self.statuses.extend(
                s for s in convert.status_from_diagnostics(m) if s["name"] == "formation_sim"
            ),
            qos.rclpy_qos(diag.qos),
        )
        self.pubs = {}
        for spec in table.values():
            if spec.name.endswith("/accel_cmd") or spec.name == topics.LOCKSTEP_ACK:
                self.pubs[spec.name] = self.node.create_publisher(
                    spec.msg_class, spec.name, qos.rclpy_qos(spec.qos)
                )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_state(self, key: tuple[str, str], msg) -> None:
        s = convert.state_from_odometry(msg)
        self.states.setdefault(key, {})[s.t_s] = s.vector
        if key[1] == "nav":
            self.covariance[key[0]] = msg.pose.covariance[0]
        if self.auto_ack and self.has_all(self.names, s.t_s):
            self.pubs[topics.LOCKSTEP_ACK].publish(convert.ack_from_time(s.t_s, DRIVER_ID))

    def spin_until(self, condition, timeout: float, message) -> object:
        def poll():
            self.executor.spin_once(timeout_sec=0.02)
            return condition()

        return wait_for(poll, timeout, interval=0.0, message=message)

    def publish(self, topic: str, msg) -> None:
        """Publish once the sim's subscription matched this publisher (volatile QoS: no late
        joiners). The publisher's own match count, not the graph's subscriber count: the graph
        may list the sim's reader before this writer matched it (a command published then
        reached the sim after the ack that followed it, about one run in ten)."""
        pub = self.pubs[topic]
        self.spin_until(lambda: pub.get_subscription_count() >= 1, 30, f"{topic} unmatched")
        self.pubs[topic].publish(msg)

    def has_all(self, names: list[str], t: float) -> bool:
        return all(t in self.states.get((n, k), {}) for n in names for k in ("nav", "truth"))

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _ring_command(k: int, nav: np.ndarray, chief_name: str) -> tuple[np.ndarray, str]:
    """A closed-loop test command of deputy k from the navigation states: push away from the
    chief (ECI) for even k, along-track in LVLH for odd k; 1.5x the limits of some."""
    if k % 2 == 0:
        d = nav[k, :3] - nav[0, :3]
        return 1.2e-3 * d / np.linalg.norm(d), topics.ECI_FRAME
    return np.array([0.0, 4e-4 * (1 + k % 3), 1e-5 * k]), topics.lvlh_frame(chief_name)


@pytest.mark.slow
def test_ring_lockstep_over_dds_equals_offline_bit_for_bit(tmp_path) -> None:
    sc = load_scenario(RING)
    names = sc.spacecraft_names
    step, t_end = 10.0, 100.0
    listener = Listener(names)
    sim = None
    log = tmp_path / "sim.log"
    try:
        sim = _start(
            "formation_sim.sim_node",
            {
                "scenario": RING,
                "step_s": step,
                "t_end_s": t_end,
                "lockstep": True,
                "lockstep_nodes": [DRIVER_ID],
                "lockstep_timeout_s": 60.0,
            },
            log,
        )
        sent: dict[float, dict[int, tuple[np.ndarray, str]]] = {}
        t = 0.0
        while t <= t_end + 1e-9:
            listener.spin_until(
                lambda t=t: listener.has_all(names, t), 90, lambda: log.read_text()[-3000:]
            )
            nav = np.array([listener.states[(n, "nav")][t] for n in names])
            sent[t] = {}
            for k in range(1, len(names)):
                if (k + int(t / step)) % 6 < 3:
                    continue  # three steps without a fresh command: held, then timed out
                u, frame = _ring_command(k, nav, sc.chief_name)
                sent[t][k] = (u, frame)
                listener.publish(
                    topics.accel_cmd_topic(names[k]), convert.accel_cmd_from_vector(t, u, frame)
                )
            listener.publish(topics.LOCKSTEP_ACK, convert.ack_from_time(t, DRIVER_ID))
            t += step
        listener.spin_until(lambda: sim.poll() is not None, 60, lambda: log.read_text()[-3000:])
        assert sim.returncode == 0, log.read_text()[-3000:]
        listener.spin_until(
            lambda: any(s["message"] == "finished" for s in listener.statuses), 10, "no finish"
        )
    finally:
        stop_process(sim)
        listener.close()

    # The same scenario and command sequence, offline (no ROS): the Simulator core.
    off = Simulator(sc, SimSettings(step_s=step, cmd_timeout_s=2 * step))
    nav_model = NavigationError.from_scenario(sc)
    checked = 0
    while True:
        t = off.t_s
        nav = nav_model.measure(t, off.states)
        for k, name in enumerate(names):
            assert np.array_equal(listener.states[(name, "truth")][t], off.states[k]), (name, t)
            assert np.array_equal(listener.states[(name, "nav")][t], nav[k]), (name, t)
            checked += 2
        if t >= t_end - 1e-9:
            break
        for k, (u, frame) in sent[t].items():
            # The command the driver sent was computed from what DDS delivered; offline, the
            # same function of the offline navigation states must give the same bits.
            u_off, frame_off = _ring_command(k, nav, sc.chief_name)
            assert frame_off == frame and np.array_equal(u_off, u)
            off.set_command(names[k], t, u, "eci" if frame == topics.ECI_FRAME else "lvlh")
        off.step()
    assert checked == 2 * len(names) * (int(t_end / step) + 1)
    # Navigation error: only on the two deputies that have it, with its variance published.
    truth1 = listener.states[("sat01", "truth")][50.0]
    assert 0 < np.linalg.norm(listener.states[("sat01", "nav")][50.0][:3] - truth1[:3]) < 50
    assert listener.covariance["sat01"] == 25.0 and listener.covariance["sat03"] == 0.0
    # Each deputy with a mass model used propellant; the sim reports it on /diagnostics.
    final = listener.statuses[-1]["values"]
    for d in sc.deputies:
        led = off.ledgers[d.name]
        assert float(final[f"{d.name}.dv_used_mps"]) == pytest.approx(led.dv_used_mps, 1e-8)
        if d.thruster.isp_s is not None:
            assert float(final[f"{d.name}.mass_kg"]) == pytest.approx(led.mass_kg, rel=1e-9)
            assert led.mass_kg < d.thruster.mass_kg
    assert any(off.ledgers[d.name].saturated for d in sc.deputies)
    assert any(off.ledgers[d.name].stale for d in sc.deputies)
    assert final["late_commands"] == "0"


@pytest.mark.slow
def test_lyapunov_guidance_answers_in_lockstep_bit_for_bit(tmp_path) -> None:
    from formation_sim.closed_loop import fly_continuous

    data = copy.deepcopy(load_scenario("sengupta_lowe_pco1000_pco2000_a0_j2j6").source)
    t_end = 200.0
    data["maneuver"].pop("periods")
    data["maneuver"]["duration_s"] = t_end
    path = tmp_path / "lyap.yaml"
    path.write_text(yaml.safe_dump(data))
    sc = load_scenario(path)
    step = 10.0  # = control_period_s of the scenario, as fly_continuous steps
    assert sc.maneuver.options["control_period_s"] == step
    names = sc.spacecraft_names
    listener = Listener(names, auto_ack=True)  # so that it misses no state
    procs: dict[str, NodeProcess] = {}
    try:
        procs["guidance"] = _start(
            "formation_guidance.guidance_node",
            {"scenario": str(path), "lockstep": True},
            tmp_path / "guidance.log",
        )
        procs["sim"] = _start(
            "formation_sim.sim_node",
            {
                "scenario": str(path),
                "step_s": step,
                "lockstep": True,
                "lockstep_nodes": ["formation_guidance/deputy1", DRIVER_ID],
                "lockstep_timeout_s": 90.0,  # the guidance may still be starting up
            },
            tmp_path / "sim.log",
        )
        listener.spin_until(
            lambda: procs["sim"].poll() is not None,
            120,
            lambda: (
                (tmp_path / "sim.log").read_text()[-2000:]
                + (tmp_path / "guidance.log").read_text()[-2000:]
            ),
        )
        assert procs["sim"].returncode == 0, (tmp_path / "sim.log").read_text()[-3000:]
        listener.spin_until(lambda: listener.has_all(names, t_end), 10, "last states missing")
        listener.spin_until(
            lambda: any(s["message"] == "finished" for s in listener.statuses), 10, "no finish"
        )
    finally:
        for p in procs.values():
            stop_process(p)
        listener.close()
    sim_log = (tmp_path / "sim.log").read_text()[-3000:]
    assert listener.statuses[-1]["values"]["late_commands"] == "0", sim_log
    run = fly_continuous(sc, t_end_s=t_end)
    assert len(run.t_s) == int(t_end / step) + 1
    for j, t in enumerate(run.t_s):
        for k, name in enumerate(names):
            got = listener.states[(name, "truth")][t]
            assert np.array_equal(got, run.states_eci[j, k]), (name, t, got - run.states_eci[j, k])
    assert run.dv_used_mps > 0  # the guidance did thrust, so equality says something


def test_lockstep_timeout_names_the_node_that_did_not_answer(tmp_path) -> None:
    listener = Listener(["chief", "deputy1"])
    sim = None
    log = tmp_path / "sim.log"
    try:
        sim = _start(
            "formation_sim.sim_node",
            {
                "scenario": "canx45_ato1000_ato500",
                "lockstep": True,
                "lockstep_nodes": [DRIVER_ID, "ghost/deputy1"],
                "lockstep_timeout_s": 3.0,
                "min_subscribers": 1,  # this test: the timeout starts once it listens
            },
            log,
        )
        # Answer t = 0 as the driver; the ghost never does.
        listener.spin_until(lambda: listener.has_all(["chief"], 0.0), 60, log.read_text)
        listener.publish(topics.LOCKSTEP_ACK, convert.ack_from_time(0.0, DRIVER_ID))
        listener.spin_until(lambda: sim.poll() is not None, 60, log.read_text)
        listener.spin_until(
            lambda: any(s["level"] == 2 for s in listener.statuses), 5, "no ERROR status"
        )
    finally:
        stop_process(sim)
        listener.close()
    assert sim.returncode == 5
    err = next(s for s in listener.statuses if s["level"] == 2)
    assert "ghost/deputy1" in err["message"] and DRIVER_ID not in err["message"]
    assert "t=0.000s" in err["message"]
    assert 10.0 not in listener.states[("chief", "truth")]  # it did not step


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_nan_in_propagation_stops_with_error_status_and_a_clean_bag(tmp_path) -> None:
    from msgs_py.bag import read_messages
    from msgs_py.bag_check import check_bag

    data = copy.deepcopy(load_scenario("canx45_ato1000_ato500").source)
    data["deputies"][0]["thruster"] = {"accel_max_mps2": 1e308}
    path = tmp_path / "overflow.yaml"
    path.write_text(yaml.safe_dump(data))
    bag = tmp_path / "bag"
    listener = Listener(["chief", "deputy1"])
    procs: dict[str, NodeProcess] = {}
    try:
        procs["recorder"] = _start(
            "msgs_py.recorder_node", {"bag": str(bag)}, tmp_path / "recorder.log"
        )
        procs["sim"] = _start(
            "formation_sim.sim_node",
            {
                "scenario": str(path),
                "lockstep": True,
                "lockstep_nodes": [DRIVER_ID],
                "min_subscribers": 2,  # the recorder and this test
            },
            tmp_path / "sim.log",
        )
        listener.spin_until(
            lambda: listener.has_all(["chief", "deputy1"], 0.0), 60, "no first states"
        )
        # A finite command the thruster accepts, whose integration overflows.
        listener.publish(
            topics.accel_cmd_topic("deputy1"),
            convert.accel_cmd_from_vector(0.0, np.array([1e308, 0.0, 0.0])),
        )
        listener.publish(topics.LOCKSTEP_ACK, convert.ack_from_time(0.0, DRIVER_ID))
        listener.spin_until(
            lambda: procs["sim"].poll() is not None,
            60,
            lambda: (tmp_path / "sim.log").read_text(),
        )
        listener.spin_until(
            lambda: any(s["level"] == 2 for s in listener.statuses), 5, "no ERROR status"
        )
    finally:
        stop_process(procs.get("sim"))
        stop_process(procs.get("recorder"))
        listener.close()
    assert procs["sim"].returncode == 4, (tmp_path / "sim.log").read_text()
    err = next(s for s in listener.statuses if s["level"] == 2)
    assert err["message"].startswith("propagation failed")
    assert procs["recorder"].returncode == 0, (tmp_path / "recorder.log").read_text()
    report = check_bag(bag)
    assert report.ok, report
    states, errors = [], []
    for topic, _type, _t, _tp, msg in read_messages(bag):
        if topic.endswith(("/state", "/state_truth")):
            st = convert.state_from_odometry(msg)
            states.append((st.t_s, st.vector))
        elif topic == topics.DIAGNOSTICS:
            errors += [s for s in convert.status_from_diagnostics(msg) if s["level"] == 2]
    assert states and all(t == 0.0 and np.all(np.isfinite(x)) for t, x in states)
    assert [e["message"] for e in errors] == [err["message"]]


@pytest.mark.slow
def test_real_time_factor_paces_the_sim(tmp_path) -> None:
    """At 100x, 300 s of sim time cannot pass in less than 3 s of wall time (a lower bound
    only: how much longer it takes depends on the machine)."""
    from rosgraph_msgs.msg import Clock

    listener = Listener(["chief", "deputy1"])
    arrivals: list[tuple[float, float]] = []
    clk = next(s for s in topics.topic_table("chief", []) if s.name == topics.CLOCK)
    listener.node.create_subscription(
        Clock,
        topics.CLOCK,
        lambda m: arrivals.append((convert.seconds_from_clock(m), time.monotonic())),
        qos.rclpy_qos(clk.qos),
    )
    sim = None
    log = tmp_path / "sim.log"
    try:
        sim = _start(
            "formation_sim.sim_node",
            {
                "scenario": "canx45_ato1000_ato500",
                "real_time_factor": 100.0,
                "t_end_s": 300.0,
                "min_subscribers": 1,
            },
            log,
        )
        listener.spin_until(lambda: sim.poll() is not None, 60, log.read_text)
        listener.spin_until(lambda: arrivals and arrivals[-1][0] == 300.0, 5, "no last clock")
    finally:
        stop_process(sim)
        listener.close()
    assert sim.returncode == 0, log.read_text()
    running = [(t, w) for t, w in arrivals if t > 0]
    assert [t for t, _ in running] == [10.0 * k for k in range(1, 31)]
    (t0, w0), (t1, w1) = running[0], running[-1]
    assert w1 - w0 >= 0.95 * (t1 - t0) / 100.0
