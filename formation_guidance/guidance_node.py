"""formation-guidance: the guidance node shell (parameters -> GuidanceExecutive -> topics).

Plans in a worker thread once synchronized chief and deputy states arrive (or on the
``~/start`` std_srvs/Trigger service when autostart is false), publishes the plan as the
deputy's burn schedule (executed by the sim at exact sim times) and reports on /diagnostics.
Methods lyapunov and mean_oe_feedback instead run a control loop on sim time: every
``control_period_s`` of deputy states it publishes /<dep>/accel_cmd (ECI) and a status with
V, its terms and the error states; with stale or non-finite states it commands zero.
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
            self.scenario = load_scenario(declare(self, "scenario", "canx45_ato1000_ato500"))
            deputy = declare(self, "deputy", self.scenario.deputies[0].name, "deputy to guide")
            method = declare(self, "method", self.scenario.maneuver.method, "stm | stm_corrected")
            self.autostart = bool(declare(self, "autostart", True, "plan on first states"))
            stale = float(declare(self, "stale_after_s", 60.0, "sim s before a state is stale"))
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
                self.ccore = ContinuousGuidanceExecutive(self.scenario, deputy, cfg)
                self._last_cmd_t = -1e18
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
            clk = table[topics.CLOCK]
            self.create_subscription(
                clk.msg_class, clk.name, self._on_clock, topics.rclpy_qos(clk.qos)
            )
            self.create_service(Trigger, "~/start", self._on_start)
            self._requested = self.autostart
            self._last_report = -1e18
            self._reported_done = False
            self._lock = threading.Lock()

        def _on_state(self, msg) -> None:
            s = convert.state_from_odometry(msg)
            if self.continuous:
                self.ccore.on_state(s.name, s.t_s, s.vector)
                period = self.ccore.config.control_period_s
                if s.name == self.core.deputy and s.t_s - self._last_cmd_t >= period - 1e-6:
                    self._control(s.t_s)
                return
            with self._lock:
                self.core.on_state(s.name, s.t_s, s.vector)
            if self._requested:
                self._maybe_plan()
            if self.core.phase == "executing":
                self._tick(s.t_s)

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
            if self.continuous:
                # States stop arriving or go stale: command zero thrust and say why.
                if now - self._last_cmd_t > self.ccore.config.stale_after_s:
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
