"""The guidance envelope (docs/envelope.md): a seeded generator of scenarios across it, the
impulsive dv reference a plan is compared with, and the test a refusal's message must pass.

Pure functions, no ROS, no simulator: ``envelope_scenarios(n, seed, category)`` returns
scenario mappings for ``load_scenario``. Case k of a (seed, category) is drawn from its own
random stream, so the first cases of a long run are the cases of a short one.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Any

import numpy as np

from formation_guidance.constants import R_EARTH
from formation_guidance.two_impulse import TwoImpulseProblem, dv_total

# The envelope of docs/envelope.md, SI units (angles in degrees, as the scenario keys).
A_RANGE_M = (6750e3, 7500e3)
E_RANGES = {"low_e": (0.0005, 0.03), "high_e": (0.03, 0.1)}
CATEGORIES = tuple(E_RANGES)
MIN_PERIGEE_ALT_M = 200e3  # below this drag, not guidance, decides the manoeuvre
SIZE_RANGE_M = (50.0, 2000.0)
ACCEL_RANGE_MPS2 = (5e-4, 5e-3)
PERIODS_RANGE = (0.5, 2.0)
POS_TOL_M = 2.5
VEL_TOL_MPS = 0.1
DEFAULT_METHOD = "stm_corrected"
# Formation changes, drawn in turn: initial -> target kind, and whether the size grows.
KINDS = ("ato_grow", "ato_shrink", "pco_grow", "pco_shrink", "pco_to_ato", "ato_to_pco")


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _formation(kind: str, size_m: float, rng: np.random.Generator) -> dict[str, Any]:
    if kind == "ato":
        return {"type": "ato", "separation_m": size_m}
    return {"type": "pco", "radius_m": abs(size_m), "phase_deg": float(rng.uniform(0, 360))}


def envelope_case(seed: int, category: str, k: int, kind: str | None = None) -> dict[str, Any]:
    """Scenario mapping of case ``k`` of the envelope (``category`` low_e or high_e); the
    formation change is ``KINDS[k % 6]`` unless ``kind`` is given."""
    if category not in E_RANGES:
        raise ValueError(f"category must be one of {', '.join(CATEGORIES)}, got {category!r}")
    kind = KINDS[k % len(KINDS)] if kind is None else kind
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    rng = np.random.default_rng([seed, CATEGORIES.index(category), k])
    e = float(rng.uniform(*E_RANGES[category]))
    # Perigee at least MIN_PERIGEE_ALT_M: at e = 0.1 that alone asks a >= 7364 km.
    a_lo = max(A_RANGE_M[0], (R_EARTH + MIN_PERIGEE_ALT_M) / (1.0 - e))
    a = float(rng.uniform(a_lo, A_RANGE_M[1]))
    angles = rng.uniform(0.0, 360.0, size=3)
    sizes = sorted(_log_uniform(rng, *SIZE_RANGE_M) for _ in range(2))
    if kind.endswith("_shrink") or kind == "pco_to_ato":
        sizes.reverse()
    # ATO sign: ahead or behind the chief, the same side before and after (no crossing).
    side = 1.0 if rng.uniform() < 0.5 else -1.0
    first, second = (
        ("pco", "ato") if kind == "pco_to_ato" else ("ato", "pco") if kind == "ato_to_pco"
        else (kind.split("_")[0],) * 2
    )  # fmt: skip
    initial = _formation(first, side * sizes[0], rng)
    target = _formation(second, side * sizes[1], rng)
    accel = _log_uniform(rng, *ACCEL_RANGE_MPS2)
    periods = float(rng.uniform(*PERIODS_RANGE))
    return {
        "name": f"envelope_{category}_s{seed}_{k:04d}_{kind}",
        "description": f"envelope case {k} of seed {seed} ({category}, {kind})",
        "chief": {
            "a_m": a,
            "e": e,
            "i_deg": float(rng.uniform(0.0, 180.0)),
            "raan_deg": float(angles[0]),
            "argp_deg": float(angles[1]),
            "M_deg": float(angles[2]),
        },
        "deputies": [
            {
                "name": "deputy1",
                "initial": initial,
                "target": target,
                "thruster": {"accel_max_mps2": accel},
            }
        ],
        "maneuver": {
            "method": DEFAULT_METHOD,
            "periods": periods,
            "pos_tol_m": POS_TOL_M,
            "vel_tol_mps": VEL_TOL_MPS,
        },
        "gravity": {"zonals": [2, 3, 4, 5, 6]},
    }


def envelope_scenarios(
    n: int, seed: int, category: str = "low_e", kinds: Sequence[str] | None = None
) -> list[dict[str, Any]]:
    """``n`` scenario mappings across the envelope (docs/envelope.md), deterministic for
    (seed, category); the formation changes of ``kinds`` (default all of ``KINDS``) in turn."""
    kinds = tuple(kinds) if kinds is not None else KINDS
    return [envelope_case(seed, category, k, kinds[k % len(kinds)]) for k in range(n)]


def case_kind(mapping: dict[str, Any]) -> str:
    """The formation change of an envelope mapping (one of ``KINDS``), from its name."""
    return next(k for k in KINDS if mapping["name"].endswith("_" + k))


# --- the impulsive reference -------------------------------------------------------------


def impulsive_dv_reference(problem: TwoImpulseProblem, points: int = 80) -> float:
    """Least |dv1| + |dv2| (m/s) of the HCW two-impulse solve (Eyer & Damaren 2009 Eq. 14)
    over impulse times t0 <= t1 < t2 <= tf on a ``points`` x ``points`` grid, refined by a
    local search from the best cell: the impulsive lower bound a finite-burn plan's dv is
    measured against (it ignores J2-J6 and finite burns, so a plan may come in just below)."""
    from scipy import optimize

    t = np.linspace(problem.t0_s, problem.tf_s, points)
    i, j = np.triu_indices(points, k=1)
    dv = dv_total(problem.linear_impulses_grid(t[i], t[j]))
    dv = np.where(np.isfinite(dv), dv, np.inf)
    best = int(np.argmin(dv))

    def cost(x: np.ndarray) -> float:
        t1, t2 = np.clip(x, problem.t0_s, problem.tf_s)
        if t2 <= t1:
            return float(dv[best]) * 10.0
        val = float(dv_total(problem.linear_impulses(t1, t2)))
        return val if math.isfinite(val) else float(dv[best]) * 10.0

    step = (problem.tf_s - problem.t0_s) / (points - 1)
    x0 = np.array([t[i[best]], t[j[best]]])
    simplex = x0 + np.array([[0.0, 0.0], [step, 0.0], [0.0, -step]])
    res = optimize.minimize(
        cost, x0, method="Nelder-Mead", options={"initial_simplex": simplex, "xatol": 1e-3}
    )
    return min(float(dv[best]), float(res.fun))


# --- refusals ------------------------------------------------------------------------------

# A quantity with its unit (1.9 m/s, 2200 s, 8.5e-4 m/s^2, 50%).
_QUANTITY = re.compile(r"\d(?:[\d.]*(?:e-?\d+)?)\s*(?:m/s\^2|m/s|s\b|m\b|%)")
NON_PHYSICAL = ("no converged solution", "singular", "no valid impulse timing")


def names_physical_reason(message: str) -> bool:
    """Whether a refusal tells the user what to change: it quotes quantities with units and
    speaks of dv (m/s), the window or the keep-out radius, and is none of the optimiser's own
    complaints (``NON_PHYSICAL``)."""
    low = message.lower()
    if any(p in low for p in NON_PHYSICAL):
        return False
    return bool(_QUANTITY.search(message)) and (
        "m/s" in message or "window" in low or "keep_out_m" in low
    )
