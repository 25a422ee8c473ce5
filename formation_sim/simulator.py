"""The simulator core (no ROS): steps the truth model and applies deputies' commands.

Two command paths per deputy: scheduled burns, executed exactly at their sim times (the
propagator splits its integration at every burn on/off time, inside a step too), and a
continuous acceleration command held constant (zero-order hold) from its stamp (or the step
start, if older), saturated by magnitude and cut to zero exactly ``cmd_timeout_s`` after its
stamp unless a newer command replaces it.

Thruster and mass (scenario ``thruster``): without ``mass_kg`` the limit is accel_max_mps2.
With ``mass_kg`` (wet mass at t = 0) the thruster's force limit is F_max = accel_max_mps2 *
mass_kg, so the acceleration limit F_max / m grows as propellant is used; with ``isp_s`` too,
the mass is depleted. Commands are accelerations and are delivered as commanded (thrust
F = m a). Over a piece of constant acceleration a and length dt, dm/dt = -m |a| / (Isp g0)
integrates exactly to m1 = m0 exp(-|a| dt / (Isp g0)) (Tsiolkovsky), so the mass bookkeeping
has no step error. The approximation: the saturation limit F_max / m is taken at the mass
when the command or schedule arrives and held, i.e. piecewise constant per control step;
as m only decreases this is conservative, by a relative exp(|a| dt / (Isp g0)) - 1 (about
1e-7 for 5 mN on 6 kg at Isp 100 s over 10 s). There is no dry mass: propellant never
runs out.

Delta-v budget (scenario ``thruster.dv_budget_mps``, or ``SimSettings.dv_budget_mps`` for
every deputy): whatever is commanded or scheduled, the delivered delta-v (sum of |a| dt)
never exceeds it; the burn that would cross it is cut where the budget is spent and later
ones are dropped, each cut counted in the ledger (``budget_clipped``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from formation_guidance.errors import FormationError, PropagationError
from formation_guidance.frames import dcm_lvlh_eci
from formation_guidance.propagator import TAYLOR_INTEGRATOR, Burn, IntegratorSettings, propagate
from formation_guidance.scenario import Scenario

SIM_INTEGRATOR = IntegratorSettings(method="dop853", rtol=1e-12, atol=1e-6)
# The sim node's ``integrator`` parameter: the numpy DOP853 above (the default and the
# reference the golden bags were flown with), or the compiled Taylor kernel (heyoka, extra
# ``fast``; formation_guidance/taylor_kernel.py) at the tolerance `formation simulate
# --integrator taylor` uses: ~5x cheaper per 10 s step, within 1e-7 m of DOP853 over 1000
# steps (test_simulator).
SIM_INTEGRATORS = {
    "dop853": SIM_INTEGRATOR,
    "taylor": TAYLOR_INTEGRATOR,
}
G0_MPS2 = 9.80665  # standard gravity, defines Isp in seconds


@dataclass(frozen=True)
class SimSettings:
    """Sim stepping: step (s of sim time), command timeout (s), integrator."""

    step_s: float = 10.0
    cmd_timeout_s: float = 20.0
    integrator: IntegratorSettings = SIM_INTEGRATOR
    dv_budget_mps: float | None = None  # every deputy's budget (m/s); None: the scenario's


@dataclass
class _Command:
    t_s: float
    accel_eci_mps2: NDArray
    expired: bool = False


@dataclass
class DeputyLedger:
    """What a deputy has done: delta-v used (m/s), mass (kg, nan when not modelled),
    commands saturated, commands that timed out, scheduled burns that came too late."""

    dv_used_mps: float = 0.0
    mass_kg: float = math.nan
    propellant_used_kg: float = 0.0
    saturated: int = 0
    stale: int = 0
    late_burns: int = 0
    budget_clipped: int = 0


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
        self.ledgers = {
            d.name: DeputyLedger(
                mass_kg=math.nan if d.thruster.mass_kg is None else d.thruster.mass_kg
            )
            for d in self.scenario.deputies
        }
        self._thrusters = {
            self.scenario.deputy_index(d.name): d.thruster for d in self.scenario.deputies
        }

    def dv_budget(self, idx: int) -> float:
        """Delta-v budget (m/s) of deputy ``idx``: the settings', else the scenario's, else inf."""
        if self.settings.dv_budget_mps is not None:
            return self.settings.dv_budget_mps
        budget = self._thrusters[idx].dv_budget_mps
        return math.inf if budget is None else budget

    def _within_budget(self, burns: list[Burn]) -> list[Burn]:
        """The burns as delivered: each deputy's, in time order, cut where its budget is spent."""
        out: list[Burn] = []
        spent = {idx: self.ledgers[self.names[idx]].dv_used_mps for idx in self._thrusters}
        for b in sorted(burns, key=lambda b: (b.index, b.t_start_s)):
            left = self.dv_budget(b.index) - spent[b.index]
            if b.dv_mps <= left:
                out.append(b)
                spent[b.index] += b.dv_mps
                continue
            self.ledgers[self.names[b.index]].budget_clipped += 1
            if left > 0.0:
                part = b.within(b.t_start_s, b.t_start_s + left / (b.dv_mps / b.duration_s))
                if part is not None:
                    out.append(part)
                    spent[b.index] += part.dv_mps
        return out

    def accel_limit(self, idx: int) -> float:
        """Acceleration limit (m/s^2) of deputy ``idx`` now: F_max / m with a mass model."""
        th = self._thrusters[idx]
        if th.mass_kg is None:
            return th.accel_max_mps2
        return th.accel_max_mps2 * th.mass_kg / self.ledgers[self.names[idx]].mass_kg

    def set_schedule(self, deputy: str, burns: Sequence[Burn]) -> int:
        """Replace a deputy's scheduled burns (their ``index`` is ignored: they are the
        deputy's). Returns how many burns already lay (partly) in the past: those parts are
        dropped and counted as late."""
        idx = self.scenario.deputy_index(deputy)
        kept = []
        late = 0
        for b in burns:
            acc = self._saturate(idx, np.asarray(b.accel_eci_mps2, dtype=float))
            b = dataclasses.replace(b, index=idx, accel_eci_mps2=acc)
            if b.t_end_s <= self.t_s:
                late += 1
                continue
            if b.t_start_s < self.t_s:
                late += 1
                b = b.within(self.t_s, b.t_end_s)
            kept.append(b)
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
        """``a`` cut to the acceleration limit along its direction; an infinite component
        saturates along its own sign (not to NaN); NaN is refused (FormationError)."""
        limit = self.accel_limit(idx)
        if np.any(np.isnan(a)):
            raise FormationError(f"{self.names[idx]}: acceleration {a.tolist()} is NaN")
        if np.any(np.isinf(a)):
            a = np.where(np.isinf(a), np.sign(a), 0.0)
        big = float(np.max(np.abs(a)))
        # Scaled so that huge components do not overflow the norm to inf (and clip to 0).
        mag = big * float(np.linalg.norm(a / big)) if big > 0 else 0.0
        if mag > limit:
            self.ledgers[self.names[idx]].saturated += 1
            return a * (limit / mag)
        return a

    def burns_for(self, t0: float, t1: float) -> list[Burn]:
        """Every burn segment active within [t0, t1]: scheduled ones and held commands."""
        out: list[Burn] = []
        for sched in self.schedules.values():
            out += [part for b in sched if (part := b.within(t0, t1)) is not None]
        for idx, cmd in self.commands.items():
            # Held from its stamp (or t0) until the timeout, exactly: the propagator splits there.
            lo, hi = max(t0, cmd.t_s), min(t1, cmd.t_s + self.settings.cmd_timeout_s)
            if hi < t1 and not cmd.expired:
                cmd.expired = True
                self.ledgers[self.names[idx]].stale += 1
            if hi > lo and np.any(cmd.accel_eci_mps2 != 0.0):
                out.append(Burn(idx, lo, hi - lo, tuple(cmd.accel_eci_mps2)))
        return out

    def step(self, dt_s: float | None = None) -> NDArray:
        """Advance by one step (default settings.step_s); returns the new (1 + N, 6) states.

        Raises PropagationError (state unchanged) when the new state is not finite.
        """
        dt = self.settings.step_s if dt_s is None else dt_s
        t1 = self.t_s + dt
        burns = self._within_budget(self.burns_for(self.t_s, t1))
        traj = propagate(
            self.states, self.t_s, t1, self.scenario.gravity, burns, self.settings.integrator
        )
        if not np.all(np.isfinite(traj.final)):
            raise PropagationError(f"state became non-finite between t={self.t_s}s and {t1}s")
        for b in burns:
            led = self.ledgers[self.names[b.index]]
            led.dv_used_mps += b.dv_mps
            isp = self._thrusters[b.index].isp_s
            if isp is not None:
                m1 = led.mass_kg * math.exp(-b.dv_mps / (isp * G0_MPS2))
                led.propellant_used_kg += led.mass_kg - m1
                led.mass_kg = m1
        self.states = traj.final
        self.t_s = t1
        return self.states


@dataclass(frozen=True)
class NavigationError:
    """Seeded Gaussian navigation error on published states (scenario ``navigation``).

    The error of spacecraft k at time t is drawn from a generator seeded by (navigation_seed,
    k, t in ns), so it does not depend on how often or in which order states are published.
    """

    seed: int
    sigmas: NDArray  # (1 + N, 6): per spacecraft, sigma of each of r_eci (m), v_eci (m/s)

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> NavigationError:
        rows = []
        for name in scenario.spacecraft_names:
            nav = scenario.navigation(name)
            rows.append([nav.pos_sigma_m] * 3 + [nav.vel_sigma_mps] * 3)
        return cls(scenario.navigation_seed, np.array(rows, dtype=float))

    @property
    def active(self) -> bool:
        return bool(np.any(self.sigmas > 0))

    def measure(self, t_s: float, states: NDArray) -> NDArray:
        """Navigation states (1 + N, 6): true states plus this time's error."""
        out = np.array(states, dtype=float, copy=True)
        ns = round(t_s * 1e9)
        for k, sig in enumerate(self.sigmas):
            if np.any(sig > 0):
                rng = np.random.default_rng([self.seed, k, ns])
                out[k] += sig * rng.standard_normal(6)
        return out


@dataclass
class RealTimePacer:
    """Wall-clock deadlines of sim times at a real-time factor (sim s per wall s)."""

    factor: float
    wall0_s: float
    sim0_s: float

    def deadline(self, t_sim_s: float) -> float:
        """Wall time (same clock as wall0_s) at which sim time t_sim_s is due."""
        return self.wall0_s + (t_sim_s - self.sim0_s) / self.factor
