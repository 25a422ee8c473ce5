"""A mission of reconfigurations flown as one flight (no ROS): the CanX-4&5 sequence of
Eyer & Damaren 2009, Section 1 (1000 m ATO -> 500 m ATO -> 50 m PCO -> 100 m PCO), each
formation held (coasted) for some orbits before the next reconfiguration.

One Simulator core carries the truth through the whole campaign; each reconfiguration is the
built-in scenario that defines it (its target, method, window and tolerances), planned by the
same GuidanceExecutive the guidance node runs, from the states the sim reached, and judged at
its t_f by that executive. The sim and the executive alternate step by step, as the nodes do
in lockstep. The scenario format holds one reconfiguration per scenario; a campaign is the
sequence of those scenarios (issue 16 item 7), given here as ``CANX45_CAMPAIGN``.
"""

from __future__ import annotations

import math
import resource
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from formation_guidance.impulsive_executive import GuidanceExecutive
from formation_guidance.scenario import load_scenario
from formation_sim.simulator import SimSettings, Simulator

# (scenario of the reconfiguration, orbits coasted in the formation before it)
CANX45_CAMPAIGN: tuple[tuple[str, float], ...] = (
    ("canx45_ato1000_ato500", 50.0),
    ("canx45_ato500_pco50", 50.0),
    ("canx45_pco50_pco100", 50.0),
)
FINAL_COAST_PERIODS = 50.0  # orbits in the last formation (100 m PCO) after the last reconfig

# Called after every sim step with (t_s, states (1 + N, 6), what: "coast" | scenario name).
StepHook = Callable[[float, NDArray, str], None]


@dataclass
class PhaseResult:
    """One reconfiguration: its plan window, achieved errors at t_f and resources used."""

    scenario: str
    t0_s: float
    t_final_s: float
    dv_planned_mps: float
    dv_used_mps: float
    pos_err_m: float  # |achieved - target| at t_f (Ex)
    vel_err_mps: float  # (Ev)
    met: bool
    rss_kib: int  # process max RSS at the end of the phase
    wall_s: float


@dataclass
class CampaignResult:
    phases: list[PhaseResult] = field(default_factory=list)
    steps: int = 0
    t_end_s: float = 0.0
    rss_kib_after_warmup: int = 0  # max RSS after the first coast and reconfiguration
    rss_kib_end: int = 0

    @property
    def all_met(self) -> bool:
        return bool(self.phases) and all(p.met for p in self.phases)

    @property
    def memory_growth(self) -> float:
        """Relative growth of max RSS from after warm-up to the end."""
        return self.rss_kib_end / self.rss_kib_after_warmup - 1.0


def max_rss_kib() -> int:
    """This process's peak resident set size (KiB, Linux ru_maxrss)."""
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


def _orbit_period_s(states: NDArray, mu: float) -> float:
    """Osculating period of the chief (row 0) from its ECI state (vis-viva)."""
    r, v = np.linalg.norm(states[0, :3]), np.linalg.norm(states[0, 3:])
    a = 1.0 / (2.0 / r - v * v / mu)
    return 2.0 * math.pi * math.sqrt(a**3 / mu)


def _advance(sim: Simulator, t_to: float, step_s: float, what: str, hook: StepHook | None,
             executive: GuidanceExecutive | None = None) -> int:  # fmt: skip
    """Step the sim to exactly t_to (last step shortened), feeding the executive each step."""
    n = 0
    while sim.t_s < t_to - 1e-9:
        sim.step(min(step_s, t_to - sim.t_s))
        n += 1
        if executive is not None:
            executive.on_clock(sim.t_s)
            for k, name in enumerate((executive.spec.chief, executive.spec.deputy)):
                executive.on_state(name, sim.t_s, sim.states[k])
            if executive.check():
                sim.set_schedule(executive.deputy, [])  # bad states: hold zero thrust
        if hook is not None:
            hook(sim.t_s, sim.states, what)
    return n


def fly_campaign(
    campaign: Sequence[tuple[str, float]] = CANX45_CAMPAIGN,
    final_coast_periods: float = FINAL_COAST_PERIODS,
    step_s: float = 60.0,
    hook: StepHook | None = None,
) -> CampaignResult:
    """Fly every reconfiguration of ``campaign`` in turn from the first scenario's initial
    formation, coasting the given orbits before each and ``final_coast_periods`` after the
    last; ``hook`` sees every step (a bag writer, a monitor)."""
    first = load_scenario(campaign[0][0])
    sim = Simulator(first, SimSettings(step_s=step_s, cmd_timeout_s=2 * step_s))
    deputy = first.deputies[0].name
    mu = first.gravity.mu
    out = CampaignResult()
    if hook is not None:
        hook(sim.t_s, sim.states, "coast")
    for k, (name, coast_periods) in enumerate(campaign):
        wall0 = time.perf_counter()
        t_coast = sim.t_s + coast_periods * _orbit_period_s(sim.states, mu)
        out.steps += _advance(sim, t_coast, step_s, "coast", hook)
        spec = load_scenario(name).guidance_spec(deputy)
        ex = GuidanceExecutive(spec)
        ex.on_clock(sim.t_s)
        ex.on_state(spec.chief, sim.t_s, sim.states[0])
        ex.on_state(deputy, sim.t_s, sim.states[1])
        decision = ex.request_start()
        if not decision.accepted:
            raise RuntimeError(f"{name}: start refused: {decision.message}")
        plan = ex.compute_plan(decision.t0_s, decision.states0)
        ready = ex.plan_ready(plan)
        if not ready.execute:
            raise RuntimeError(f"{name}: {ready.message}")
        dv0 = sim.ledgers[deputy].dv_used_mps
        sim.set_schedule(deputy, plan.burns)
        out.steps += _advance(sim, plan.t_final_s, step_s, name, hook, ex)
        sim.set_schedule(deputy, [])
        a = ex.achieved
        out.phases.append(
            PhaseResult(
                scenario=name,
                t0_s=plan.t0_s,
                t_final_s=plan.t_final_s,
                dv_planned_mps=plan.predicted.dv_total_mps,
                dv_used_mps=sim.ledgers[deputy].dv_used_mps - dv0,
                pos_err_m=float(a.get("achieved_Ex_m", math.nan)),
                vel_err_mps=float(a.get("achieved_Ev_mps", math.nan)),
                met=ex.phase == "complete" and bool(a.get("constraints_met")),
                rss_kib=max_rss_kib(),
                wall_s=time.perf_counter() - wall0,
            )
        )
        if k == 0:
            out.rss_kib_after_warmup = max_rss_kib()
    t_coast = sim.t_s + final_coast_periods * _orbit_period_s(sim.states, mu)
    out.steps += _advance(sim, t_coast, step_s, "coast", hook)
    out.t_end_s = sim.t_s
    out.rss_kib_end = max_rss_kib()
    return out
