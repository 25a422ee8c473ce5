"""Hill-Clohessy-Wiltshire relative dynamics: system matrix, STM and the two-impulse solve.

State x = [x, y, z, xdot, ydot, zdot] in the chief's LVLH frame (x radial, y along-track,
z normal), n the chief's mean motion (rad/s).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from formation_guidance.errors import PlanningError

# [B1 B2] with a condition number above this is treated as the singular t1 = t2 ridge.
SINGULAR_CONDITION = 1e10


def hcw_system_matrix(n: float) -> NDArray:
    """A of xdot = A x for Eyer & Damaren 2009 Eq. 1 (HCW equations)."""
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3, 0] = 3.0 * n**2
    A[3, 4] = 2.0 * n
    A[4, 3] = -2.0 * n
    A[5, 2] = -(n**2)
    return A


def hcw_stm(n: float, dt: float) -> NDArray:
    """HCW state transition matrix Phi(t_i + dt, t_i) (Eyer & Damaren 2009 Eq. 13, corrected).

    As printed, Eq. 13 has 4 - c for Phi[0, 0] (should be 4 - 3c), -6(s - n dt) for Phi[4, 0]
    (should be -6 n (1 - c)), and s, c of n t instead of n dt. Verified against expm(A dt).
    ``dt`` an array (...,) gives (..., 6, 6).
    """
    dt = np.asarray(dt, dtype=float)
    s, c = np.sin(n * dt), np.cos(n * dt)
    z, o = np.zeros_like(s), np.ones_like(s)  # so that an array dt broadcasts every entry
    phi = np.array(
        [
            [4 - 3 * c, z, z, s / n, 2 * (1 - c) / n, z],
            [6 * (s - n * dt), o, z, -2 * (1 - c) / n, (4 * s - 3 * n * dt) / n, z],
            [z, z, c, z, z, s / n],
            [3 * n * s, z, z, c, 2 * s, z],
            [-6 * n * (1 - c), z, z, -2 * s, 4 * c - 3, z],
            [z, z, -n * s, z, z, c],
        ]
    )
    return np.moveaxis(phi, (0, 1), (-2, -1))


def solve_two_impulse(
    n: float, x0: NDArray, x_target: NDArray, t0: float, t1: float, t2: float, tf: float
) -> tuple[NDArray, NDArray]:
    """Impulses dv1 at t1 and dv2 at t2 (LVLH, m/s) taking x0 at t0 to x_target at tf.

    Eyer & Damaren 2009 Eqs 10 and 14: [u1; u2] = [B1 B2]^-1 (x_T - Phi(tf, t0) x0), with
    B_i = Phi(tf, t_i) [0; I]. Raises PlanningError near the singular t1 = t2 ridge.
    """
    B = np.hstack([hcw_stm(n, tf - t1)[:, 3:], hcw_stm(n, tf - t2)[:, 3:]])
    cond = np.linalg.cond(B)
    if not np.isfinite(cond) or cond > SINGULAR_CONDITION:
        raise PlanningError(
            f"[B1 B2] is singular (condition {cond:.3g}) for t1={t1:.3f}s, t2={t2:.3f}s: "
            "impulse times too close together or a whole number of periods apart"
        )
    rhs = np.asarray(x_target, dtype=float) - hcw_stm(n, tf - t0) @ np.asarray(x0, dtype=float)
    u = np.linalg.solve(B, rhs)
    return u[:3], u[3:]
