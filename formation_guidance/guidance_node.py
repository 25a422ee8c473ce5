"""formation-guidance: the guidance node shell (parameters -> guidance executive -> topics).

Methods stm and stm_corrected (Eyer & Damaren 2009 two-impulse): on a start request (the
``/<dep>/guidance/start`` std_srvs/Trigger service, setting parameter ``start`` to true, or
``autostart`` on the first usable states) it plans from the latest chief and deputy states in
a worker thread (the executor keeps serving /clock, states and status), publishes the plan
as the deputy's latched burn schedule (executed by the sim at exact sim times) and reports
the stage (planning, waiting for burn k, burning, coasting, complete) and the achieved
errors at t_f on /diagnostics. Bad or stale states hold thrust at zero (the schedule is
cancelled); a start request while planning or executing is refused.

Methods lyapunov and mean_oe_feedback instead run a control loop on sim time: every
``control_period_s`` of deputy states it publishes /<dep>/accel_cmd (ECI) and a status with
V, its terms and the error states; with stale or non-finite states it commands zero.

With ``lockstep`` true it takes part in the sim's lockstep (formation_sim/lockstep.py): once
it holds the chief's and the deputy's states of the same sim time t it does its work for t
(a control step when one is due, the plan on the first states) and then publishes an ack
stamped t on /lockstep/ack with frame_id ``formation_guidance/<deputy>``, after its command.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from dataclasses import dataclass

from formation_guidance import methods
from formation_guidance.continuous_guidance import ContinuousConfig, ContinuousGuidanceExecutive
from formation_guidance.errors import ParameterError, ScenarioError
from formation_guidance.guidance_status import GuidanceStatus
from formation_guidance.impulsive_executive import GuidanceExecutive, Planner
from formation_guidance.scenario import load_scenario
from msgs_py import convert, topics
from msgs_py.node_common import declare, run_node

NODE_NAME = "formation_guidance"
SCHEDULE_WAIT_S = 10.0  # wall s a finished plan waits for min_schedule_subscribers
# Read at start-up only; a later set is refused rather than silently ignored.
READ_ONLY_PARAMETERS = (
    "scenario",
    "deputy",
    "autostart",
    "stale_after_s",
    "plan_lead_s",
    "execute_late_plans",
    "control_period_s",
    "lockstep",
    "min_cmd_subscribers",
    "min_schedule_subscribers",
)


@dataclass(frozen=True)
class GuidanceNodeConfig:
    scenario: str
    deputy: str
    method: str
    autostart: bool  # plan on the first usable states, without a start request
    stale_after_s: float  # sim s after which a state is stale
    plan_lead_s: float  # sim s between the states planned from and the plan epoch
    execute_late_plans: bool  # publish a plan whose first burn is past (replays)
    status_period_s: float  # sim s between periodic statuses
    status_wall_period_s: float  # wall s between statuses when sim time stands still
    lockstep: bool  # ack each sim step on /lockstep/ack after acting on it
    min_schedule_subscribers: int  # burn_schedule readers to wait for (wall s, bounded)


def _check_method(method: object) -> str:
    try:
        return methods.method(method, "parameter method", node=True).name
    except ScenarioError as exc:
        raise ParameterError(str(exc)) from None


def _make_node(
    *, context: object = None, cli_args: list[str] | None = None, planner: Planner | None = None
):
    """Build the node; ``context``, ``cli_args`` and ``planner`` are for in-process tests."""
    from rcl_interfaces.msg import SetParametersResult
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    class GuidanceNode(Node):
        def __init__(self) -> None:
            super().__init__(
                NODE_NAME,
                context=context,
                cli_args=cli_args,
                parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)],
            )
            self.cfg = self._declare_parameters()
            self.continuous = methods.is_continuous(self.cfg.method)
            self._make_io()
            if self.continuous:
                self._init_continuous()
            else:
                self._init_impulsive()
            self.add_on_set_parameters_callback(self._on_set_parameters)

        # -- parameters -> config ---------------------------------------------------------

        def _declare_parameters(self) -> GuidanceNodeConfig:
            scenario_name = declare(self, "scenario", "canx45_ato1000_ato500", "name or path")
            self.scenario = load_scenario(scenario_name)
            deputy = declare(self, "deputy", self.scenario.deputies[0].name, "deputy to guide")
            self.scenario.deputy(deputy)  # raises with the name when unknown
            method = _check_method(
                declare(
                    self,
                    "method",
                    self.scenario.maneuver.method,
                    "stm | stm_corrected | lyapunov | mean_oe_feedback",
                )
            )
            autostart = bool(declare(self, "autostart", True, "plan on the first states"))
            start = bool(declare(self, "start", False, "set true: start request"))
            cfg = GuidanceNodeConfig(
                scenario=scenario_name,
                deputy=deputy,
                method=method,
                autostart=autostart or start,
                stale_after_s=float(declare(self, "stale_after_s", 60.0, "sim s")),
                plan_lead_s=float(declare(self, "plan_lead_s", 0.0, "sim s")),
                execute_late_plans=bool(
                    declare(self, "execute_late_plans", False, "publish late plans")
                ),
                status_period_s=float(declare(self, "status_period_s", 10.0, "sim s")),
                status_wall_period_s=float(declare(self, "status_wall_period_s", 1.0, "wall s")),
                lockstep=bool(declare(self, "lockstep", False, "ack each sim step")),
                min_schedule_subscribers=int(
                    declare(
                        self,
                        "min_schedule_subscribers",
                        1,
                        "burn_schedule readers before publishing",
                    )
                ),
            )
            for key in ("stale_after_s", "status_period_s", "status_wall_period_s"):
                if not getattr(cfg, key) > 0:
                    raise ParameterError(f"parameter {key}: must be > 0, got {getattr(cfg, key)}")
            if not cfg.plan_lead_s >= 0:
                raise ParameterError(f"parameter plan_lead_s: must be >= 0, got {cfg.plan_lead_s}")
            return cfg

        def _on_set_parameters(self, params: list) -> SetParametersResult:
            for p in params:
                if p.name in READ_ONLY_PARAMETERS:
                    return SetParametersResult(
                        successful=False, reason=f"{p.name} is read at start-up only"
                    )
                if p.name == "method":
                    why = self._set_method(p.value)
                    if why:
                        return SetParametersResult(successful=False, reason=why)
                if p.name == "start" and p.value is True:
                    ok, msg = self._start()
                    if not ok:
                        return SetParametersResult(successful=False, reason=msg)
            return SetParametersResult(successful=True)

        # -- topics and services from the one table ---------------------------------------

        def _make_io(self) -> None:
            deputy = self.cfg.deputy
            table = {s.name: s for s in topics.topic_table(self.scenario.chief_name, [deputy])}

            def pub(name: str):
                s = table[name]
                return self.create_publisher(s.msg_class, s.name, topics.rclpy_qos(s.qos))

            def sub(name: str, cb) -> None:
                s = table[name]
                self.create_subscription(s.msg_class, s.name, cb, topics.rclpy_qos(s.qos))

            self.schedule_pub = pub(topics.burn_schedule_topic(deputy))
            self.cmd_pub = pub(topics.accel_cmd_topic(deputy))
            self.diag_pub = pub(topics.DIAGNOSTICS)
            for name in (self.scenario.chief_name, deputy):
                sub(topics.state_topic(name), self._on_state)
            sub(topics.CLOCK, self._on_clock)
            self.ack_pub = pub(topics.LOCKSTEP_ACK)
            self._acked_t = -1e18
            srv = {s.name: s for s in topics.service_table([deputy])}[topics.start_service(deputy)]
            self.create_service(srv.srv_class, srv.name, self._on_start_service)
            self.status_name = f"{NODE_NAME}/{deputy}"

        def _publish_status(self, now: float, status: GuidanceStatus) -> None:
            self.diag_pub.publish(
                convert.diagnostics_from_status(
                    now, self.status_name, status.level, status.message, status.values
                )
            )

        # -- callbacks: message -> core -> messages ---------------------------------------

        def _on_state(self, msg) -> None:
            s = convert.state_from_odometry(msg)
            if self.cfg.lockstep:
                self._on_state_lockstep(s)
            elif self.continuous:
                self._continuous_state(s)
            else:
                self._impulsive_state(s)

        def _on_clock(self, msg) -> None:
            now = convert.seconds_from_clock(msg)
            if self.cfg.lockstep:
                return  # lockstep acts on states only: the sim waits for them to be answered
            if self.continuous:
                self._continuous_clock(now)
            else:
                self._tick(now)

        def _on_start_service(self, _req, resp):
            resp.success, resp.message = self._start()
            return resp

        # -- lockstep ---------------------------------------------------------------------

        def _synced_time(self) -> float | None:
            """The sim time of which both states are in (the executive's gate), or None."""
            gate = self.ccore.gate if self.continuous else self.core.gate
            sync = gate.synchronized()
            return None if sync is None else sync[0]

        def _ack(self, t: float) -> None:
            self.ack_pub.publish(convert.ack_from_time(t, self.status_name))
            self._acked_t = max(self._acked_t, t)

        def _on_state_lockstep(self, s) -> None:
            """Act once per sim time, on both states of that time, then ack it."""
            if self.continuous:
                self.ccore.on_state(s.name, s.t_s, s.vector)
            else:
                with self._lock:
                    self.core.on_state(s.name, s.t_s, s.vector)
            t = self._synced_time()
            if t is None or t < self._acked_t:
                return
            if t == self._acked_t:
                # The sim offers its first states again until answered: the ack was lost.
                self._ack(t)
                return
            out, needed = (
                (self.cmd_pub, max(1, self.min_cmd_subscribers))
                if self.continuous
                else (self.schedule_pub, 1)
            )
            if out.get_subscription_count() < needed or self.ack_pub.get_subscription_count() < 1:
                # Discovery is per topic: a command sent before the sim's subscription matched
                # would be lost while its ack arrived. Wait; the sim offers these states again.
                return
            if self.continuous:
                if t - self._last_cmd_t >= self.ccore.config.control_period_s - 1e-6:
                    self._control(t)
                self._ack(t)
                return
            with self._lock:
                decision = self.core.request_start(wait=True) if self.core.start_pending else None
            if decision is not None and decision.accepted:
                self._lockstep_plan_t = t
                self._spawn_planner(decision.t0_s, decision.states0)
            self._tick(t)
            if self.core.phase != "planning":
                self._ack(t)  # while planning, the plan worker acks once the schedule is out

        # -- two-impulse mode (stm, stm_corrected) ----------------------------------------

        def _init_impulsive(self) -> None:
            self._lock = threading.Lock()  # the core is shared with the planning worker
            self.core = GuidanceExecutive(
                self.scenario.guidance_spec(self.cfg.deputy, self.cfg.method),
                self.cfg.stale_after_s,
                self.cfg.plan_lead_s,
                **({"planner": planner} if planner is not None else {}),
            )
            self.core.start_pending = self.cfg.autostart
            self._lockstep_plan_t: float | None = None  # the step a lockstep plan answers
            self._last_report: tuple[float, float, str] | None = None  # sim, wall, message
            # Statuses keep coming while sim time stands still (a holding sim, planning).
            self.create_timer(
                self.cfg.status_wall_period_s,
                self._heartbeat,
                clock=Clock(clock_type=ClockType.STEADY_TIME),
            )

        def _set_method(self, method: object) -> str:
            try:
                method = _check_method(method)
            except ValueError as exc:
                return str(exc)
            if self.continuous or methods.is_continuous(method):
                return "method can change only between stm and stm_corrected"
            with self._lock:
                if self.core.phase in ("planning", "executing"):
                    return f"method cannot change while {self.core.phase}"
                self.core.method = method
            return ""

        def _start(self) -> tuple[bool, str]:
            """A start request (service or parameter): (accepted, message)."""
            if self.continuous:
                return False, f"method {self.cfg.method} runs continuously; nothing to start"
            with self._lock:
                decision = self.core.request_start()
                status = self.core.status()
                now = self.core.now_s
            if decision.accepted:
                self._spawn_planner(decision.t0_s, decision.states0)
            else:
                self.get_logger().warn(decision.message)
                status = dataclasses.replace(status, level="warn", message=decision.message)
            # Before the first /clock the core's time is -inf: stamp such a status 0.
            self._publish_status(now if math.isfinite(now) else 0.0, status)
            return decision.accepted, decision.message

        def _impulsive_state(self, s) -> None:
            with self._lock:
                self.core.on_state(s.name, s.t_s, s.vector)
                decision = self.core.request_start(wait=True) if self.core.start_pending else None
            if decision is not None and decision.accepted:
                self._spawn_planner(decision.t0_s, decision.states0)
            self._tick(s.t_s)

        def _spawn_planner(self, t0: float, states0) -> None:
            self.get_logger().info(f"planning {self.core.method} from t={t0:.1f}s")
            threading.Thread(target=self._plan_worker, args=(t0, states0), daemon=True).start()

        def _plan_worker(self, t0: float, states0) -> None:
            from formation_guidance.errors import FormationError

            try:
                plan = self.core.compute_plan(t0, states0)
            except Exception as exc:  # any failure must leave "planning", or the node sticks
                why = str(exc) if isinstance(exc, FormationError) else repr(exc)
                with self._lock:
                    self.core.plan_failed(why)
                self.get_logger().error(f"planning failed: {why}")
                self._ack_plan()  # answered: the sim coasts on, the failure is on diagnostics
                return
            # The schedule is latched, but a reader that matches only after this node has
            # exited (a short flight, a loaded machine) never gets it: wait for the readers
            # the launcher asked for (the sim, a recorder, a viewer), at most SCHEDULE_WAIT_S.
            deadline = time.monotonic() + SCHEDULE_WAIT_S
            while (
                self.context.ok()
                and self.schedule_pub.get_subscription_count() < self.cfg.min_schedule_subscribers
                and time.monotonic() < deadline
            ):
                time.sleep(0.02)
            if not self.context.ok():
                return
            with self._lock:
                # Decide and publish under the lock so a cancel cannot overtake the schedule.
                decision = self.core.plan_ready(plan, self.cfg.execute_late_plans)
                if decision.execute:
                    self.schedule_pub.publish(
                        convert.schedule_from_burns(self.core.deputy, plan.t0_s, plan.burns)
                    )
            self._ack_plan()  # the sim waits at the planning step for this schedule
            log = self.get_logger()
            (log.info if decision.execute else log.error)(decision.message)

        def _ack_plan(self) -> None:
            if self.cfg.lockstep and self._lockstep_plan_t is not None:
                t, self._lockstep_plan_t = self._lockstep_plan_t, None
                self._ack(t)

        def _tick(self, now: float) -> None:
            with self._lock:
                self.core.on_clock(now)
                cancel = self.core.check()
                if cancel:
                    self.schedule_pub.publish(
                        convert.schedule_from_burns(self.cfg.deputy, now, [])
                    )
                status = self.core.status()
            if cancel:
                self.get_logger().error(status.message)
            self._report(now, status)

        def _heartbeat(self) -> None:
            with self._lock:
                status = self.core.status()
                now = self.core.now_s
            # Skip only when a status went out within the last half period (gaps <= 1 period).
            if self._last_report is None or (
                time.monotonic() - self._last_report[1] >= 0.5 * self.cfg.status_wall_period_s
            ):
                self._report(now if math.isfinite(now) else 0.0, status, force=True)

        def _report(self, now: float, status: GuidanceStatus, force: bool = False) -> None:
            """Publish on a change of message, every status_period_s of sim time, or forced."""
            last = self._last_report
            if (
                force
                or last is None
                or status.message != last[2]
                or now - last[0] >= self.cfg.status_period_s
            ):
                self._publish_status(now, status)
                self._last_report = (now, time.monotonic(), status.message)

        # -- continuous mode (lyapunov, mean_oe_feedback) ---------------------------------

        def _init_continuous(self) -> None:
            spec = self.scenario.guidance_spec(self.cfg.deputy, self.cfg.method)
            cfg = ContinuousConfig.from_spec(spec, self.cfg.stale_after_s)
            period = float(declare(self, "control_period_s", cfg.control_period_s, "sim s"))
            if not period > 0:
                raise ParameterError(f"parameter control_period_s: must be > 0, got {period}")
            cfg = dataclasses.replace(cfg, control_period_s=period)
            self.ccore = ContinuousGuidanceExecutive(spec, cfg)
            # The first command must not be lost to a subscriber still matching (the sim
            # holding for it, a recorder): commands are volatile.
            self.min_cmd_subscribers = int(
                declare(self, "min_cmd_subscribers", 1, "accel_cmd readers before the first")
            )
            self._last_cmd_t = -1e18
            self._clock_t0: float | None = None  # first /clock: stale checks count from it

        def _continuous_state(self, s) -> None:
            self.ccore.on_state(s.name, s.t_s, s.vector)
            # Control once both states of a step are in, whichever topic arrives last.
            period = self.ccore.config.control_period_s
            if self.ccore.synchronized(s.t_s) and s.t_s - self._last_cmd_t >= period - 1e-6:
                if self._last_cmd_t < -1e17 and (
                    self.cmd_pub.get_subscription_count() < self.min_cmd_subscribers
                ):
                    return  # the sim holds at t0 and republishes the states: retry then
                self._control(s.t_s)

        def _continuous_clock(self, now: float) -> None:
            # States stop arriving or go stale: command zero thrust and say why (not at
            # start-up, where /clock may come a moment before the first states).
            if self._clock_t0 is None:
                self._clock_t0 = now
            if now - max(self._last_cmd_t, self._clock_t0) > self.ccore.config.stale_after_s:
                self._control(now)

        def _control(self, now: float) -> None:
            out = self.ccore.step(now)
            self.cmd_pub.publish(convert.accel_cmd_from_vector(now, out.accel_eci_mps2))
            self._last_cmd_t = now
            self._publish_status(now, out.status)
            if out.holding:
                self.get_logger().warn(out.message, throttle_duration_sec=5.0)

    return GuidanceNode()


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(_make_node, args))


if __name__ == "__main__":
    main()
