"""formation-sim: the simulator node shell (parameters -> Simulator core -> topics).

Publishes /clock and every spacecraft's navigation state, true state and relative state per
step; subscribes to each deputy's acceleration command and burn schedule (topic table in
msgs_py.topics). Modes: as fast as possible (real_time_factor 0), paced at a real-time
factor (e.g. 1 ... 1000), or ``lockstep``: each step only after every id in
``lockstep_nodes`` acked the current time on /lockstep/ack (formation_sim/lockstep.py).
Exit codes: 0 done, 3 hold timed out, 4 propagation failed (non-finite state), 5 a lockstep
node did not answer; each failure is also an ERROR status on /diagnostics.

A managed (lifecycle) node (msgs_py/node_common.py): ``configure`` reads and checks the
parameters, loads the scenario and creates the topics; ``activate`` starts the holds and the
stepping; ``deactivate`` stops stepping at the current sim time (status "inactive: holding");
``activate`` again resumes from there. Unless ``managed`` is true it configures and
activates itself at start-up.
"""

from __future__ import annotations

import dataclasses
import importlib
import threading
import time
from dataclasses import dataclass

import numpy as np
from rclpy.duration import Duration
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from formation_guidance import taylor_kernel
from formation_guidance.errors import MessageError, ParameterError, PropagationError
from formation_guidance.frames import relative_state
from formation_guidance.propagator import propagate
from formation_guidance.scenario import load_scenario
from formation_sim.lockstep import LockstepBarrier, Reoffer
from formation_sim.simulator import (
    SIM_INTEGRATORS,
    NavigationError,
    RealTimePacer,
    SimSettings,
    Simulator,
)
from msgs_py import convert, topics
from msgs_py.node_common import (
    ReleasesStateMachine,
    check_fault_qos,
    declare,
    publisher,
    release,
    run_node,
    spin_once_unless_stopped,
    subscription,
    take_pending,
    transition,
    wait_subscriptions,
)

NODE_NAME = "formation_sim"
SERVICE_PERIOD_S = 0.05  # wall s between executor spins while waiting for lockstep acks
DRAIN_S = 0.5  # wall s at the end for subscribers to acknowledge the last messages (_drain)


@dataclass(frozen=True)
class SimNodeConfig:
    scenario: str
    step_s: float
    real_time_factor: float  # 0: as fast as possible
    t_end_s: float
    cmd_timeout_s: float
    min_subscribers: int
    hold_until_schedule: bool
    hold_until_command: bool
    hold_timeout_s: float
    exit_at_end: bool
    lockstep: bool = False
    lockstep_nodes: tuple[str, ...] = ()
    lockstep_timeout_s: float = 30.0
    dv_budget_mps: float = -1.0  # < 0: the scenario's thruster.dv_budget_mps
    cmd_deadline_s: float = 0.0  # wall s without a command while running: zero it (0: off)
    cmd_lease_s: float = 0.0  # liveliness lease of the command publishers (0: off)
    integrator: str = "dop853"  # simulator.SIM_INTEGRATORS key


def default_lockstep_nodes(scenario) -> tuple[str, ...]:
    """Lockstep ids when none are given: one formation-guidance per guided deputy (with a
    target, or every deputy of a formation_target)."""
    if scenario.maneuver.method == "none":
        return ()
    together = scenario.formation_target is not None  # collocation: every deputy is guided
    return tuple(f"formation_guidance/{d.name}" for d in scenario.deputies if d.target or together)


class SimNode(ReleasesStateMachine, LifecycleNode):
    """The simulator node, managed: configure builds the Simulator core and the topics,
    activate starts stepping (after the holds), deactivate stops stepping (the sim time stays
    where it is; a later activate resumes from there); its own ``spin`` replaces rclpy.spin.
    """

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.managed = bool(
            declare(self, "managed", False, "wait unconfigured for lifecycle transitions")
        )
        self.executor_kind = str(declare(self, "executor", "single", "single | events"))
        if self.executor_kind == "multi":
            # The sim steps in this thread between spins; a thread pool would run command
            # callbacks in the middle of a step.
            raise ParameterError("parameter executor: the sim runs single or events, not multi")
        self.exit_code = 0
        given = getattr(self, "_parameter_overrides", {}).get("integrator")
        if given is not None and given.value == "taylor" and taylor_kernel.available():
            # heyoka's import (~0.35 s) while the node waits for its configure, not in it.
            threading.Thread(target=importlib.import_module, args=("heyoka",), daemon=True).start()
        self._owned: list = []  # what configure created, released by cleanup
        self._active = False
        self._phase = "unconfigured"  # -> hold -> run -> done
        self._executor = None

    # -- lifecycle ----------------------------------------------------------------------------

    def on_configure(self, state) -> TransitionCallbackReturn:
        return transition(self, "configure", self._configure)

    def on_activate(self, state) -> TransitionCallbackReturn:
        self._active = True
        self._hold_start = time.monotonic()
        if self._phase == "run":  # resume: pace from here, not from the first start
            self._pacer = RealTimePacer(self.cfg.real_time_factor, time.monotonic(), self.sim.t_s)
        self.get_logger().info(f"active at t={self.sim.t_s:.1f}s")
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self._active = False
        self.status("ok", f"inactive: holding at t={self.sim.t_s:.1f}s")
        self.get_logger().info(f"inactive: holding at t={self.sim.t_s:.1f}s")
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        release(self, self._owned)
        self._phase = "unconfigured"
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._active = False
        release(self, self._owned)
        return TransitionCallbackReturn.SUCCESS

    def _configure(self) -> None:
        scenario_name = declare(self, "scenario", "canx45_ato1000_ato500", "name or path")
        self.scenario = load_scenario(scenario_name)
        cfg = SimNodeConfig(
            scenario=scenario_name,
            step_s=float(declare(self, "step_s", 10.0, "sim seconds per step")),
            real_time_factor=float(declare(self, "real_time_factor", 0.0, "0 = AFAP")),
            t_end_s=float(declare(self, "t_end_s", -1.0, "<0: scenario end")),
            cmd_timeout_s=float(declare(self, "cmd_timeout_s", -1.0, "<0: 2 steps")),
            min_subscribers=int(declare(self, "min_subscribers", 0, "hold until")),
            hold_until_schedule=bool(declare(self, "hold_until_schedule", False, "")),
            hold_until_command=bool(
                declare(
                    self, "hold_until_command", False, "hold for each deputy's first accel_cmd"
                )
            ),
            hold_timeout_s=float(declare(self, "hold_timeout_s", 60.0, "wall s")),
            exit_at_end=bool(declare(self, "exit_at_end", True, "")),
            lockstep=bool(declare(self, "lockstep", False, "step only when all acked")),
            lockstep_nodes=tuple(
                declare(self, "lockstep_nodes", [""], "ack ids; default: guidance ids")
            ),
            lockstep_timeout_s=float(
                declare(self, "lockstep_timeout_s", 30.0, "wall s to wait for acks")
            ),
            dv_budget_mps=float(
                declare(self, "dv_budget_mps", -1.0, "every deputy's delta-v budget; <0: scenario")
            ),
            cmd_deadline_s=float(
                declare(self, "cmd_deadline_s", 0.0, "wall s without accel_cmd: zero; 0: off")
            ),
            cmd_lease_s=float(
                declare(self, "cmd_lease_s", 0.0, "accel_cmd publishers' liveliness lease; 0: off")
            ),
            integrator=str(
                declare(
                    self, "integrator", "dop853", "dop853 (numpy) | taylor (heyoka, extra fast)"
                )
            ),
        )
        if cfg.integrator not in SIM_INTEGRATORS:
            raise ParameterError(
                f"parameter integrator: must be one of {', '.join(SIM_INTEGRATORS)}, "
                f"got {cfg.integrator!r}"
            )
        if cfg.integrator == "taylor" and not taylor_kernel.available():
            raise ParameterError(
                "parameter integrator: taylor needs heyoka: pip install 'formation-guidance[fast]'"
            )
        check_fault_qos(cfg, "cmd_deadline_s", "cmd_lease_s", "guidance")
        nodes = tuple(n for n in cfg.lockstep_nodes if n)
        cfg = dataclasses.replace(
            cfg, lockstep_nodes=nodes or default_lockstep_nodes(self.scenario)
        )
        if cfg.lockstep and not cfg.lockstep_nodes:
            raise ParameterError(
                "parameter lockstep_nodes: lockstep needs at least one node id to wait for"
            )
        if cfg.lockstep and cfg.real_time_factor > 0:
            raise ParameterError("parameter real_time_factor: must be 0 with lockstep")
        if not cfg.lockstep_timeout_s > 0:
            raise ParameterError(
                f"parameter lockstep_timeout_s: must be > 0, got {cfg.lockstep_timeout_s}"
            )
        if not cfg.step_s > 0 or not np.isfinite(cfg.step_s):
            raise ParameterError(f"parameter step_s: must be > 0, got {cfg.step_s}")
        if not cfg.real_time_factor >= 0:
            raise ParameterError(
                f"parameter real_time_factor: must be >= 0, got {cfg.real_time_factor}"
            )
        for key in ("t_end_s", "cmd_timeout_s", "dv_budget_mps"):  # < 0: the default
            if not np.isfinite(getattr(cfg, key)):
                raise ParameterError(f"parameter {key}: must be finite, got {getattr(cfg, key)}")
        if not (cfg.hold_timeout_s > 0 and np.isfinite(cfg.hold_timeout_s)):
            raise ParameterError(
                f"parameter hold_timeout_s: must be > 0, got {cfg.hold_timeout_s}"
            )
        self.cfg = cfg
        self.t_end = cfg.t_end_s if cfg.t_end_s > 0 else self.scenario.t_final_s
        timeout = cfg.cmd_timeout_s if cfg.cmd_timeout_s > 0 else 2 * cfg.step_s
        budget = cfg.dv_budget_mps if cfg.dv_budget_mps >= 0 else None
        self.sim = Simulator(
            self.scenario,
            SimSettings(
                step_s=cfg.step_s,
                cmd_timeout_s=timeout,
                dv_budget_mps=budget,
                integrator=SIM_INTEGRATORS[cfg.integrator],
            ),
        )
        if cfg.integrator == "taylor":
            # Build (or load from heyoka's cache) the compiled integrator now, not in the
            # first step: a throwaway 1 s coast of the initial states.
            propagate(
                self.sim.states, 0.0, 1.0, self.scenario.gravity, (), self.sim.settings.integrator
            )
        # Commands are judged against the sim's own time: not beyond one step ahead, not
        # older than their timeout (they could have no effect); refusals go to /diagnostics.
        self.boundary = convert.Boundary(stale_s=timeout, step_s=cfg.step_s, now_s=0.0)
        self.nav = NavigationError.from_scenario(self.scenario)
        self.barrier = LockstepBarrier(cfg.lockstep_nodes) if cfg.lockstep else None
        self._deputies = [d.name for d in self.scenario.deputies]
        self._scheduled: set[str] = set()
        self._late_cmds = 0
        self._commanded: set[str] = set()
        table = topics.TopicIndex.of(self.scenario.chief_name, self._deputies)
        Role = topics.Role
        own = self._owned
        self._pubs = {
            (spec.role, spec.spacecraft): publisher(self, spec, own)
            for spec in table.rows
            if spec.role
            in (Role.CLOCK, Role.DIAGNOSTICS, Role.STATE, Role.STATE_TRUTH, Role.RELATIVE_STATE)
        }
        self._inputs = []  # what the lockstep drain takes directly
        for dep in self._deputies:
            self._inputs.append(
                subscription(
                    self,
                    table.get(Role.ACCEL_CMD, dep),
                    lambda m, d=dep: self._on_cmd(d, m),
                    own,
                    deadline_s=cfg.cmd_deadline_s,
                    lease_s=cfg.cmd_lease_s,
                    on_fault=lambda why, d=dep: self._on_cmd_fault(d, why),
                )
            )
            self._inputs.append(
                subscription(
                    self,
                    table.get(Role.BURN_SCHEDULE, dep),
                    lambda m, d=dep: self._on_schedule(d, m),
                    own,
                )
            )
        if self.barrier is not None:
            # First in the list: taken before the commands (``_take_inputs``).
            self._inputs.insert(
                0, subscription(self, table.get(Role.LOCKSTEP_ACK), self._on_ack, own)
            )
        self._phase = "hold"
        self._msgs: dict = {}  # publish_all's messages, reused
        self._last_hold_pub = 0.0
        self._next_serve = 0.0

    def _on_ack(self, msg) -> None:
        t, node_id = convert.time_from_ack(msg)
        if not self.barrier.ack(node_id, t):
            self.get_logger().warn(
                f"ack from unregistered id {node_id!r} ignored", throttle_duration_sec=5.0
            )

    def _refuse(self, topic: str, exc: MessageError) -> None:
        """Count and report a refused message (WARN ``formation_sim/input``); never raise."""
        if self.boundary.refuse(topic, exc):
            self._pubs[(topics.Role.DIAGNOSTICS, None)].publish(
                self.boundary.diagnostics(self.sim.t_s, NODE_NAME, topic)
            )
            self.get_logger().warn(f"refused {topic}: {exc}")

    def _on_cmd(self, deputy: str, msg) -> None:
        self.boundary.now_s = self.sim.t_s
        try:
            t, frame, a = convert.checked_accel_cmd(msg, self.boundary, self.scenario.chief_name)
        except MessageError as exc:
            self._refuse(topics.accel_cmd_topic(deputy), exc)
            return
        if t < self.sim.t_s - 5e-10 and self.barrier is not None:
            # In lockstep a command for t must arrive before the acks of t: say if not.
            self._late_cmds += 1
            self.get_logger().warn(f"{deputy}: command for t={t}s arrived late")
        self.sim.set_command(deputy, t, a, frame)
        self._commanded.add(deputy)

    def _on_cmd_fault(self, deputy: str, why: str) -> None:
        """A deputy's command publisher went silent or died (DDS event): zero its command
        now and say so. Silence is no fault before the run, while inactive, or in lockstep
        (the sim waits for the guidance there and its timeout applies)."""
        if not self._active or self._phase != "run":
            return
        if "deadline" in why and self.barrier is not None:
            return
        if deputy not in self._commanded:
            return  # never commanded: nothing to zero (an impulsive deputy)
        self.sim.set_command(deputy, self.sim.t_s, np.zeros(3), "eci")
        msg = f"{deputy}: {why}; command zeroed at t={self.sim.t_s:.1f}s"
        self.get_logger().error(msg)
        self.status("error", msg)

    def _on_schedule(self, deputy: str, msg) -> None:
        try:
            _, _, burns = convert.checked_schedule(msg, deputy, max_burn_s=self.t_end)
        except MessageError as exc:
            self._refuse(topics.burn_schedule_topic(deputy), exc)
            return
        late = self.sim.set_schedule(deputy, burns)
        self._scheduled.add(deputy)
        self.get_logger().info(
            f"{deputy}: schedule of {len(burns)} burns received at t={self.sim.t_s:.1f}s"
            + (f", {late} late" if late else "")
        )

    def _state_readers(self) -> int:
        return self._pubs[(topics.Role.STATE, self.scenario.chief_name)].get_subscription_count()

    def publish_all(self) -> None:
        """Publish the step's messages, the guidance's inputs first: the navigation states
        (what a lockstep guidance waits for) go out before the true states, the relative
        states and /clock, so that the guidance computes while the sim publishes the rest
        (a lockstep step is otherwise serial; bench_latency.py measures it)."""
        t = self.sim.t_s
        self._readers_at_publish = self._state_readers()
        Role = topics.Role
        truth = self.sim.states
        states = self.nav.measure(t, truth)
        msgs = self._msgs  # one message per topic, filled again each step
        truth_msgs = []
        for k, name in enumerate(self.sim.names):
            x, xt = states[k], truth[k]
            sig = self.nav.sigmas[k]
            truth_msg = convert.odometry_from_state(
                t, name, xt[:3], xt[3:], into=msgs.get((Role.STATE_TRUTH, name))
            )
            msgs[(Role.STATE_TRUTH, name)] = truth_msg
            # Without navigation error the navigation state is the truth, message and all:
            # publish the one message twice rather than build it again.
            nav_msg = truth_msg
            if np.any(sig):
                nav_msg = msgs[(Role.STATE, name)] = convert.odometry_from_state(
                    t,
                    name,
                    x[:3],
                    x[3:],
                    sigmas=(sig[0], sig[3]),
                    into=msgs.get((Role.STATE, name)),
                )
            self._pubs[(Role.STATE, name)].publish(nav_msg)
            truth_msgs.append(truth_msg)
        for name, truth_msg in zip(self.sim.names, truth_msgs, strict=True):
            self._pubs[(Role.STATE_TRUTH, name)].publish(truth_msg)
        lvlh = topics.lvlh_frame(self.scenario.chief_name)
        for k, name in enumerate(self._deputies, start=1):
            rel = relative_state(states[0], states[k], self.scenario.gravity)
            key = (Role.RELATIVE_STATE, name)
            msgs[key] = convert.odometry_from_state(
                t, name, rel[:3], rel[3:], lvlh, into=msgs.get(key)
            )
            self._pubs[key].publish(msgs[key])
        msgs[Role.CLOCK] = convert.clock_from_seconds(t, into=msgs.get(Role.CLOCK))
        self._pubs[(Role.CLOCK, None)].publish(msgs[Role.CLOCK])

    def status(self, level: str, message: str) -> None:
        values = {"t_s": self.sim.t_s, "t_end_s": self.t_end}
        if self.barrier is not None:
            values["late_commands"] = self._late_cmds
        values["refused_messages"] = self.boundary.total
        for name, led in self.sim.ledgers.items():
            values[f"{name}.dv_used_mps"] = led.dv_used_mps
            values[f"{name}.saturated"] = led.saturated
            values[f"{name}.stale_commands"] = led.stale
            values[f"{name}.budget_clipped"] = led.budget_clipped
            if np.isfinite(led.mass_kg):
                values[f"{name}.mass_kg"] = led.mass_kg
        self._pubs[(topics.Role.DIAGNOSTICS, None)].publish(
            convert.diagnostics_from_status(self.sim.t_s, NODE_NAME, level, message, values)
        )

    def _holding(self) -> str | None:
        if self.cfg.min_subscribers > 0:
            n = self.count_subscribers(topics.state_topic(self.scenario.chief_name))
            if n < self.cfg.min_subscribers:
                topic = topics.state_topic(self.scenario.chief_name)
                nodes = sorted(i.node_name for i in self.get_subscriptions_info_by_topic(topic))
                return (
                    f"waiting for {self.cfg.min_subscribers} subscribers (have {n}: "
                    f"{', '.join(nodes) or 'none'})"
                )
        for wanted, heard, what in (
            (self.cfg.hold_until_schedule, self._scheduled, "burn schedules"),
            (self.cfg.hold_until_command, self._commanded, "the first acceleration commands"),
        ):
            missing = [
                d.name
                for d in self.scenario.deputies
                if (d.target is not None or self.scenario.formation_target is not None)
                and d.name not in heard
            ]
            if wanted and missing:
                return f"waiting for {what} of {', '.join(missing)}"
        return None

    def spin(self, executor) -> None:
        """Serve the lifecycle services and, while active, hold then step to the end."""
        self._executor = executor
        executor.add_node(self)
        while self.context.ok():
            if not self._active or self._phase in ("unconfigured", "done"):
                if self._phase == "done" and self.cfg.exit_at_end:
                    self._drain()
                    return
                spin_once_unless_stopped(self, executor, 0.05)
            elif self._phase == "hold":
                self._hold_once()
            else:
                self._run_once()

    def _spin_once(self, timeout_s: float) -> None:
        spin_once_unless_stopped(self, self._executor, timeout_s)

    def _fail(self, code: int, message: str) -> None:
        self.status("error", message)
        self.get_logger().error(message)
        self.exit_code = code
        self._phase = "done"
        self._drain()
        # An error ends the process whatever exit_at_end says (as before).
        self.cfg = dataclasses.replace(self.cfg, exit_at_end=True)

    def _hold_once(self) -> None:
        self._spin_once(0.0)
        why = self._holding()
        if why is None:
            self._begin_run()
            return
        if time.monotonic() - self._hold_start > self.cfg.hold_timeout_s:
            self._fail(3, f"hold timed out after {self.cfg.hold_timeout_s}s: {why}")
            return
        if time.monotonic() - self._last_hold_pub > 0.1:
            self.publish_all()
            self.status("ok", why)
            self._last_hold_pub = time.monotonic()
        self._spin_once(0.02)

    def _begin_run(self) -> None:
        mode = (
            f"lockstep with {', '.join(self.cfg.lockstep_nodes)}"
            if self.barrier is not None
            else "as fast as possible"
            if self.cfg.real_time_factor == 0
            else f"{self.cfg.real_time_factor}x"
        )
        self.get_logger().info(
            f"running {self.scenario.name} to t={self.t_end:.1f}s, step {self.cfg.step_s}s, "
            f"{len(self._deputies)} deputies, {mode}"
        )
        self.publish_all()
        self._pacer = RealTimePacer(self.cfg.real_time_factor, time.monotonic(), self.sim.t_s)
        self._t_start = self.sim.t_s
        self._next_report = 0.1
        self._phase = "run"

    def _run_once(self) -> None:
        """One step (after the acks of the current time in lockstep), or the finish."""
        if self.barrier is not None:
            answered = self._await_acks()
            if answered is None:
                return  # deactivated while waiting: hold here
            if not answered:
                return
        if self.sim.t_s >= self.t_end - 1e-9:
            # The last states are answered too (a recorder may ack them).
            self.status("ok", "finished")
            self.get_logger().info(f"finished at t={self.sim.t_s:.1f}s")
            self._phase = "done"
            return
        if self.barrier is None:
            self._spin_once(0.0)  # lockstep took its inputs while waiting for the acks
        if not self._active:
            return  # deactivated by a callback just taken: do not step
        dt = min(self.cfg.step_s, self.t_end - self.sim.t_s)
        try:
            self.sim.step(dt)
        except PropagationError as exc:
            self._fail(4, f"propagation failed: {exc}")
            return
        self.publish_all()
        frac = (self.sim.t_s - self._t_start) / max(self.t_end - self._t_start, 1e-9)
        if frac >= self._next_report:
            self.status("ok", f"running: {100 * frac:.0f}%")
            self._next_report += 0.1
        if self.cfg.real_time_factor > 0:
            target = self._pacer.deadline(self.sim.t_s)
            while self.context.ok() and self._active and time.monotonic() < target:
                self._spin_once(max(0.0, target - time.monotonic()))

    def _drain(self) -> None:
        """Let reliable subscribers take the last messages before the process exits: wait
        (bounded, DRAIN_S) until every reliable publisher's messages are acknowledged, since
        on a loaded machine a fixed pause can end before a subscriber has taken the final
        states. Bounded short: an acknowledgement waits for the writer's next periodic
        heartbeat (Fast DDS: every 3 s; measured 1.7-2.9 s for one reader on loopback), while
        the data itself went out with each publish (synchronous publication), so the former
        bound of 2 s was a 2 s pause at the end of every flight."""
        end = time.monotonic() + DRAIN_S
        for pub in self.publishers:
            left = end - time.monotonic()
            if left <= 0.0:
                break
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
        end = time.monotonic() + 0.1  # acked: the last spins only answer services
        while self.context.ok() and time.monotonic() < end:
            self._spin_once(0.05)

    def _await_acks(self) -> bool | None:
        """Wait until every lockstep id acked the current time: True; False after a timeout
        (the sim stops); None when deactivated meanwhile (the sim holds).

        The wait is on the command, schedule and ack subscriptions alone (node_common),
        their messages taken directly; the executor, whose every spin rebuilds a wait set of
        all the node's entities (parameter and lifecycle services, QoS events), runs only
        every SERVICE_PERIOD_S for those (bench_latency.py measures the difference)."""
        t = self.sim.t_s
        now = time.monotonic()
        deadline = now + self.cfg.lockstep_timeout_s
        reoffer = Reoffer()
        reoffer.start(now)
        while self.context.ok():
            self._take_inputs()
            missing = self.barrier.missing(t)
            if not missing:
                break
            if not self._active:
                return None
            now = time.monotonic()
            readers = self._state_readers()
            self._readers_at_publish = min(self._readers_at_publish, readers)  # one left
            joined = t == self._t_start or readers > self._readers_at_publish
            if reoffer.due(now, joined):
                # Offer the step's messages again: at start a node's subscriptions may not
                # all be matched yet (volatile QoS); a node restarted mid-flight (a reader
                # joined since they went out) never got them; and a node that got them
                # before its own command and ack publishers matched (or before its
                # min_ack_subscribers) could not answer them and waits for them again.
                self.publish_all()
            if now > deadline:
                names = ", ".join(missing)
                self._fail(
                    5,
                    f"lockstep: no answer for t={t:.3f}s from {names} within "
                    f"{self.cfg.lockstep_timeout_s}s",
                )
                return False
            if self._serve(now) and not self.barrier.missing(t):
                continue  # the executor's spin took the last ack: do not wait for another
            wait_subscriptions(self.context, self._inputs, SERVICE_PERIOD_S)
        # Commands published before the acks are in by now (taken above); the services get
        # their turn at least every SERVICE_PERIOD_S.
        self._serve(time.monotonic())
        return self.context.ok() and self._active

    def _serve(self, now: float) -> bool:
        """One executor spin (services, QoS events) when SERVICE_PERIOD_S has passed; True
        when it ran (it may have taken an input too)."""
        if now < self._next_serve:
            return False
        self._spin_once(0.0)
        self._next_serve = now + SERVICE_PERIOD_S
        return True

    def _take_inputs(self) -> None:
        """Every command, schedule and ack already received, taken directly (exact, and far
        cheaper than executor spins; formerly three idle spins per lockstep step). The acks
        first: a node publishes its command for t before its ack of t, so once an ack is
        taken its command is in and the takes after it get it; taken the other way round, a
        command and its ack arriving between the two takes left the command for after the
        step ("arrived late", seen about once per 1000 steps)."""
        take_pending(self._inputs)


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(SimNode, args))


if __name__ == "__main__":
    main()
