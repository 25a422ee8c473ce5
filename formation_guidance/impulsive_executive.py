"""Impulsive guidance executive (no ROS): start requests, planning hand-off, burn progress, holds.

The node shell feeds it states (``on_state``), the sim time (``on_clock``) and start requests
(``request_start``); it answers with decisions and a status. The plan (Eyer & Damaren 2009
two-impulse, through ``planning.plan_maneuver``) is computed by ``compute_plan`` in the
caller's worker thread; every other method is quick and meant for the executor thread.

Non-finite or stale states refuse a start, keep a fresh plan from being executed and, during
execution, ask for the schedule to be cancelled so thrust is held at zero; the status says
why. A start request while planning or executing is refused: no replanning mid-plan.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation_guidance.errors import FormationError
from formation_guidance.frames import relative_state
from formation_guidance.gravity import GravityModel
from formation_guidance.guidance_status import GuidanceStatus
from formation_guidance.planning import PLAN_INTEGRATOR, Plan, plan_maneuver
from formation_guidance.problem import GuidanceSpec
from formation_guidance.propagator import propagate
from formation_guidance.state_gate import SAME_TIME_S, StateGate, same_time

# Phases of the executive; while executing, the reported stage is one of the burn stages.
PHASES = ("idle", "planning", "executing", "complete", "failed", "holding")
BURN_STAGES = ("waiting_for_burn", "burning", "coasting")

# plan_maneuver's signature: (spec, chief0, deputy0, t0_s) -> Plan
Planner = Callable[[GuidanceSpec, NDArray, NDArray, float], Plan]


@dataclass(frozen=True)
class StartDecision:
    """Answer to a start request; when accepted, the (t0, states0) to plan from: states0 is
    the (2, 6) ECI [chief, deputy] stack."""

    accepted: bool
    message: str
    t0_s: float = float("nan")
    states0: NDArray | None = None


@dataclass(frozen=True)
class ExecuteDecision:
    """Whether a finished plan is to be published (and so executed by the sim)."""

    execute: bool
    message: str


def plan_epoch_states(
    states: NDArray, t_s: float, lead_s: float, gravity: GravityModel
) -> tuple[float, NDArray]:
    """(t0, states0) to plan from, from ECI states received at t_s, coasted lead_s ahead.

    The adapter between "the latest states on the topics" and plan_maneuver's inputs: with a
    lead, the states are propagated (no thrust: nothing is scheduled while the executive is
    idle) so that a plan computed while the sim runs on still starts in the future.
    """
    states = np.array(states, dtype=float)
    if lead_s <= 0.0:
        return t_s, states
    traj = propagate(states, t_s, t_s + lead_s, gravity, (), PLAN_INTEGRATOR)
    return t_s + lead_s, traj.final


@dataclass
class GuidanceExecutive:
    """Two-impulse guidance of one deputy: start on request, plan, follow the burns, judge.

    ``planner`` is ``plan_maneuver`` (same signature) unless a test substitutes one. The
    states pass ``gate`` (chief, deputy of ``spec``), which the node's lockstep path reads.
    """

    spec: GuidanceSpec
    stale_after_s: float = 60.0
    plan_lead_s: float = 0.0
    planner: Planner = plan_maneuver

    def __post_init__(self) -> None:
        self.phase = "idle"
        self.plan: Plan | None = None
        self.reason = ""
        self.start_pending = False
        self.late = ""  # why the executing plan was late, when allowed to execute late
        self.achieved: dict[str, object] = {}
        self.now_s = -np.inf  # latest sim time seen (clock or state stamp)
        self.gate = StateGate((self.spec.chief, self.spec.deputy), self.stale_after_s)
        self._planning_from_s = float("nan")
        self._pre_final: tuple[float, NDArray] | None = None  # last sync state before t_f

    @property
    def deputy(self) -> str:
        return self.spec.deputy

    @property
    def method(self) -> str:
        return self.spec.method

    @method.setter
    def method(self, method: str) -> None:
        self.spec = dataclasses.replace(self.spec, method=method)

    # -- inputs ---------------------------------------------------------------------------

    def on_clock(self, now_s: float) -> None:
        self.now_s = max(self.now_s, float(now_s))

    def on_state(self, name: str, t_s: float, x: NDArray) -> None:
        if not self.gate.on_state(name, t_s, x):
            return
        self.now_s = max(self.now_s, float(t_s))
        if self.phase == "executing" and self.state_problem() is None:
            self._track_final()

    # -- state checks ---------------------------------------------------------------------

    def state_problem(self) -> str | None:
        """Why the received states cannot be used now (missing, non-finite, stale), or None."""
        return self.gate.problem(self.now_s)

    def synchronized_states(self) -> tuple[float, NDArray] | None:
        """(t, (2, 6) ECI [chief, deputy]) when both states are of the same sim time."""
        return self.gate.synchronized()

    # -- start and planning ---------------------------------------------------------------

    def request_start(self, wait: bool = False) -> StartDecision:
        """A start request (service, parameter or autostart). Refused while planning or
        executing; refused for unusable states, or left pending until they are usable when
        ``wait``. Accepted: phase ``planning``, plan from the returned (t0, states0)."""
        if self.phase == "planning":
            self.start_pending = False
            return StartDecision(False, f"start refused: already planning ({self.method})")
        if self.phase == "executing":
            self.start_pending = False
            return StartDecision(
                False,
                f"start refused: a plan is executing ({self._burn_stage()[1]}); "
                "no replanning until it completes",
            )
        problem = self.state_problem()
        sync = self.synchronized_states() if problem is None else None
        if problem is None and sync is None:
            problem = "chief and deputy states do not share a stamp yet"
        if problem is not None:
            self.start_pending = wait
            return StartDecision(False, f"start {'pending' if wait else 'refused'}: {problem}")
        t_s, stack = sync
        try:
            t0, states0 = plan_epoch_states(stack, t_s, self.plan_lead_s, self.spec.gravity)
        except FormationError as exc:
            self.start_pending = False
            return StartDecision(False, f"start refused: cannot coast to the plan epoch: {exc}")
        self.start_pending = False
        self.phase = "planning"
        self.plan = None
        self.achieved = {}
        self.reason = ""
        self.late = ""
        self._pre_final = None
        self._planning_from_s = t0
        return StartDecision(True, f"planning ({self.method}) from t={t0:.1f}s", t0, states0)

    def start_planning(self) -> tuple[float, NDArray] | None:
        """``request_start`` as (t0, states0) when accepted, else None."""
        d = self.request_start()
        return (d.t0_s, d.states0) if d.accepted else None

    def compute_plan(self, t0_s: float, states0: NDArray) -> Plan:
        """The (slow) planning step from states0 = [chief, deputy] at t0; safe to run in a
        worker thread."""
        return self.planner(self.spec, states0[0], states0[1], t0_s)

    def plan_ready(self, plan: Plan, allow_late: bool = False) -> ExecuteDecision:
        """A finished plan: execute it unless states went bad or its first burn is past.

        ``allow_late`` executes a late plan anyway (replaying recorded states, where sim time
        ran on during planning); the status then says it was late and warns.
        """
        if self.phase != "planning":
            return ExecuteDecision(False, f"plan discarded: phase is {self.phase}")
        problem = self.state_problem()
        if problem is not None:
            self.phase, self.reason = "holding", problem
            return ExecuteDecision(False, f"plan not executed, holding zero thrust: {problem}")
        first = min((b.t_start_s for b in plan.burns), default=plan.t_final_s)
        late = ""
        if self.now_s > first + SAME_TIME_S:
            late = (
                f"plan late: ready at t={self.now_s:.1f}s, its first burn was due at "
                f"t={first:.1f}s"
            )
            if not allow_late:
                self.phase = "failed"
                self.reason = f"{late} (raise plan_lead_s, or let the sim hold for the schedule)"
                return ExecuteDecision(False, self.reason)
        self.plan = plan
        self.phase = "executing"
        self.late = late
        ev = plan.predicted
        msg = (
            f"executing {len(plan.burns)} burns: dv {ev.dv_total_mps:.5f} m/s, "
            f"predicted Ex {ev.Ex_m:.4f} m"
        )
        if late:
            msg += f" ({late}, executed anyway)"
        if not self.spec.meets(ev.err):
            msg += " (predicted outside tolerances)"
        return ExecuteDecision(True, msg)

    def hold(self, why: str) -> bool:
        """Stop on an outside request (a deactivated node, a publisher gone silent): phase
        ``holding`` with ``why``, no start pending, a plan in progress discarded. True when
        a schedule is executing and must be cancelled. A new start request replans."""
        self.start_pending = False
        if self.phase in ("complete", "failed"):
            return False
        executing = self.phase == "executing"
        self.phase, self.reason = "holding", why
        return executing

    def plan_failed(self, why: str) -> None:
        self.phase = "failed"
        self.reason = why

    # -- execution ------------------------------------------------------------------------

    def check(self) -> bool:
        """Whether the burn schedule must be cancelled now (bad states while executing)."""
        if self.phase != "executing":
            return False
        problem = self.state_problem()
        if problem is None:
            return False
        self.phase, self.reason = "holding", problem
        return True

    def on_time(self, now_s: float) -> tuple[GuidanceStatus, bool]:
        """Clock tick: (status, whether the schedule must be cancelled now)."""
        self.on_clock(now_s)
        cancel = self.check()
        return self.status(), cancel

    def _burn_stage(self) -> tuple[str, str, dict[str, object]]:
        """(stage, message, values) of an executing plan at now_s."""
        assert self.plan is not None
        p, now = self.plan, self.now_s
        burns = sorted(p.burns, key=lambda b: b.t_start_s)
        values: dict[str, object] = {"n_burns": len(burns)}
        for k, b in enumerate(burns, start=1):
            end = b.t_start_s + b.duration_s
            if now < b.t_start_s:
                values |= {"burn": k, "next_burn_s": b.t_start_s}
                msg = f"waiting for burn {k} of {len(burns)} at t={b.t_start_s:.1f}s"
                return "waiting_for_burn", msg, values
            if now < end:
                values |= {"burn": k, "burn_end_s": end}
                return "burning", f"burning {k} of {len(burns)} until t={end:.1f}s", values
        return "coasting", f"coasting to t_f={p.t_final_s:.1f}s", values

    def _track_final(self) -> None:
        """Judge the plan from the received states at t_f (Eyer & Damaren 2009 Eq. 7).

        Without a state stamped t_f (sim steps off the plan's grid), the last synchronized
        state before t_f is propagated to t_f with the plan's remaining burns.
        """
        assert self.plan is not None
        sync = self.synchronized_states()
        if sync is None:
            return
        t, pair = sync
        tf = self.plan.t_final_s
        if t < tf - SAME_TIME_S:
            self._pre_final = (t, pair)
            return
        if same_time(t, tf):
            final, how = pair, "received state at t_f"
        elif self._pre_final is not None:
            t_pre, pre = self._pre_final
            burns = self.plan.burns
            final = propagate(pre, t_pre, tf, self.spec.gravity, burns, PLAN_INTEGRATOR).final
            how = f"received state at t={t_pre:.1f}s propagated to t_f"
        else:
            self.phase, self.reason = "failed", f"no state received before t_f={tf:.1f}s"
            return
        rel = relative_state(final[0], final[1], self.spec.gravity)
        err = rel - self.plan.target_lvlh_final
        self.achieved = {
            "achieved_Ex_m": float(np.linalg.norm(err[:3])),
            "achieved_Ev_mps": float(np.linalg.norm(err[3:])),
            **{f"pos_err_{c}_m": float(e) for c, e in zip("xyz", err[:3], strict=True)},
            **{f"vel_err_{c}_mps": float(e) for c, e in zip("xyz", err[3:], strict=True)},
            "constraints_met": self.spec.meets(err),
            "evaluated": how,
        }
        self.phase = "complete"

    # -- status ---------------------------------------------------------------------------

    def status(self) -> GuidanceStatus:
        """Level, message, values and stage at now_s; values["stage"] names the stage too."""
        values: dict[str, object] = {"method": self.method, "t_s": float(self.now_s)}
        if self.plan is not None:
            p = self.plan
            values |= {
                "t0_s": p.t0_s,
                "t_final_s": p.t_final_s,
                "dv_planned_mps": p.predicted.dv_total_mps,
                "predicted_Ex_m": p.predicted.Ex_m,
            }

        def out(level: str, msg: str, stage: str, holding: bool = False, **more) -> GuidanceStatus:
            return GuidanceStatus(level, msg, {"stage": stage, **values, **more}, stage, holding)

        problem = self.state_problem()
        if self.phase == "idle":
            holding = problem is not None and self.gate.missing() is None
            if problem is not None and not holding:
                msg, level = f"idle: {problem}", "ok"
            elif problem is not None:
                msg, level = f"idle, holding zero thrust: {problem}", "warn"
            else:
                msg, level = "idle: waiting for a start request", "ok"
            if self.start_pending:
                msg += " (start pending)"
            return out(level, msg, "idle", holding)
        if self.phase == "planning":
            msg = f"planning ({self.method}) from t={self._planning_from_s:.1f}s"
            more = {"planning_from_s": self._planning_from_s}
            if problem is not None:
                return out("warn", f"{msg}; {problem}", "planning", **more)
            return out("ok", msg, "planning", **more)
        if self.phase == "executing":
            stage, msg, extra = self._burn_stage()
            p = self.plan
            assert p is not None
            frac = (self.now_s - p.t0_s) / max(p.t_final_s - p.t0_s, 1e-9)
            more = {**extra, "progress": min(max(frac, 0.0), 1.0)}
            if self.late:
                return out("warn", f"{msg} ({self.late})", stage, **more)
            return out("ok", msg, stage, **more)
        if self.phase == "complete":
            a = self.achieved
            met = bool(a["constraints_met"])
            msg = (
                f"complete: Ex {a['achieved_Ex_m']:.4f} m, Ev {a['achieved_Ev_mps']:.2e} m/s, "
                f"constraints {'met' if met else 'NOT met'}"
            )
            return out("ok" if met else "warn", msg, "complete", **a)
        if self.phase == "failed":
            return out("error", f"failed: {self.reason}", "failed")
        return out("error", f"holding zero thrust: {self.reason}", "holding", True)
