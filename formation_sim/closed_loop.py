"""Offline closed loop (no ROS): the continuous-guidance executive against the simulator core.

The same ``ContinuousGuidanceExecutive`` the guidance node runs, fed the Simulator's J2-J6
truth states with a zero-order hold of each command over one control period; the guidance
node in lockstep reproduces this run bit for bit (test/integration/test_sim_dds.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation_guidance.continuous_guidance import ContinuousConfig, ContinuousGuidanceExecutive
from formation_guidance.frames import lvlh_from_eci
from formation_guidance.scenario import Scenario
from formation_sim.simulator import SimSettings, Simulator


@dataclass
class ContinuousRun:
    """History of an offline closed-loop run: one row per control step."""

    t_s: NDArray
    accel_eci_mps2: NDArray
    values: list[dict]
    rel_deputy_lvlh: NDArray  # (K, 6) deputy in the chief's LVLH
    rel_desired_lvlh: NDArray  # (K, 6) desired state in the chief's LVLH
    dv_used_mps: float
    states_eci: NDArray | None = None  # (K, 1 + N, 6) true ECI states of every spacecraft

    def series(self, key: str) -> NDArray:
        return np.array([float(v.get(key, np.nan)) for v in self.values])


def fly_continuous(
    scenario: Scenario,
    deputy: str | None = None,
    t_end_s: float | None = None,
    method: str | None = None,
) -> ContinuousRun:
    """Fly the closed loop offline: the Simulator core (J2-J6 truth, zero-order hold of each
    command over one control period) and the same executive the guidance node runs."""
    dep = scenario.deputy(deputy).name
    spec = scenario.guidance_spec(dep, method)  # the scenario's one translation, here
    cfg = ContinuousConfig.from_spec(spec)
    ex = ContinuousGuidanceExecutive(spec, cfg)
    dt = cfg.control_period_s
    sim = Simulator(scenario, SimSettings(step_s=dt, cmd_timeout_s=2 * dt))
    idx = scenario.deputy_index(dep)
    t_end = scenario.t_final_s if t_end_s is None else t_end_s
    ts, us, vals, rel_d, rel_s, xs = [], [], [], [], [], []
    while True:
        s = sim.states
        xs.append(s.copy())
        ex.on_state(scenario.chief_name, sim.t_s, s[0])
        ex.on_state(dep, sim.t_s, s[idx])
        out = ex.step(sim.t_s)
        x_des = ex.desired.state(sim.t_s)
        rel = lvlh_from_eci(
            s[0, :3],
            s[0, 3:],
            np.array([s[idx, :3], x_des[:3]]),
            np.array([s[idx, 3:], x_des[3:]]),
        )
        ts.append(sim.t_s)
        us.append(out.accel_eci_mps2)
        vals.append(out.values)
        rel_d.append(np.concatenate([rel[0][0], rel[1][0]]))
        rel_s.append(np.concatenate([rel[0][1], rel[1][1]]))
        if sim.t_s >= t_end - 1e-9:
            break
        sim.set_command(dep, sim.t_s, out.accel_eci_mps2, "eci")
        sim.step(min(dt, t_end - sim.t_s))
    return ContinuousRun(
        np.array(ts),
        np.array(us),
        vals,
        np.array(rel_d),
        np.array(rel_s),
        sim.ledgers[dep].dv_used_mps,
        np.array(xs),
    )
