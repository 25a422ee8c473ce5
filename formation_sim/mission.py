"""A mission flown in one process (no ROS): the sim core and the guidance node's mission
executive (formation_guidance/mission.py) alternating step by step, as the nodes do in
lockstep over DDS (formation_sim/mission_dds.py flies the same scenario with the real nodes).

The CanX-4&5 campaign of Eyer & Damaren 2009, Section 1 (1000 m ATO -> 500 m ATO -> 50 m PCO
-> 100 m PCO, each formation held for 50 orbits) is the built-in scenario
``canx45_campaign``; ``with_coasts`` shortens its coasts.
"""

from __future__ import annotations

import resource
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from numpy.typing import NDArray

from formation_guidance.impulsive_executive import Planner
from formation_guidance.mission import MissionExecutive, PhaseOutcome, mission_tasks
from formation_guidance.planning import plan_maneuver
from formation_guidance.scenario import Scenario
from formation_sim.simulator import SimSettings, Simulator

CAMPAIGN = "canx45_campaign"

# Called after every sim step with (t_s, states (1 + N, 6), what: "coast" | scenario name).
StepHook = Callable[[float, NDArray, str], None]


@dataclass
class PhaseResult:
    """One reconfiguration: the executive's outcome, the delta-v the sim delivered for it and
    resources at its end."""

    outcome: PhaseOutcome
    dv_used_mps: float
    rss_kib: int  # process max RSS at the end of the phase
    wall_s: float  # from the end of the previous phase (its coast included)

    @property
    def met(self) -> bool:
        return self.outcome.met


@dataclass
class CampaignResult:
    phases: list[PhaseResult] = field(default_factory=list)
    n_phases: int = 0  # phases in the mission
    steps: int = 0
    t_end_s: float = 0.0
    rss_kib_after_warmup: int = 0  # max RSS after the first reconfiguration
    rss_kib_end: int = 0

    @property
    def all_met(self) -> bool:
        return len(self.phases) == self.n_phases > 0 and all(p.met for p in self.phases)

    @property
    def memory_growth(self) -> float:
        """Relative growth of max RSS from after warm-up to the end."""
        return self.rss_kib_end / self.rss_kib_after_warmup - 1.0


def max_rss_kib() -> int:
    """This process's peak resident set size (KiB, Linux ru_maxrss)."""
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


def fly_mission(
    scenario: Scenario,
    step_s: float = 60.0,
    hook: StepHook | None = None,
    planner: Planner = plan_maneuver,
) -> CampaignResult:
    """Fly ``scenario.mission`` from the scenario's initial states to its end: each step the
    executive takes the states (as the guidance node in lockstep), starts a phase when due
    and plans it (``planner``, a test may substitute one), the sim executes the schedule;
    ``hook`` sees every step (a bag writer). RuntimeError when a phase cannot be executed."""
    if scenario.mission is None:
        raise ValueError(f"scenario '{scenario.name}' has no mission")
    sim = Simulator(scenario, SimSettings(step_s=step_s, cmd_timeout_s=2 * step_s))
    deputy = scenario.deputies[0].name
    tasks = mission_tasks(scenario, deputy)
    ex = MissionExecutive(tasks[0].spec, planner=planner, phases=tasks)
    ex.start_pending = True  # autostart, as the node
    out = CampaignResult(n_phases=len(tasks))
    t_end = scenario.t_final_s
    dv0, wall0 = 0.0, time.perf_counter()
    if hook is not None:
        hook(sim.t_s, sim.states, "coast")
    while True:
        ex.on_clock(sim.t_s)
        for k, name in enumerate((scenario.chief_name, deputy)):
            ex.on_state(name, sim.t_s, sim.states[k])
        if len(ex.outcomes) > len(out.phases):  # a phase reached t_f with these states
            used = sim.ledgers[deputy].dv_used_mps
            out.phases.append(
                PhaseResult(
                    ex.outcomes[-1], used - dv0, max_rss_kib(), time.perf_counter() - wall0
                )
            )
            dv0, wall0 = used, time.perf_counter()
            if len(out.phases) == 1:
                out.rss_kib_after_warmup = max_rss_kib()
        if ex.start_pending:
            decision = ex.request_start(wait=True)
            if decision.accepted:
                plan = ex.compute_plan(decision.t0_s, decision.states0)
                ready = ex.plan_ready(plan)
                if not ready.execute:
                    raise RuntimeError(f"{ex.phases[ex.index].name}: {ready.message}")
                sim.set_schedule(deputy, plan.burns)
        if ex.check():
            sim.set_schedule(deputy, [])  # bad states: hold zero thrust
        if sim.t_s >= t_end - 1e-9:
            break
        sim.step(min(step_s, t_end - sim.t_s))
        out.steps += 1
        if hook is not None:
            what = ex.phases[ex.index].name if ex.phase == "executing" else "coast"
            hook(sim.t_s, sim.states, what)
    out.t_end_s = sim.t_s
    out.rss_kib_end = max_rss_kib()
    return out
