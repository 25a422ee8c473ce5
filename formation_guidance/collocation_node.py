"""The guidance node's ``collocation`` mode (Lim & Bang 2008): one deputy's share of the
scenario's collocation plan, published as ECI acceleration commands every control period.

A shell beside guidance_node.py (``node_class`` picks it for a ``formation`` method): the
continuous mode's topics, timing and lockstep, with the core's
``collocation_plan.CollocationGuidanceExecutive`` as its executive. Every deputy's node
solves the same deterministic plan from the scenario's initial states at start-up.
"""

from __future__ import annotations

from formation_guidance.collocation_plan import CollocationGuidanceExecutive, plan_collocation
from formation_guidance.errors import FormationError, ParameterError
from formation_guidance.guidance_node import ContinuousGuidanceNode
from formation_guidance.problem import GuidanceSpec
from formation_guidance.relative_orbits import FormationSpec
from msgs_py.node_common import declare


class CollocationGuidanceNode(ContinuousGuidanceNode):
    """Mode ``collocation``: needs a scenario with ``formation_target``; parameter ``deputy``
    picks the deputy whose planned control this node commands."""

    def _declare_problem(self, method: str) -> GuidanceSpec:
        sc = self.scenario
        if sc is None or sc.formation_target is None:
            raise ParameterError(
                f"parameter scenario: method {method} needs a scenario with formation_target"
            )
        deputy = declare(self, "deputy", sc.deputies[0].name, "deputy to guide")
        try:
            d = sc.deputy(deputy)
            self._plans, _ = plan_collocation(sc)
        except FormationError as exc:
            raise ParameterError(f"parameter deputy: {exc}") from None
        plan = next(p for p in self._plans if p.deputy == d.name)
        final = {"r_m": plan.target_lvlh_final[:3], "v_mps": plan.target_lvlh_final[3:]}
        return GuidanceSpec(
            deputy=d.name,
            method=method,
            target=FormationSpec("lvlh", final),  # the planned final state
            thruster=d.thruster,
            gravity=sc.gravity,
            duration_s=sc.t_final_s,
            periods=None,
            pos_tol_m=sc.maneuver.pos_tol_m,
            vel_tol_mps=sc.maneuver.vel_tol_mps,
            options=dict(sc.maneuver.options),
            chief=sc.chief_name,
            name=sc.name,
        )

    def _init_mode(self) -> None:
        period = float(self.spec.options.get("control_period_s", 10.0))
        self.ccore = self.executive = CollocationGuidanceExecutive(
            self._plans, self.spec.deputy, self.spec.chief, self.cfg.stale_after_s, period
        )
        self.min_cmd_subscribers = int(
            declare(
                self,
                "min_cmd_subscribers",
                1,
                "accel_cmd readers before the first (lockstep: the sim's among them)",
            )
        )
        self._last_cmd_t = -1e18
        self._clock_t0: float | None = None
