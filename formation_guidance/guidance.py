"""Guidance executive (no ROS): when to plan, what the plan is doing, when to hold.

The node shell feeds it states and the time; it answers with a status and actions. Non-finite
or stale states before planning prevent the plan; during execution they cancel the schedule,
so thrust is held at zero, and the status says why.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from formation_guidance.planning import Plan, plan_maneuver, relative_state
from formation_guidance.scenario import Scenario


@dataclass(frozen=True)
class GuidanceStatus:
    """What to report: level (ok, warn, error, stale), message and key values."""

    level: str
    message: str
    values: dict[str, object] = field(default_factory=dict)


@dataclass
class GuidanceExecutive:
    """Two-impulse guidance of one deputy: wait for states, plan once, follow execution."""

    scenario: Scenario
    deputy: str
    method: str
    stale_after_s: float = 60.0

    def __post_init__(self) -> None:
        self.phase = "waiting"  # waiting -> planning -> executing -> complete | holding
        self.plan: Plan | None = None
        self.reason = ""
        self._states: dict[str, tuple[float, NDArray]] = {}
        self._names = (self.scenario.chief_name, self.deputy)
        self.achieved: dict[str, object] = {}

    def on_state(self, name: str, t_s: float, x: NDArray) -> None:
        if name in self._names:
            self._states[name] = (t_s, np.asarray(x, dtype=float))

    def synchronized_states(self) -> tuple[float, NDArray] | None:
        """(t, (1 + N, 6) ECI stack) when chief and deputy states share a stamp, else None."""
        if not all(n in self._states for n in self._names):
            return None
        tc, xc = self._states[self._names[0]]
        td, xd = self._states[self._names[1]]
        if tc != td:
            return None
        stack = np.zeros((1 + len(self.scenario.deputies), 6))
        stack[0] = xc
        stack[self.scenario.deputy_index(self.deputy)] = xd
        return tc, stack

    def _bad_state(self, now_s: float) -> str | None:
        for n in self._names:
            if n not in self._states:
                continue
            t, x = self._states[n]
            if not np.all(np.isfinite(x)):
                return f"state of {n} is not finite"
            if now_s - t > self.stale_after_s:
                return f"state of {n} is stale ({now_s - t:.1f}s old)"
        return None

    def start_planning(self) -> tuple[float, NDArray] | None:
        """Move to ``planning`` if states allow; returns (t0, states0) to plan from."""
        if self.phase != "waiting":
            return None
        sync = self.synchronized_states()
        if sync is None:
            return None
        t0, states = sync
        if not np.all(np.isfinite(states)):
            self.reason = "states are not finite: not planning"
            return None
        self.phase = "planning"
        return t0, states

    def compute_plan(self, t0_s: float, states0: NDArray) -> Plan:
        """The (slow) planning step; safe to run in a worker thread."""
        return plan_maneuver(
            self.scenario, self.deputy, states0=states0, t0_s=t0_s, method=self.method
        )

    def plan_ready(self, plan: Plan) -> None:
        self.plan = plan
        self.phase = "executing"

    def plan_failed(self, why: str) -> None:
        self.phase = "failed"
        self.reason = why

    def on_time(self, now_s: float) -> tuple[GuidanceStatus, bool]:
        """Status at sim time now, and whether the burn schedule must be cancelled now."""
        bad = self._bad_state(now_s)
        if bad and self.phase in ("executing", "waiting", "planning"):
            cancel = self.phase == "executing"
            if cancel:
                self.phase = "holding"
            self.reason = bad
            return GuidanceStatus(
                "error" if cancel else "warn", f"holding zero thrust: {bad}"
            ), cancel
        if self.phase == "holding":
            return GuidanceStatus("error", f"holding zero thrust: {self.reason}"), False
        if self.phase == "failed":
            return GuidanceStatus("error", f"planning failed: {self.reason}"), False
        if self.phase in ("waiting", "planning"):
            return GuidanceStatus("ok", self.reason or f"{self.phase} ({self.method})"), False
        assert self.plan is not None
        p = self.plan
        values: dict[str, object] = {
            "method": p.method,
            "t_final_s": p.t_final_s,
            "dv_planned_mps": p.predicted.dv_total_mps,
            "predicted_Ex_m": p.predicted.Ex_m,
        }
        if self.phase == "executing" and now_s >= p.t_final_s - 1e-6:
            sync = self.synchronized_states()
            if sync is not None and sync[0] >= p.t_final_s - 1e-6:
                self._finish(sync[1])
        if self.phase == "complete":
            values.update(self.achieved)
            met = self.achieved["constraints_met"]
            return GuidanceStatus("ok" if met else "warn", "complete", values), False
        frac = (now_s - p.t0_s) / max(p.t_final_s - p.t0_s, 1e-9)
        values["progress"] = min(max(frac, 0.0), 1.0)
        return GuidanceStatus("ok", "executing", values), False

    def _finish(self, states: NDArray) -> None:
        assert self.plan is not None
        idx = self.scenario.deputy_index(self.deputy)
        rel = relative_state(states[0], states[idx], self.scenario.gravity)
        err = rel - self.plan.target_lvlh_final
        m = self.scenario.maneuver
        self.achieved = {
            "achieved_Ex_m": float(np.linalg.norm(err[:3])),
            "achieved_Ev_mps": float(np.linalg.norm(err[3:])),
            **{f"pos_err_{c}_m": float(e) for c, e in zip("xyz", err[:3], strict=True)},
            **{f"vel_err_{c}_mps": float(e) for c, e in zip("xyz", err[3:], strict=True)},
            "constraints_met": bool(
                np.all(np.abs(err[:3]) <= m.pos_tol_m) and np.all(np.abs(err[3:]) <= m.vel_tol_mps)
            ),
        }
        self.phase = "complete"
