"""The guidance's first output reaches the sim whatever order its readers match in, and a
lockstep sim stepping further than the guidance's stale_after_s still flies (issue 16).

The first two tests play the sim in this process (a node named ``formation_sim`` holding at
t = 0 and offering its states again, as formation-sim does) beside a recorder-like reader of
/deputy1/accel_cmd and /lockstep/ack that matches first; the sim's command reader is made
only later, so a command sent to the first reader alone is lost to the sim.
"""

from __future__ import annotations

import time

import pytest
import yaml
from common import init_test_context, start_test_node, stop_process, wait_for

from formation_guidance.scenario import load_scenario
from formation_sim.simulator import SimSettings, Simulator
from msgs_py import convert, qos, topics
from msgs_py.node_common import take_pending

pytestmark = pytest.mark.ros

DEPUTY = "deputy1"
GUIDANCE_ID = f"formation_guidance/{DEPUTY}"
REOFFER_S = 0.2  # wall s between the held states offered again


@pytest.fixture()
def scenario_file(tmp_path):
    data = load_scenario("sengupta_lowe_pco1000_pco2000_a0_j2j6").source
    data = {**data, "maneuver": {**data["maneuver"], "duration_s": 600.0}}
    data["maneuver"].pop("periods")
    path = tmp_path / "lyap.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


class HeldSim:
    """A sim holding at t = 0 in this process: states (and /clock) offered again every
    REOFFER_S, a recorder-like node reading commands and acks from the start, and the sim's
    own command reader created only on ``open_command_reader``."""

    def __init__(self, scenario_file) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        sc = load_scenario(str(scenario_file))
        self.sim = Simulator(sc, SimSettings(step_s=10.0))
        self.context = init_test_context()
        self.node = rclpy.create_node("formation_sim", context=self.context)
        self.recorder = rclpy.create_node("first_output_recorder", context=self.context)
        self.table = topics.TopicIndex.of(sc.chief_name, [DEPUTY])
        Role = topics.Role
        self.names = list(self.sim.names)
        self.state_pubs = []
        for name in self.names:
            spec = self.table.get(Role.STATE, name)
            self.state_pubs.append(
                self.node.create_publisher(spec.msg_class, spec.name, qos.rclpy_qos(spec.qos))
            )
        clock = self.table.get(Role.CLOCK)
        self.clock_pub = self.node.create_publisher(
            clock.msg_class, clock.name, qos.rclpy_qos(clock.qos)
        )
        self.cmd_spec = self.table.get(Role.ACCEL_CMD, DEPUTY)
        ack = self.table.get(Role.LOCKSTEP_ACK)
        self.events: list[tuple[str, float]] = []  # what the sim took, in order
        self.recorded: list[tuple[str, float]] = []  # what the recorder took
        self.sim_cmd_reader = None
        self.node.create_subscription(
            ack.msg_class, ack.name, self._on_ack, qos.rclpy_qos(ack.qos)
        )
        self.rec_subs = [
            self.recorder.create_subscription(
                spec.msg_class,
                spec.name,
                lambda m, k=kind: self.recorded.append((k, _stamp(m))),
                qos.rclpy_qos(spec.qos),
            )
            for kind, spec in (("cmd", self.cmd_spec), ("ack", ack))
        ]
        self.ex = SingleThreadedExecutor(context=self.context)
        self.ex.add_node(self.node)
        self.ex.add_node(self.recorder)
        self._last_offer = 0.0

    def _on_ack(self, msg) -> None:
        # As formation-sim does: on an ack, take the commands already received, then step.
        if self.sim_cmd_reader is not None:
            take_pending([self.sim_cmd_reader])
        self.events.append(("ack", convert.time_from_ack(msg)[0]))

    def open_command_reader(self) -> None:
        self.sim_cmd_reader = self.node.create_subscription(
            self.cmd_spec.msg_class,
            self.cmd_spec.name,
            lambda m: self.events.append(("cmd", convert.vector_from_accel_cmd(m)[0])),
            qos.rclpy_qos(self.cmd_spec.qos),
        )

    def offer(self) -> None:
        """The held step's states and /clock, at most every REOFFER_S."""
        if time.monotonic() - self._last_offer < REOFFER_S:
            return
        self._last_offer = time.monotonic()
        x = self.sim.states
        for k, (name, pub) in enumerate(zip(self.names, self.state_pubs, strict=True)):
            pub.publish(convert.odometry_from_state(0.0, name, x[k][:3], x[k][3:]))
        self.clock_pub.publish(convert.clock_from_seconds(0.0))

    def spin_until(self, condition, timeout: float, what: str, guidance) -> object:
        def step():
            self.ex.spin_once(timeout_sec=0.02)
            self.offer()
            return condition()

        return wait_for(step, timeout, message=lambda: f"{what}\n{guidance.log_tail()}")

    def guidance_connected(self) -> bool:
        """The guidance's command and ack writers reach the recorder, its state readers
        reach the sim's state writers."""
        return all(s.get_publisher_count() >= 1 for s in self.rec_subs) and all(
            p.get_subscription_count() >= 1 for p in self.state_pubs
        )

    def close(self) -> None:
        import rclpy

        self.ex.shutdown()
        self.node.destroy_node()
        self.recorder.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _stamp(msg) -> float:
    header = getattr(msg, "header", msg)  # an ack is a Header itself
    return convert.seconds_from_time(header.stamp)


def _fly_first_step(scenario_file, tmp_path, lockstep: bool) -> list[tuple[str, float]]:
    guidance = start_test_node(
        "guidance",
        "formation_guidance.guidance_node",
        {"scenario": str(scenario_file), "deputy": DEPUTY, "lockstep": lockstep},
        log_dir=tmp_path,
    )
    sim = HeldSim(scenario_file)
    try:
        sim.spin_until(sim.guidance_connected, 30, "guidance never connected", guidance)
        # Offer the t = 0 states to the guidance while only the recorder reads commands,
        # until the recorder took a first output or a second went by (the sim's command
        # reader matching late, as it can on a loaded machine).
        start = time.monotonic()
        sim.spin_until(
            lambda: sim.recorded or time.monotonic() - start > 1.0, 30, "no offer", guidance
        )
        sim.open_command_reader()
        sim.spin_until(
            lambda: ("cmd", 0.0) in sim.events, 15, "the sim never got a command for t=0", guidance
        )
        if lockstep:
            sim.spin_until(lambda: ("ack", 0.0) in sim.events, 15, "no ack of t=0", guidance)
        assert guidance.poll() is None, guidance.log_tail()
        return list(sim.events)
    finally:
        stop_process(guidance, timeout=10)
        sim.close()


def test_first_command_reaches_a_holding_sim_whose_reader_matched_after_a_recorders(
    scenario_file, tmp_path
) -> None:
    """A holding sim (hold_until_command) offers its states again until its first command:
    a guidance whose first command went to a recorder alone sends it again for the offer."""
    events = _fly_first_step(scenario_file, tmp_path, lockstep=False)
    assert events[0] == ("cmd", 0.0), events


def test_lockstep_first_ack_comes_only_with_a_command_the_sim_received(
    scenario_file, tmp_path
) -> None:
    """In lockstep the sim steps on an ack: its ack of t = 0 must not come before the sim's
    own command reader has the command for t = 0 (a recorder's reader matched first)."""
    events = _fly_first_step(scenario_file, tmp_path, lockstep=True)
    first_ack = events.index(("ack", 0.0))
    assert ("cmd", 0.0) in events[:first_ack], events


def test_lockstep_sim_stepping_beyond_stale_after_s_flies(scenario_file, tmp_path) -> None:
    """A lockstep sim with step_s 120 s and a guidance with the default stale_after_s (60 s):
    the guidance takes each step's states (the sim waits for it: they cannot be early) and
    the flight ends, instead of the guidance refusing them until the sim's timeout."""
    guidance = start_test_node(
        "guidance",
        "formation_guidance.guidance_node",
        {"scenario": str(scenario_file), "deputy": DEPUTY, "lockstep": True},
        log_dir=tmp_path,
    )
    sim = None
    try:
        sim = start_test_node(
            "sim",
            "formation_sim.sim_node",
            {
                "scenario": str(scenario_file),
                "step_s": 120.0,
                "lockstep": True,
                "lockstep_timeout_s": 15.0,
                "min_subscribers": 1,
            },
            log_dir=tmp_path,
        )
        code = sim.wait(60)
        log = (tmp_path / "sim.log").read_text() + guidance.log_tail()
        assert code == 0, log
        assert "arrived late" not in log
        assert guidance.poll() is None, guidance.log_tail()
        glog = guidance.log_tail(20000)
        assert "more than stale_after_s" in glog, glog
        assert "refused" not in glog and "holding" not in glog, glog  # it controlled
    finally:
        stop_process(sim, timeout=10)
        stop_process(guidance, timeout=10)


def test_reaches_peer_wants_the_state_publishers_reader_and_skips_readers_that_cannot_match() -> (
    None
):
    """``reaches_peer``: other readers do not count for the sim's, and a reader of another
    type or an incompatible QoS (it never matches) does not hold the first output back."""
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import Header

    from formation_guidance.guidance_node import reaches_peer

    context, apart = init_test_context(), init_test_context()  # apart: a second participant
    nodes = {
        n: rclpy.create_node(n, context=context)
        for n in ("peer_test_guidance", "peer_test_sim", "peer_test_other")
    }
    nodes["peer_test_typed"] = rclpy.create_node("peer_test_typed", context=apart)
    try:
        table = topics.TopicIndex.of("chief", [DEPUTY])
        cmd = table.get(topics.Role.ACCEL_CMD, DEPUTY)
        state = table.get(topics.Role.STATE, DEPUTY)
        g, sim, other, typed = nodes.values()
        pub = g.create_publisher(cmd.msg_class, cmd.name, qos.rclpy_qos(cmd.qos))
        sim.create_publisher(state.msg_class, state.name, qos.rclpy_qos(state.qos))
        other.create_subscription(cmd.msg_class, cmd.name, lambda m: None, qos.rclpy_qos(cmd.qos))
        typed.create_subscription(Header, cmd.name, lambda m: None, 10)  # another type
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        other.create_subscription(cmd.msg_class, cmd.name, lambda m: None, latched)

        def gate() -> bool:
            return reaches_peer(g, pub, cmd, state.name, 1)

        wait_for(
            lambda: (
                pub.get_subscription_count() >= 1
                and len(g.get_subscriptions_info_by_topic(cmd.name)) >= 3
            ),
            10,
            message="readers not discovered",
        )
        assert not gate()  # matched: the other node's reader only
        sim.create_subscription(cmd.msg_class, cmd.name, lambda m: None, qos.rclpy_qos(cmd.qos))
        wait_for(gate, 10, message="the sim's reader never counted")
        assert not reaches_peer(g, pub, cmd, state.name, 3)  # min_cmd_subscribers 3: 2 match
    finally:
        for n in nodes.values():
            n.destroy_node()
        rclpy.try_shutdown(context=context)
        rclpy.try_shutdown(context=apart)
