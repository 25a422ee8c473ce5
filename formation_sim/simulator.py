"""The simulator core (no ROS): steps the truth model and applies deputies' commands.

Two command paths per deputy: scheduled burns, executed exactly at their sim times, and a
continuous acceleration command held constant (zero-order hold) over a step, saturated by
magnitude at the thruster's accel_max_mps2 and zeroed once older than the command timeout.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from formation_guidance.frames import dcm_lvlh_eci
from formation_guidance.scenario import Scenario
from formation_sim.propagator import Burn, IntegratorSettings, propagate

SIM_INTEGRATOR = IntegratorSettings(method="dop853", rtol=1e-12, atol=1e-6)


@dataclass(frozen=True)
class SimSettings:
    """Sim stepping: step (s of sim time), command timeout (s), integrator."""

    step_s: float = 10.0
    cmd_timeout_s: float = 20.0
    integrator: IntegratorSettings = SIM_INTEGRATOR


@dataclass
class _Command:
    t_s: float
    accel_eci_mps2: NDArray


@dataclass
class DeputyLedger:
    """What a deputy has done: delta-v used (m/s) and commands rejected."""

    dv_used_mps: float = 0.0
    saturated: int = 0
    stale: int = 0
    late_burns: int = 0


@dataclass
class Simulator:
    """Chief and deputies of a scenario, advanced step by step from t = 0."""

    scenario: Scenario
    settings: SimSettings = field(default_factory=SimSettings)

    def __post_init__(self) -> None:
        self.t_s = 0.0
        self.states = self.scenario.initial_states()
        self.names = self.scenario.spacecraft_names
        self.schedules: dict[int, list[Burn]] = {}
        self.commands: dict[int, _Command] = {}
        self.ledgers = {d.name: DeputyLedger() for d in self.scenario.deputies}
        self._accel_max = {
            self.scenario.deputy_index(d.name): d.thruster.accel_max_mps2
            for d in self.scenario.deputies
        }

    def set_schedule(self, deputy: str, burns: list[tuple[float, float, NDArray]]) -> int:
        """Replace a deputy's scheduled burns (t_start, duration, accel ECI). Returns how many
        burn-seconds already lay in the past and are dropped (counted as late)."""
        idx = self.scenario.deputy_index(deputy)
        kept = []
        late = 0
        for t0, dur, acc in burns:
            acc = self._saturate(idx, np.asarray(acc, dtype=float))
            t1 = t0 + dur
            if t1 <= self.t_s:
                late += 1
                continue
            if t0 < self.t_s:
                late += 1
                t0 = self.t_s
            kept.append(Burn(idx, float(t0), float(t1 - t0), tuple(acc)))
        self.ledgers[deputy].late_burns += late
        self.schedules[idx] = kept
        return late

    def set_command(self, deputy: str, t_s: float, accel: NDArray, frame: str) -> None:
        """Latest continuous acceleration command, in ECI or the chief's LVLH frame."""
        idx = self.scenario.deputy_index(deputy)
        a = np.asarray(accel, dtype=float)
        if frame != "eci":
            c = self.states[0]
            a = dcm_lvlh_eci(c[:3], c[3:]).T @ a
        self.commands[idx] = _Command(float(t_s), self._saturate(idx, a))

    def _saturate(self, idx: int, a: NDArray) -> NDArray:
        limit = self._accel_max[idx]
        mag = float(np.linalg.norm(a))
        if mag > limit:
            self.ledgers[self.names[idx]].saturated += 1
            return a * (limit / mag)
        return a

    def burns_for(self, t0: float, t1: float) -> list[Burn]:
        """Every burn segment active within [t0, t1]: scheduled ones and held commands."""
        out: list[Burn] = []
        for sched in self.schedules.values():
            for b in sched:
                lo, hi = max(b.t_start_s, t0), min(b.t_end_s, t1)
                if hi > lo:
                    out.append(Burn(b.index, lo, hi - lo, b.accel_eci_mps2))
        for idx, cmd in self.commands.items():
            if t0 - cmd.t_s > self.settings.cmd_timeout_s:
                self.ledgers[self.names[idx]].stale += 1
                continue
            if np.any(cmd.accel_eci_mps2 != 0.0):
                out.append(Burn(idx, t0, t1 - t0, tuple(cmd.accel_eci_mps2)))
        return out

    def step(self, dt_s: float | None = None) -> NDArray:
        """Advance by one step (default settings.step_s); returns the new (1 + N, 6) states."""
        dt = self.settings.step_s if dt_s is None else dt_s
        t1 = self.t_s + dt
        burns = self.burns_for(self.t_s, t1)
        traj = propagate(
            self.states, self.t_s, t1, self.scenario.gravity, burns, self.settings.integrator
        )
        for b in burns:
            self.ledgers[self.names[b.index]].dv_used_mps += b.dv_mps
        self.states = traj.final
        self.t_s = t1
        return self.states
