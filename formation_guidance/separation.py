"""Minimum separation of every pair of spacecraft over a window (several deputies' plans).

The plans of a scenario are flown together once with the one propagator; the ECI distance
of each pair is sampled on a grid and its minimum refined between samples on the cubic
Hermite interpolant of the relative position (positions and velocities at both ends), so a
close approach between two samples is not missed. The keep-out check (Lim & Bang 2008
Eq. 15: |r_i - r_j| >= R for every pair) is applied to the result.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation_guidance.gravity import GravityModel
from formation_guidance.propagator import Burn, IntegratorSettings, propagate

# Sample step (s): at LEO formation speeds (< 1 m/s relative) the Hermite interpolant over
# 10 s is exact to well below a millimetre; the minimum is refined between samples anyway.
SEPARATION_STEP_S = 10.0


@dataclass(frozen=True)
class Approach:
    """The closest approach of spacecraft ``a`` and ``b``: distance (m) at time t_s."""

    a: str
    b: str
    distance_m: float
    t_s: float

    def to_dict(self) -> dict[str, object]:
        return {"a": self.a, "b": self.b, "distance_m": self.distance_m, "t_s": self.t_s}

    def describe(self) -> str:
        return f"{self.a}-{self.b} {self.distance_m:.2f} m at t = {self.t_s:.1f} s"


def _hermite(p0, v0, p1, v1, h: float, s: float) -> NDArray:
    """Cubic Hermite position at s in [0, 1] of an interval of length h (s)."""
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    return h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1


def _closest(t: NDArray, rel: NDArray) -> tuple[float, float]:
    """(distance, time) of the minimum of |rel| given relative states rel (K, 6) at t (K,)."""
    from scipy.optimize import minimize_scalar  # deferred: 0.2 s to import (issue 14)

    d = np.linalg.norm(rel[:, :3], axis=1)
    k = int(np.argmin(d))
    best = (float(d[k]), float(t[k]))
    for j in (k - 1, k):  # the intervals on either side of the sampled minimum
        if j < 0 or j + 1 >= len(t):
            continue
        h = float(t[j + 1] - t[j])
        ends = (rel[j, :3], rel[j, 3:], rel[j + 1, :3], rel[j + 1, 3:])
        res = minimize_scalar(
            lambda s, ends=ends, h=h: float(np.linalg.norm(_hermite(*ends, h, s))),
            bounds=(0.0, 1.0),
            method="bounded",
            options={"xatol": 1e-6},
        )
        if res.fun < best[0]:
            best = (float(res.fun), float(t[j] + res.x * h))
    return best


def min_separations(
    names: Sequence[str],
    states0: NDArray,
    t0_s: float,
    t1_s: float,
    model: GravityModel,
    burns: Sequence[Burn] = (),
    settings: IntegratorSettings | None = None,
    step_s: float = SEPARATION_STEP_S,
) -> list[Approach]:
    """Closest approach of every pair of the spacecraft ``names`` (rows of ``states0``, ECI at
    t0_s) flying ``burns`` (their ``index`` into the rows) over [t0_s, t1_s]; closest first."""
    n = max(2, int(np.ceil((t1_s - t0_s) / step_s)) + 1)
    t = np.linspace(t0_s, t1_s, n)
    traj = propagate(states0, t0_s, t1_s, model, burns, settings, t_eval=t, names=names)
    out = []
    for i, j in itertools.combinations(range(len(names)), 2):
        dist, t_min = _closest(traj.t_s, traj.states[:, j] - traj.states[:, i])
        out.append(Approach(names[i], names[j], dist, t_min))
    return sorted(out, key=lambda a: a.distance_m)
