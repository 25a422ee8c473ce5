"""formation-guidance: the guidance node shell (parameters -> GuidanceExecutive -> topics).

Plans in a worker thread once synchronized chief and deputy states arrive (or on the
``~/start`` std_srvs/Trigger service when autostart is false), publishes the plan as the
deputy's burn schedule (executed by the sim at exact sim times) and reports on /diagnostics.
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
import threading

from formation_guidance.continuous_guidance import ContinuousConfig, ContinuousGuidanceExecutive
from formation_guidance.guidance import GuidanceExecutive
from formation_guidance.scenario import CONTINUOUS_METHODS, load_scenario
from msgs_py import convert, topics
from msgs_py.node_common import declare, run_node

NODE_NAME = "formation_guidance"


def _make_node():
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger

    class GuidanceNode(Node):
        def __init__(self) -> None:
            super().__init__(
                NODE_NAME,
                parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)],
            )
            self.scenario = load_scenario(
                declare(self, "scenario", "canx45_ato1000_ato500", "name or path")
            )
            deputy = declare(self, "deputy", self.scenario.deputies[0].name, "deputy to guide")
            method = declare(
                self,
                "method",
                self.scenario.maneuver.method,
                "stm | stm_corrected | lyapunov | mean_oe_feedback",
            )
            self.autostart = bool(declare(self, "autostart", True, "plan on first states"))
            stale = float(declare(self, "stale_after_s", 60.0, "sim s before a state is stale"))
            self.lockstep = bool(declare(self, "lockstep", False, "ack each sim step"))
            self.scenario.deputy(deputy)  # raises with the name when unknown
            self.continuous = method in CONTINUOUS_METHODS
            if method not in ("stm", "stm_corrected") and not self.continuous:
                raise ValueError(
                    f"parameter method: must be stm, stm_corrected, lyapunov or "
                    f"mean_oe_feedback, got {method!r}"
                )
            if self.continuous:
                cfg = ContinuousConfig.from_scenario(self.scenario, deputy, method, stale)
                period = float(declare(self, "control_period_s", cfg.control_period_s, "sim s"))
                if not period > 0:
                    raise ValueError(f"parameter control_period_s: must be > 0, got {period}")
                cfg = dataclasses.replace(cfg, control_period_s=period)
                # The first command must not be lost to a subscriber still matching (the sim
                # holding for it, a recorder): commands are volatile.
                self.min_cmd_subscribers = int(
                    declare(self, "min_cmd_subscribers", 1, "accel_cmd readers before the first")
                )
                self.ccore = ContinuousGuidanceExecutive(self.scenario, deputy, cfg)
                self._last_cmd_t = -1e18
                self._clock_t0: float | None = None  # first /clock: stale checks count from it
            self.core = GuidanceExecutive(self.scenario, deputy, method, stale)
            self.status_name = f"{NODE_NAME}/{deputy}"
            table = {s.name: s for s in topics.topic_table(self.scenario.chief_name, [deputy])}
            sched = table[topics.burn_schedule_topic(deputy)]
            self.schedule_pub = self.create_publisher(
                sched.msg_class, sched.name, topics.rclpy_qos(sched.qos)
            )
            cmd = table[topics.accel_cmd_topic(deputy)]
            self.cmd_pub = self.create_publisher(
                cmd.msg_class, cmd.name, topics.rclpy_qos(cmd.qos)
            )
            diag = table[topics.DIAGNOSTICS]
            self.diag_pub = self.create_publisher(
                diag.msg_class, diag.name, topics.rclpy_qos(diag.qos)
            )
            for name in (self.scenario.chief_name, deputy):
                spec = table[topics.state_topic(name)]
                self.create_subscription(
                    spec.msg_class, spec.name, self._on_state, topics.rclpy_qos(spec.qos)
                )
            ack = table[topics.LOCKSTEP_ACK]
            self.ack_pub = self.create_publisher(
                ack.msg_class, ack.name, topics.rclpy_qos(ack.qos)
            )
            self._state_t: dict[str, float] = {}
            self._acked_t = -1e18
            clk = table[topics.CLOCK]
            self.create_subscription(
                clk.msg_class, clk.name, self._on_clock, topics.rclpy_qos(clk.qos)
            )
            self.create_service(Trigger, "~/start", self._on_start)
            self._requested = self.autostart
            self._last_report = -1e18
            self._reported_done = False
            self._lock = threading.Lock()

        def _synced_time(self) -> float | None:
            """The sim time of which both states are in (lockstep), or None."""
            ts = {self._state_t.get(n) for n in (self.scenario.chief_name, self.core.deputy)}
            if len(ts) != 1 or None in ts:
                return None
            return ts.pop()

        def _ack(self, t: float) -> None:
            self.ack_pub.publish(convert.ack_from_time(t, self.status_name))
            self._acked_t = max(self._acked_t, t)

        def _on_state(self, msg) -> None:
            s = convert.state_from_odometry(msg)
            if self.lockstep:
                self._on_state_lockstep(s)
                return
            if self.continuous:
                self.ccore.on_state(s.name, s.t_s, s.vector)
                # Control once both states of a step are in, whichever topic arrives last.
                period = self.ccore.config.control_period_s
                if self.ccore.synchronized(s.t_s) and s.t_s - self._last_cmd_t >= period - 1e-6:
                    if self._last_cmd_t < -1e17 and (
                        self.cmd_pub.get_subscription_count() < self.min_cmd_subscribers
                    ):
                        return  # the sim holds at t0 and republishes the states: retry then
                    self._control(s.t_s)
                return
            with self._lock:
                self.core.on_state(s.name, s.t_s, s.vector)
            if self._requested:
                self._maybe_plan()
            if self.core.phase == "executing":
                self._tick(s.t_s)

        def _on_state_lockstep(self, s) -> None:
            """Lockstep: act once per sim time, on both states of that time, then ack it."""
            self._state_t[s.name] = s.t_s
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
            out = self.cmd_pub if self.continuous else self.schedule_pub
            if out.get_subscription_count() < 1 or self.ack_pub.get_subscription_count() < 1:
                # Discovery is per topic: a command sent before the sim's subscription matched
                # would be lost while its ack arrived. Wait; the sim offers these states again.
                return
            if self.continuous:
                if t - self._last_cmd_t >= self.ccore.config.control_period_s - 1e-6:
                    self._control(t)
                self._ack(t)
                return
            if self._requested:
                self._maybe_plan()
            if self.core.phase == "executing":
                self._tick(t)
            if self.core.phase not in ("waiting", "planning"):
                self._ack(t)  # while planning, the plan worker acks once the schedule is out

        def _on_start(self, _req, resp):
            self._requested = True
            started = self._maybe_plan()
            resp.success = started or self.core.phase != "waiting"
            resp.message = f"phase: {self.core.phase}"
            return resp

        def _maybe_plan(self) -> bool:
            with self._lock:
                start = self.core.start_planning()
            if start is None:
                return False
            t0, states0 = start
            self.get_logger().info(f"planning {self.core.method} from t={t0:.1f}s")
            threading.Thread(target=self._plan_worker, args=(t0, states0), daemon=True).start()
            return True

        def _plan_worker(self, t0: float, states0) -> None:
            from formation_guidance.errors import FormationError

            try:
                plan = self.core.compute_plan(t0, states0)
            except FormationError as exc:
                with self._lock:
                    self.core.plan_failed(str(exc))
                self.get_logger().error(f"planning failed: {exc}")
                if self.lockstep:
                    self._ack(t0)  # answered: the sim coasts on, the failure is on diagnostics
                return
            burns = [
                convert.ScheduledBurn(b.t_start_s, b.duration_s, b.accel_eci_mps2)
                for b in plan.burns
            ]
            self.schedule_pub.publish(
                convert.schedule_from_burns(self.core.deputy, plan.t0_s, burns)
            )
            with self._lock:
                self.core.plan_ready(plan)
            if self.lockstep:
                self._ack(t0)  # the sim waits at t0 for this plan
            ev = plan.predicted
            self.get_logger().info(
                f"plan published: {len(burns)} burns, dv={ev.dv_total_mps:.5f} m/s, "
                f"predicted Ex={ev.Ex_m:.4f} m"
            )

        def _control(self, now: float) -> None:
            out = self.ccore.step(now)
            self.cmd_pub.publish(convert.accel_cmd_from_vector(now, out.accel_eci_mps2))
            self._last_cmd_t = now
            self.diag_pub.publish(
                convert.diagnostics_from_status(
                    now, self.status_name, out.level, out.message, out.values
                )
            )
            if out.holding:
                self.get_logger().warn(out.message, throttle_duration_sec=5.0)

        def _on_clock(self, msg) -> None:
            now = convert.seconds_from_clock(msg)
            if self.lockstep:
                return  # lockstep acts on states only: the sim waits for them to be answered
            if self.continuous:
                # States stop arriving or go stale: command zero thrust and say why (not at
                # start-up, where /clock may come a moment before the first states).
                if self._clock_t0 is None:
                    self._clock_t0 = now
                since = now - max(self._last_cmd_t, self._clock_t0)
                if since > self.ccore.config.stale_after_s:
                    self._control(now)
                return
            self._tick(now)

        def _tick(self, now: float) -> None:
            with self._lock:
                status, cancel = self.core.on_time(now)
            if cancel:
                self.schedule_pub.publish(convert.schedule_from_burns(self.core.deputy, now, []))
                self.get_logger().error(status.message)
            done = status.message == "complete"
            if now - self._last_report >= 10.0 or cancel or (done and not self._reported_done):
                self._reported_done = self._reported_done or done
                self.diag_pub.publish(
                    convert.diagnostics_from_status(
                        now, self.status_name, status.level, status.message, status.values
                    )
                )
                self._last_report = now

    return GuidanceNode()


def main(args: list[str] | None = None) -> None:
    raise SystemExit(run_node(_make_node, args))


if __name__ == "__main__":
    main()
