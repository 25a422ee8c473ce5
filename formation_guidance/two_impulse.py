"""Batched nonlinear evaluation of two-impulse manoeuvres: the layer the optimisers share.

Eyer & Damaren 2009 Sections 2-3: LVLH impulses (t_i, dv_i) become finite burns of
T_on = |dv| / U_max (Eq. 6) along dv, fixed in ECI from the chief's LVLH frame at the burn
start, flown in the project's one propagator (J2-J6); the outcome is the position and
velocity overshoot x~, v~ (LVLH, 3 components each) at t_f. Many cases are flown in one
``propagate_ensemble`` call; the chief, unaffected by the deputy's burns, is propagated once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from formation_guidance.elements import elements_from_eci
from formation_guidance.errors import PlanningError
from formation_guidance.frames import dcm_lvlh_eci
from formation_guidance.gravity import GravityModel, gravity_accel
from formation_guidance.hcw import SINGULAR_CONDITION, hcw_stm
from formation_guidance.scenario import Scenario
from formation_sim.propagator import Burn, IntegratorSettings, propagate, propagate_ensemble

# Exploration and SQP use this; every returned plan is re-flown with planning.PLAN_INTEGRATOR.
SEARCH_INTEGRATOR = IntegratorSettings(method="dop853", rtol=1e-10, atol=1e-4)
# eci_at_start: the thrust direction is fixed in ECI from the chief's LVLH at the burn start
# (the project's convention); lvlh: it follows the rotating LVLH frame (flown as constant-ECI
# segments of at most LVLH_SEGMENT_S), which is how Eyer & Damaren's Eq. 5 C_hi(t) reads.
POINTINGS = ("eci_at_start", "lvlh")
LVLH_SEGMENT_S = 1.0
EPHEMERIS_STEP_S = 1.0


@dataclass
class TwoImpulseProblem:
    """One deputy's reconfiguration from (chief0, deputy0) at t0 to x_target at tf.

    ``n`` is the HCW rate sqrt(mu / a^3) of the chief's osculating a at t0 (Eyer & Damaren
    2009 Eq. 1). ``propagations`` counts nonlinear deputy propagations flown so far.
    """

    chief0: NDArray
    deputy0: NDArray
    x0_lvlh: NDArray
    x_target: NDArray
    t0_s: float
    tf_s: float
    n: float
    accel_max_mps2: float
    model: GravityModel
    pos_tol_m: float = 2.5
    vel_tol_mps: float = 0.1
    settings: IntegratorSettings = SEARCH_INTEGRATOR
    pointing: str = "eci_at_start"
    propagations: int = 0
    _chief: tuple | None = field(default=None, repr=False)

    @classmethod
    def from_scenario(
        cls,
        scenario: Scenario,
        deputy: str,
        *,
        states0: NDArray | None = None,
        t0_s: float = 0.0,
        settings: IntegratorSettings = SEARCH_INTEGRATOR,
        pointing: str | None = None,
    ) -> TwoImpulseProblem:
        from formation_guidance.planning import relative_state

        spec = scenario.deputy(deputy)
        if spec.target is None:
            raise PlanningError(f"deputy '{deputy}' has no target")
        states0 = scenario.initial_states() if states0 is None else np.asarray(states0, float)
        chief0, deputy0 = states0[0], states0[scenario.deputy_index(deputy)]
        mu = scenario.gravity.mu
        n = elements_from_eci(chief0[:3], chief0[3:], mu).mean_motion(mu)
        tf = t0_s + scenario.t_final_s
        return cls(
            chief0=np.asarray(chief0, float),
            deputy0=np.asarray(deputy0, float),
            x0_lvlh=relative_state(chief0, deputy0, scenario.gravity),
            x_target=spec.target.lvlh_state(n, tf),
            t0_s=t0_s,
            tf_s=tf,
            n=n,
            accel_max_mps2=spec.thruster.accel_max_mps2,
            model=scenario.gravity,
            pos_tol_m=scenario.maneuver.pos_tol_m,
            vel_tol_mps=scenario.maneuver.vel_tol_mps,
            settings=settings,
            pointing=pointing or scenario.maneuver.options.get("pointing", "eci_at_start"),
        )

    def __post_init__(self) -> None:
        if self.pointing not in POINTINGS:
            raise PlanningError(
                f"pointing: must be one of {', '.join(POINTINGS)}, got {self.pointing!r}"
            )

    @property
    def duration_s(self) -> float:
        return self.tf_s - self.t0_s

    # --- linear model (Eq. 14) -----------------------------------------------------------

    def hcw_inputs(self, t_imp: Sequence[float]) -> NDArray:
        """[B1 B2] (6, 6): final-state response to unit impulses at absolute times t_imp."""
        return np.hstack([hcw_stm(self.n, self.tf_s - t)[:, 3:] for t in t_imp])

    def linear_impulses(self, t1_s: float, t2_s: float) -> NDArray:
        """[dv1; dv2] (6,) LVLH at absolute t1, t2 (Eyer & Damaren 2009 Eq. 14), NaN if singular."""
        B = self.hcw_inputs((t1_s, t2_s))
        if np.linalg.cond(B) > SINGULAR_CONDITION:
            return np.full(6, np.nan)
        rhs = self.x_target - hcw_stm(self.n, self.duration_s) @ self.x0_lvlh
        return np.linalg.solve(B, rhs)

    def linear_impulses_grid(self, t1_s: NDArray, t2_s: NDArray) -> NDArray:
        """Eq. 14 for many (t1, t2) pairs at once: (M, 6), rows NaN where singular."""
        t1_s, t2_s = np.asarray(t1_s, float), np.asarray(t2_s, float)
        out = np.full((t1_s.size, 6), np.nan)
        rhs = self.x_target - hcw_stm(self.n, self.duration_s) @ self.x0_lvlh
        B = np.array([self.hcw_inputs((a, b)) for a, b in zip(t1_s, t2_s, strict=True)])
        ok = np.linalg.cond(B) < SINGULAR_CONDITION
        if ok.any():
            out[ok] = np.linalg.solve(B[ok], np.broadcast_to(rhs, (int(ok.sum()), 6))[..., None])[
                ..., 0
            ]
        return out

    # --- finite burns -----------------------------------------------------------------

    def dcms(self, times_s: Sequence[float]) -> list[NDArray]:
        """ECI -> LVLH rotations of the chief at absolute times in [t0, tf].

        The chief is propagated once on a 1 s grid (it does not feel the deputy's burns) and
        interpolated by cubic Hermite in (r, v) and (v, a): errors ~1e-9 rad.
        """
        if self._chief is None:
            grid = np.unique(np.r_[np.arange(self.t0_s, self.tf_s, EPHEMERIS_STEP_S), self.tf_s])
            traj = propagate(
                self.chief0, self.t0_s, self.tf_s, self.model, (), self.settings, t_eval=grid
            )
            x = traj.states[:, 0]
            self._chief = (grid, x, gravity_accel(x[:, :3], self.model))
        grid, x, acc = self._chief
        t = np.asarray(times_s, float)
        k = np.clip(np.searchsorted(grid, t, side="right") - 1, 0, grid.size - 2)
        h = grid[k + 1] - grid[k]
        s = ((t - grid[k]) / h)[:, None]
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        dh = h[:, None]
        r = h00 * x[k, :3] + h10 * dh * x[k, 3:] + h01 * x[k + 1, :3] + h11 * dh * x[k + 1, 3:]
        v = h00 * x[k, 3:] + h10 * dh * acc[k] + h01 * x[k + 1, 3:] + h11 * dh * acc[k + 1]
        return [dcm_lvlh_eci(ri, vi) for ri, vi in zip(r, v, strict=True)]

    def burns(
        self, t_imp: Sequence[float], u: NDArray, *, accel_scale: float = 1.0, rot: NDArray | None = None
    ) -> list[Burn]:
        """Finite burns (deputy index 1) for impulses u = [dv1; dv2] at absolute times t_imp.

        T_on = |dv| / U_max; ``accel_scale`` and ``rot`` (an LVLH rotation applied to the
        thrust direction) model thruster magnitude and pointing errors for robustness studies.
        """
        out = []
        for t, C, dv in zip(t_imp, self.dcms(t_imp), np.reshape(u, (-1, 3)), strict=True):
            mag = float(np.linalg.norm(dv))
            if mag == 0.0:
                continue
            d = dv / mag if rot is None else rot @ (dv / mag)
            a = accel_scale * self.accel_max_mps2
            t_on = mag / self.accel_max_mps2
            if self.pointing == "eci_at_start":
                out.append(Burn(1, float(t), t_on, tuple(a * (C.T @ d))))
                continue
            k = max(1, int(np.ceil(t_on / LVLH_SEGMENT_S)))
            starts = [float(t) + i * t_on / k for i in range(k)]
            mids = [s + 0.5 * t_on / k for s in starts]
            for s, Cm in zip(starts, self.dcms(mids), strict=True):
                out.append(Burn(1, s, t_on / k, tuple(a * (Cm.T @ d))))
        return out

    def burn_margins(self, t_imp: NDArray, u: NDArray) -> NDArray:
        """[t1 - t0, t2 - (t1 + T_on1), tf - (t2 + T_on2)] (s): all >= 0 when the timing is valid."""
        t_imp = np.atleast_2d(t_imp)
        u = np.atleast_2d(u)
        ton1 = np.linalg.norm(u[:, :3], axis=1) / self.accel_max_mps2
        ton2 = np.linalg.norm(u[:, 3:], axis=1) / self.accel_max_mps2
        return np.stack(
            [t_imp[:, 0] - self.t0_s, t_imp[:, 1] - t_imp[:, 0] - ton1, self.tf_s - t_imp[:, 1] - ton2],
            axis=1,
        )  # fmt: skip

    # --- nonlinear evaluation ---------------------------------------------------------

    def overshoot(self, cases: Sequence[tuple[Sequence[float], NDArray]], **burn_kw) -> NDArray:
        """[x~, v~] (M, 6) at tf for M cases (t_imp, u) flown as finite burns, one ensemble."""
        from formation_guidance.planning import relative_state

        if not cases:
            return np.zeros((0, 6))
        burns = [self.burns(t, u, **burn_kw) for t, u in cases]
        states0 = np.broadcast_to(np.array([self.chief0, self.deputy0]), (len(cases), 2, 6))
        final = propagate_ensemble(states0, self.t0_s, self.tf_s, self.model, burns, self.settings)
        self.propagations += len(cases)
        rel = np.array([relative_state(f[0], f[1], self.model) for f in final])
        return rel - self.x_target

    def violation(self, err: NDArray) -> NDArray:
        """Largest constraint excess max(|x~_i| - tol_x, |v~_i| - tol_v) per case (<= 0: met)."""
        err = np.atleast_2d(err)
        return np.maximum(
            np.abs(err[:, :3]).max(axis=1) - self.pos_tol_m,
            np.abs(err[:, 3:]).max(axis=1) - self.vel_tol_mps,
        )


def dv_total(u: NDArray) -> NDArray:
    """|dv1| + |dv2| for u = [dv1; dv2] (..., 6)."""
    u = np.asarray(u)
    return np.linalg.norm(u[..., :3], axis=-1) + np.linalg.norm(u[..., 3:], axis=-1)
