"""Mission executive (no ROS): a scenario's ``mission`` flown as one flight, one
GuidanceExecutive per reconfiguration (issue 16 item 7; the CanX-4&5 campaign of Eyer &
Damaren 2009, Section 1, is ``canx45_campaign``).

Phase k is planned from the states reached when its coast is over: at the first synchronized
states of sim time t >= t_start_k - PHASE_LEAD_S, coasted (no thrust) to t_start_k, so the
timeline of the scenario holds whatever the sim's step (the sim steps onto no phase time); a
later first state (a step longer than the lead, a hold) plans from that state instead. Each
phase is judged at its t_f by its executive (Eyer & Damaren 2009 Eq. 7), recorded, and the
next phase is armed. One start request (autostart) starts the whole mission; a phase that
fails or holds stops it there, and a new start request (or an activation) replans that
phase: from its epoch while that lies ahead, else from now. A phase whose window ended before
the executive could fly it (a node restarted mid-mission) is reported skipped.

The executive has the GuidanceExecutive interface the guidance node drives (inputs, start,
plan hand-off, check, hold, status): the node runs it in place of the one-phase executive. Its
status carries every finished phase's result as ``phase<k>.*`` values (k from 1).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from numpy.typing import NDArray

from formation_guidance.errors import ScenarioError
from formation_guidance.guidance_status import GuidanceStatus
from formation_guidance.impulsive_executive import (
    ExecuteDecision,
    GuidanceExecutive,
    Planner,
    StartDecision,
)
from formation_guidance.planning import Plan, plan_maneuver
from formation_guidance.problem import GuidanceSpec
from formation_guidance.scenario import Scenario

PHASE_LEAD_S = 600.0  # sim s before a phase's start at which its plan may be made


@dataclass(frozen=True)
class PhaseTask:
    """One phase as guidance sees it: its name, its task and its plan epoch."""

    name: str
    spec: GuidanceSpec
    t_start_s: float

    @property
    def t_final_s(self) -> float:
        """The end of its window when planned at its epoch."""
        return self.t_start_s + float(self.spec.duration_s)


@dataclass(frozen=True)
class PhaseOutcome:
    """A phase judged at its t_f: its plan window, planned delta-v and achieved errors."""

    name: str
    t0_s: float
    t_final_s: float
    dv_planned_mps: float
    pos_err_m: float  # Ex: |achieved - target| position at t_f
    vel_err_mps: float  # Ev
    met: bool
    skipped: bool = False  # its window ended before this executive could fly it

    def values(self, k: int) -> dict[str, object]:
        """The outcome as status values ``phase<k>.*``."""
        p = f"phase{k}."
        return {
            p + "scenario": self.name,
            p + "t0_s": self.t0_s,
            p + "t_final_s": self.t_final_s,
            p + "dv_planned_mps": self.dv_planned_mps,
            p + "achieved_Ex_m": self.pos_err_m,
            p + "achieved_Ev_mps": self.vel_err_mps,
            p + "constraints_met": self.met,
            p + "skipped": self.skipped,
        }


def with_coasts(scenario: Scenario, coast_periods: float) -> dict[str, object]:
    """The mission scenario's document with every coast (the final one too) set to
    ``coast_periods`` chief orbits: the same reconfigurations in a shorter flight."""
    assert scenario.mission is not None
    data = dict(scenario.source)
    mission = dict(data["mission"])
    mission["phases"] = [{**p, "coast_periods": coast_periods} for p in mission["phases"]]
    mission["final_coast_periods"] = coast_periods
    return {**data, "mission": mission, "name": f"{scenario.name}_coast{coast_periods:g}"}


def mission_tasks(scenario: Scenario, deputy: str, method: str | None = None) -> list[PhaseTask]:
    """Every phase of ``scenario.mission`` as the task of ``deputy``; ``method`` overrides
    the phases' methods (a node parameter)."""
    assert scenario.mission is not None
    return [
        PhaseTask(p.name, scenario.phase_spec(k, deputy, method), p.t_start_s)
        for k, p in enumerate(scenario.mission.phases)
    ]


class MissionExecutive:
    """The phases of a mission in turn, each flown by a GuidanceExecutive sharing one state
    gate; the interface of GuidanceExecutive (``spec`` is the current phase's)."""

    def __init__(
        self,
        spec: GuidanceSpec,
        stale_after_s: float = 60.0,
        plan_lead_s: float = 0.0,
        planner: Planner = plan_maneuver,
        *,
        phases: list[PhaseTask],
    ) -> None:
        if not phases:
            raise ScenarioError("mission.phases: must be a non-empty list")
        self.phases = list(phases)
        self.stale_after_s = stale_after_s
        self.plan_lead_s = plan_lead_s
        self.planner = planner
        self.outcomes: list[PhaseOutcome] = []
        self.index = 0
        self._armed = False  # the mission was started (autostart or a request)
        self._restart = False  # an activation or start asks to replan a held or failed phase
        self._held = ""  # why the mission holds while coasting (no phase flying)
        self.current = self._executive(0)
        self.gate = self.current.gate  # one gate for the whole flight
        del spec  # each phase has its own; the node's is the first one's

    def _executive(self, k: int) -> GuidanceExecutive:
        ex = GuidanceExecutive(
            self.phases[k].spec, self.stale_after_s, self.plan_lead_s, self.planner
        )
        if k > 0:
            ex.gate = self.gate
            ex.now_s = self.current.now_s
        return ex

    # -- what the node reads ----------------------------------------------------------------

    @property
    def spec(self) -> GuidanceSpec:
        return self.current.spec

    @property
    def deputy(self) -> str:
        return self.current.deputy

    @property
    def method(self) -> str:
        return self.current.method

    @method.setter
    def method(self, method: str) -> None:
        self.phases = [
            dataclasses.replace(p, spec=dataclasses.replace(p.spec, method=method))
            for p in self.phases
        ]
        self.current.method = method

    @property
    def now_s(self) -> float:
        return self.current.now_s

    @property
    def plan(self) -> Plan | None:
        return self.current.plan

    @property
    def achieved(self) -> dict[str, object]:
        return self.current.achieved

    @property
    def done(self) -> bool:
        """Every phase flown (each complete, whether or not it met its tolerances)."""
        return len(self.outcomes) == len(self.phases)

    @property
    def phase(self) -> str:
        """The executive phase (impulsive_executive.PHASES): the current reconfiguration's;
        ``idle`` while coasting between them, ``complete`` after the last."""
        if self.done:
            return "complete"
        return self.current.phase

    @property
    def start_pending(self) -> bool:
        """A start is to be made now: the mission runs and the current phase is due, or it
        was held or failed and an activation asked to go on."""
        if not self._armed or self.done:
            return False
        phase = self.current.phase
        if phase == "idle":
            return self.current.now_s >= self._phase_start_s() - PHASE_LEAD_S
        return self._restart and phase in ("holding", "failed")

    @start_pending.setter
    def start_pending(self, value: bool) -> None:
        """Arm (an activation with autostart) or disarm the mission."""
        self._armed = self._restart = bool(value)
        if value:
            self._held = ""
        self.current.start_pending = bool(value)

    def _phase_start_s(self) -> float:
        return self.phases[self.index].t_start_s

    # -- inputs -------------------------------------------------------------------------------

    def on_clock(self, now_s: float) -> None:
        self.current.on_clock(now_s)

    def on_state(self, name: str, t_s: float, x: NDArray) -> None:
        self.current.on_state(name, t_s, x)
        if self.current.phase == "complete" and not self.done:
            self._next_phase()
        # A node started late (restarted mid-mission) cannot fly a phase whose window is
        # over: say so and go on with the next (one whose epoch passed is flown from now).
        while (
            not self.done
            and self.current.phase == "idle"
            and self.current.now_s > self.phases[self.index].t_final_s + 1e-6
        ):
            self._skip_phase()

    def state_problem(self) -> str | None:
        return self.current.state_problem()

    def synchronized_states(self) -> tuple[float, NDArray] | None:
        return self.current.synchronized_states()

    # -- phases -------------------------------------------------------------------------------

    def _skip_phase(self) -> None:
        p, nan = self.phases[self.index], math.nan
        self.outcomes.append(PhaseOutcome(p.name, nan, nan, nan, nan, nan, False, True))
        self._advance()

    def _next_phase(self) -> None:
        """The current phase was judged at its t_f: record it and arm the next one."""
        p, a = self.current.plan, self.current.achieved
        assert p is not None
        self.outcomes.append(
            PhaseOutcome(
                name=self.phases[self.index].name,
                t0_s=p.t0_s,
                t_final_s=p.t_final_s,
                dv_planned_mps=p.predicted.dv_total_mps,
                pos_err_m=float(a["achieved_Ex_m"]),
                vel_err_mps=float(a["achieved_Ev_mps"]),
                met=bool(a["constraints_met"]),
            )
        )
        self._advance()

    def _advance(self) -> None:
        if self.done:
            return
        self.index += 1
        self.current = self._executive(self.index)
        self.current.start_pending = self._armed

    # -- start and planning ---------------------------------------------------------------

    def request_start(self, wait: bool = False) -> StartDecision:
        """Start (or restart) the current phase. Before its time: the mission is armed and
        the start left pending (refused without ``wait``). Planned from the synchronized
        states coasted to the phase's start, or from the states themselves when later."""
        if self.done:
            self._armed = False
            return StartDecision(False, "start refused: the mission is complete")
        self._armed, self._held = True, ""
        ex = self.current
        start = self._phase_start_s()
        if ex.phase == "idle" and ex.now_s < start - PHASE_LEAD_S:
            return StartDecision(
                False,
                f"start {'pending' if wait else 'refused'}: phase {self.index + 1} "
                f"({self.phases[self.index].name}) starts at t={start:.1f}s",
            )
        sync = ex.synchronized_states()
        lead = max(start - sync[0], 0.0) if sync is not None else 0.0
        # A restart (after a hold or failure) keeps the epoch while it lies ahead.
        ex.plan_lead_s = self.plan_lead_s + lead
        decision = ex.request_start(wait)
        if decision.accepted:
            self._restart = False  # a later hold (bad states) waits for a new request
        return decision

    def start_planning(self) -> tuple[float, NDArray] | None:
        d = self.request_start()
        return (d.t0_s, d.states0) if d.accepted else None

    def compute_plan(self, t0_s: float, states0: NDArray) -> Plan:
        return self.current.compute_plan(t0_s, states0)

    def plan_ready(self, plan: Plan, allow_late: bool = False) -> ExecuteDecision:
        return self.current.plan_ready(plan, allow_late)

    def plan_failed(self, why: str) -> None:
        self.current.plan_failed(why)

    def hold(self, why: str) -> bool:
        """Stop (deactivated, a publisher lost): a phase flying or planned is held as a
        single manoeuvre is (True: cancel its schedule); while coasting the phase keeps its
        epoch. A start request or an activation goes on from here."""
        self._armed = self._restart = False
        if self.current.phase == "idle":
            self._held = why
            return False
        return self.current.hold(why)

    def check(self) -> bool:
        return self.current.check()

    def on_time(self, now_s: float) -> tuple[GuidanceStatus, bool]:
        self.on_clock(now_s)
        cancel = self.check()
        return self.status(), cancel

    # -- status ---------------------------------------------------------------------------

    def status(self) -> GuidanceStatus:
        """The current phase's status, prefixed with the mission's progress; between phases
        the last result and the next start; every finished phase's result in the values."""
        n = len(self.phases)
        values: dict[str, object] = {
            "mission_phases": n,
            "mission_phases_done": len(self.outcomes),
        }
        for k, o in enumerate(self.outcomes, start=1):
            values |= o.values(k)
        met = sum(o.met for o in self.outcomes)
        skipped = sum(o.skipped for o in self.outcomes)
        if self.done:
            ok = met == n
            msg = (
                f"mission complete: {met} of {n} reconfigurations met their tolerances"
                + (f", {skipped} skipped" if skipped else "")
                + f" ({self._last_result()})"
            )
            vals = {"stage": "complete", "t_s": float(self.now_s), **values}
            return GuidanceStatus("ok" if ok else "warn", msg, vals, "complete", False)
        st = self.current.status()
        head = f"phase {self.index + 1}/{n} ({self.phases[self.index].name})"
        values |= {"mission_phase": self.index + 1, "phase_scenario": self.phases[self.index].name}
        if self.current.phase == "idle" and self._held:
            msg = (
                f"{head}: holding zero thrust: {self._held} (coasting; the phase starts at "
                f"t={self._phase_start_s():.1f}s once started again)"
            )
            vals = {**st.values, **values, "stage": "holding"}
            return GuidanceStatus("warn", msg, vals, "holding", True)
        if self.current.phase == "idle" and (self.outcomes or self._armed):
            last = f"{self._last_result()}; " if self.outcomes else ""
            msg = f"{last}coasting, {head} at t={self._phase_start_s():.1f}s"
            if st.level != "ok":
                msg += f" ({st.message})"
        else:
            msg = f"{head}: {st.message}"
        return dataclasses.replace(st, message=msg, values={**st.values, **values})

    def _last_result(self) -> str:
        o = self.outcomes[-1]
        k = len(self.outcomes)
        if o.skipped:
            return f"phase {k} {o.name}: skipped, its window ended before guidance started"
        return (
            f"phase {k} {o.name}: Ex {o.pos_err_m:.4f} m, Ev {o.vel_err_mps:.2e} m/s, "
            f"constraints {'met' if o.met else 'NOT met'}"
        )
