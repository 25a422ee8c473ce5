"""The one propagator: chief and deputies in ECI under point-mass + zonal gravity with burns.

A burn is a constant ECI acceleration over [t_start, t_start + duration] (DESIGN.md).
Integration runs in segments split at every burn on/off time, so thrust switching is exact
for any integrator. The simulator node and every optimiser evaluate plans with this module.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from formation_guidance.errors import PropagationError
from formation_guidance.gravity import GravityModel, gravity_accel


@dataclass(frozen=True)
class Burn:
    """Constant ECI acceleration (m/s^2) on spacecraft ``index`` of the state stack."""

    index: int
    t_start_s: float
    duration_s: float
    accel_eci_mps2: tuple[float, float, float]

    @property
    def t_end_s(self) -> float:
        return self.t_start_s + self.duration_s

    @property
    def dv_mps(self) -> float:
        """Delta-v magnitude of the burn, |a| * duration."""
        return float(np.linalg.norm(self.accel_eci_mps2)) * self.duration_s


@dataclass(frozen=True)
class IntegratorSettings:
    """How to integrate: ``dop853`` (adaptive, rtol/atol) or ``rk4`` (fixed ``step_s``)."""

    method: str = "dop853"
    rtol: float = 1e-12
    atol: float = 1e-6
    step_s: float = 1.0

    def describe(self) -> str:
        if self.method == "rk4":
            return f"RK4 step={self.step_s:g}s, burns split exactly"
        return f"DOP853 rtol={self.rtol:g} atol={self.atol:g}, burns split exactly"


@dataclass
class Trajectory:
    """States (K, N, 6) [r_eci_m, v_eci_mps] at times t_s (K,), plus RHS evaluation count."""

    t_s: NDArray
    states: NDArray
    rhs_evals: int = 0
    info: dict = field(default_factory=dict)

    @property
    def final(self) -> NDArray:
        return self.states[-1]


def _segment_bounds(t0: float, t1: float, burns: Sequence[Burn]) -> NDArray:
    cuts = {t0, t1}
    for b in burns:
        for t in (b.t_start_s, b.t_end_s):
            if t0 < t < t1:
                cuts.add(t)
    return np.array(sorted(cuts))


def _thrust(n_sc: int, burns: Sequence[Burn], ta: float, tb: float) -> NDArray:
    """Constant thrust acceleration of every spacecraft over a segment [ta, tb]."""
    acc = np.zeros((n_sc, 3))
    mid = 0.5 * (ta + tb)
    for b in burns:
        if b.t_start_s <= mid < b.t_end_s:
            acc[b.index] += b.accel_eci_mps2
    return acc


def _rk4_segment(f, y, ta: float, tb: float, step: float, t_out: NDArray) -> tuple:
    """Fixed-step RK4 over [ta, tb], steps shortened to land on tb and on each output time."""
    stops = np.unique(np.concatenate([[tb], t_out[(t_out > ta) & (t_out <= tb)]]))
    out = []
    t = ta
    evals = 0
    for stop in stops:
        n = max(1, int(np.ceil((stop - t) / step - 1e-9)))
        h = (stop - t) / n
        for _ in range(n):
            k1 = f(t, y)
            k2 = f(t + h / 2, y + h / 2 * k1)
            k3 = f(t + h / 2, y + h / 2 * k2)
            k4 = f(t + h, y + h * k3)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t += h
            evals += 4
        t = stop
        out.append((stop, y))
    return y, out, evals


def propagate(
    states0: NDArray,
    t0_s: float,
    t1_s: float,
    model: GravityModel,
    burns: Sequence[Burn] = (),
    settings: IntegratorSettings | None = None,
    t_eval: NDArray | None = None,
) -> Trajectory:
    """Propagate N spacecraft (states0: (N, 6) or (6,)) from t0_s to t1_s.

    Returns the states at ``t_eval`` (sorted, within [t0, t1]) or, without it, at t0 and t1.
    Raises PropagationError when a state becomes non-finite.
    """
    settings = settings or IntegratorSettings()
    y0 = np.atleast_2d(np.asarray(states0, dtype=float))
    n_sc = y0.shape[0]
    if not np.all(np.isfinite(y0)):
        raise PropagationError("initial state is not finite")
    t_out = np.array([t0_s, t1_s]) if t_eval is None else np.asarray(t_eval, dtype=float)
    samples: dict[float, NDArray] = {float(t0_s): y0.copy()}
    y = y0.ravel()
    total_evals = 0
    bounds = _segment_bounds(t0_s, t1_s, burns)
    for ta, tb in itertools.pairwise(bounds):
        thrust = _thrust(n_sc, burns, ta, tb)

        def rhs(_t, yy, thrust=thrust):
            s = yy.reshape(n_sc, 6)
            d = np.empty_like(s)
            d[:, :3] = s[:, 3:]
            d[:, 3:] = gravity_accel(s[:, :3], model) + thrust
            return d.ravel()

        stops = np.append(t_out[(t_out > ta) & (t_out < tb)], tb)
        if settings.method == "rk4":
            y, out, evals = _rk4_segment(rhs, y, ta, tb, settings.step_s, stops)
        else:
            sol = solve_ivp(
                rhs,
                (ta, tb),
                y,
                method="DOP853",
                rtol=settings.rtol,
                atol=settings.atol,
                t_eval=stops,
            )
            if sol.status != 0 or sol.t.size != stops.size:
                raise PropagationError(f"integration failed after t={ta:.3f}s: {sol.message}")
            out = list(zip(sol.t, sol.y.T, strict=True))
            y, evals = sol.y[:, -1], sol.nfev
        for t, yy in out:
            samples[float(t)] = yy.reshape(n_sc, 6)
        total_evals += evals
        if not np.all(np.isfinite(y)):
            raise PropagationError(f"state became non-finite between t={ta:.3f}s and {tb:.3f}s")
    try:
        states = np.array([samples[float(t)] for t in t_out])
    except KeyError as exc:
        raise PropagationError(f"t_eval time {exc} is outside [{t0_s}, {t1_s}]") from None
    return Trajectory(t_out.copy(), states, total_evals, {"integrator": settings.describe()})


def propagate_ensemble(
    states0: NDArray,
    t0_s: float,
    t1_s: float,
    model: GravityModel,
    burns: Sequence[Sequence[Burn]],
    settings: IntegratorSettings | None = None,
) -> NDArray:
    """Final states (M, N, 6) of M independent cases: states0 (M, N, 6), burns per case.

    Reference implementation, one ``propagate`` per case; a vectorised one must agree with it.
    """
    states0 = np.asarray(states0, dtype=float)
    return np.array(
        [
            propagate(s, t0_s, t1_s, model, b, settings).final
            for s, b in zip(states0, burns, strict=True)
        ]
    )
