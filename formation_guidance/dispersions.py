"""Execution dispersions of planned burns, per-sample random streams, and robust impulse
times: the pieces campaigns (formation_sim/campaign.py) and the planners' ``robust`` option
share.

A sample's inputs are standard normals from its own generator,
``SeedSequence(seed, spawn_key=(i,))`` (the i-th child of ``SeedSequence(seed).spawn``), in
a fixed layout: navigation (chief r, v; deputy r, v: 12), chief da, formation scale, then
per burn (start, magnitude, two pointing components). A dispersed burn is executed as the
simulator executes a schedule: the planned constant ECI acceleration, its start shifted, its
magnitude scaled and its direction rotated, for the commanded duration.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation_guidance.errors import PlanningError
from formation_guidance.frames import relative_state
from formation_guidance.propagator import Burn, propagate_ensemble
from formation_guidance.two_impulse import TwoImpulseProblem, rotation_about

# Layout of a sample's standard normal draws (see the module docstring).
NAV, DA, SCALE, BURN0, PER_BURN = slice(0, 12), 12, 13, 14, 4
EXECUTION_KEYS = ("burn_start_s", "thrust_magnitude_frac", "pointing_deg")


def sample_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of sample ``index``: SeedSequence(seed).spawn(...)[index] without
    spawning the others."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def sample_normals(seed: int, index: int, n_burns: int) -> NDArray:
    """The standard normal draws of one sample (14 + 4 n_burns), in the fixed layout."""
    return sample_rng(seed, index).standard_normal(BURN0 + PER_BURN * n_burns)


def perpendicular_basis(d: NDArray) -> tuple[NDArray, NDArray]:
    """Two unit vectors normal to the unit vector d and to each other (deterministic).
    Written out: np.cross costs ~0.2 ms a call, more than flying a sample."""
    x, y, z = (float(c) for c in d)
    if abs(x) <= abs(y) and abs(x) <= abs(z):  # d x e_x
        e1 = (0.0, z, -y)
    elif abs(y) <= abs(z):  # d x e_y
        e1 = (-z, 0.0, x)
    else:  # d x e_z
        e1 = (y, -x, 0.0)
    n = math.sqrt(e1[0] ** 2 + e1[1] ** 2 + e1[2] ** 2)
    a, b, c = e1[0] / n, e1[1] / n, e1[2] / n
    return np.array([a, b, c]), np.array([y * c - z * b, z * a - x * c, x * b - y * a])


def dispersed_burns(
    burns: Sequence[Burn], z_burns: NDArray, disp: Mapping[str, float], index: int = 1
) -> list[Burn]:
    """The burns as flown: start + sigma z0, acceleration (1 + sigma z1) times the ECI
    direction rotated by sigma (z2 e1 + z3 e2) (e1, e2 normal to the thrust); duration as
    commanded. Burns beyond the drawn ones fly as planned."""
    out = []
    for k, b in enumerate(burns):
        a = np.asarray(b.accel_eci_mps2, float)
        if k < len(z_burns) and np.linalg.norm(a) > 0:
            z = z_burns[k]
            d = a / np.linalg.norm(a)
            e1, e2 = perpendicular_basis(d)
            phi = math.radians(disp.get("pointing_deg", 0.0)) * (z[2] * e1 + z[3] * e2)
            angle = float(np.linalg.norm(phi))
            if angle > 0:
                a = rotation_about(phi, angle) @ a
            a = a * (1.0 + disp.get("thrust_magnitude_frac", 0.0) * z[1])
            dt = disp.get("burn_start_s", 0.0) * z[0]
            b = dataclasses.replace(b, t_start_s=b.t_start_s + dt, accel_eci_mps2=a)
        out.append(b.on(index))
    return out


# --- robust impulse times ----------------------------------------------------------------


@dataclass
class RobustTimes:
    """Candidate impulse times (relative s), each flown with Eq. 14's impulses under the
    same dispersed samples: nominal dv and Ex, p50 and p95 of Ex; the nominal row and the
    chosen one (least p95)."""

    t_s: NDArray  # (K, 2)
    dv_mps: NDArray  # (K,)
    ex_nominal_m: NDArray
    ex_p50_m: NDArray
    ex_p95_m: NDArray
    nominal: int
    best: int
    samples: int

    def row(self, k: int) -> dict[str, float]:
        return {
            "t1_s": float(self.t_s[k, 0]),
            "t2_s": float(self.t_s[k, 1]),
            "dv_mps": float(self.dv_mps[k]),
            "Ex_nominal_m": float(self.ex_nominal_m[k]),
            "Ex_p50_m": float(self.ex_p50_m[k]),
            "Ex_p95_m": float(self.ex_p95_m[k]),
        }

    def summary(self) -> dict:
        return {"samples": self.samples, "candidates": int(self.t_s.shape[0]),
                "nominal": self.row(self.nominal), "robust": self.row(self.best)}  # fmt: skip


def robust_times(
    problem: TwoImpulseProblem,
    dispersions: Mapping[str, float],
    nominal_times: tuple[float, float],
    *,
    samples: int = 100,
    seed: int = 0,
    candidates: int = 24,
    states0: NDArray | None = None,
    per_period: int = 24,
) -> RobustTimes:
    """Impulse times (t1, t2) (relative to t0) minimising the 95th percentile of Ex under
    dispersions instead of the nominal Ex (issue 14 item 4).

    Candidates: ``nominal_times`` and the ``candidates`` valid grid points of the design
    space (Eyer & Damaren 2009 Figs 2-5, ``stm_paper.explore``) with the least nominal Ex.
    Each is flown with Eq. 14's impulses as Eq. 6 burns, undispersed and under the same
    ``samples`` samples (common random numbers: sample i of ``seed``; execution dispersions
    ``EXECUTION_KEYS``; ``states0`` (samples, 2, 6) the samples' initial chief and deputy
    states, default the problem's), all in one ensemble, judged against the problem's
    target."""
    from formation_guidance.stm_paper import default_grid, explore

    if samples < 1 or candidates < 0:
        raise PlanningError("robust: samples must be >= 1 and candidates >= 0")
    space = explore(problem, *default_grid(problem, per_period=per_period))
    ex = np.where(space.valid, np.linalg.norm(space.err[..., :3], axis=-1), np.inf)
    order = np.argsort(ex, axis=None)[:candidates]
    times = [tuple(map(float, nominal_times))]
    for a, b in zip(*np.unravel_index(order, ex.shape), strict=True):
        if np.isfinite(ex[a, b]):
            times.append((float(space.t1_s[a]), float(space.t2_s[b])))
    t0 = problem.t0_s
    plans = []
    for t1, t2 in times:
        u = problem.linear_impulses(t0 + t1, t0 + t2)
        plans.append(problem.burns([(t0 + t1, u[:3]), (t0 + t2, u[3:])]))
    disp = {k: float(dispersions.get(k, 0.0)) for k in EXECUTION_KEYS}
    z = np.array([sample_normals(seed, i, 2)[BURN0:].reshape(2, PER_BURN) for i in range(samples)])
    if states0 is None:
        states0 = np.broadcast_to(np.array([problem.chief0, problem.deputy0]), (samples, 2, 6))
    y0, sets = [], []
    for burns in plans:
        y0.append(np.array([problem.chief0, problem.deputy0]))
        sets.append([b.on(1) for b in burns])
        for s in range(samples):
            y0.append(states0[s])
            sets.append(dispersed_burns(burns, z[s], disp))
    final = propagate_ensemble(np.array(y0), t0, problem.tf_s, problem.model, sets)
    rel = relative_state(final[:, 0], final[:, 1], problem.model)
    exs = np.linalg.norm((rel - problem.x_target)[:, :3], axis=1).reshape(len(plans), samples + 1)
    p95 = np.percentile(exs[:, 1:], 95, axis=1)
    return RobustTimes(
        t_s=np.array(times),
        dv_mps=np.array([sum(b.dv_mps for b in burns) for burns in plans]),
        ex_nominal_m=exs[:, 0],
        ex_p50_m=np.percentile(exs[:, 1:], 50, axis=1),
        ex_p95_m=p95,
        nominal=0,
        best=int(np.argmin(p95)),
        samples=samples,
    )
