"""Multi-satellite trajectory planning by Hermite-Simpson collocation (Lim & Bang 2008).

Hill's equations in the scaled time tau = omega t (Eq. 2): lengths in m, velocities in m per
radian (v / omega), controls in m per rad^2 (u / omega^2). The NLP variables are the states at
nodes 1..N and the controls at nodes 0..N of all S satellites (Eq. 4, ``Layout``); the control
is linear between nodes (Eq. 6), the fuel of a satellite is the exact integral of its squared
interpolated control (Eq. 7) and the cost is Eq. 8 (total fuel + mu * the fuel-assignment
term, made smooth with one slack per pair: s_pq >= |lambda_q f_p - lambda_p f_q|).

Constraints: the Hermite-Simpson defects (Eqs 11-14, printed with two sign errors, see
``defect_matrices``), control bounds (Eq. 5), collision avoidance at nodes 1..N for every pair
(Eq. 15), the final PCO (Eq. 16 circle, Eq. 17 centroid, Eq. 18 for four -- as perpendicular
diagonals, see ``Constraints.equality`` --, Eqs 20-21 periodicity) or its inequality form
(Eqs 22-23) for any S.

Solver: the defects are linear, so the NLP is solved in their null space (the states are the
exact solution of the defect equations for the controls: X = G U + H x0, ``reduced_map``) by
SLSQP on the controls (and slacks), with Jacobians chained from the analytic sparse full-space
Jacobians (``Constraints``). The starting point is the best fixed-end minimum-fuel solution
over final polygon rotations and slot assignments (closed form per satellite); mu > 0 is warm
started from mu = 0. State bounds (Eq. 5) are checked on the solution and added as linear
constraints only when violated.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from formation_guidance.errors import PlanningError
from formation_guidance.hcw import hcw_system_matrix

A_SCALED = hcw_system_matrix(1.0)  # Eq. 2: Hill's equations with n = 1 in tau = omega t
B_SCALED = np.vstack([np.zeros((3, 3)), np.eye(3)])
PAPER_ACCEL_MAX_MPS2 = 0.003  # Sec. 4: controls within +-0.003 / omega^2 (scaled)
FinalForm = Literal["equality", "inequality"]
Transcription = Literal["hermite_simpson", "printed"]


@dataclass(frozen=True)
class CollocationProblem:
    """One Lim & Bang problem in scaled units (lengths m, tau = omega t).

    ``x0`` (S, 6): initial LVLH states [r_m, v / omega]; ``u_max`` scaled control bound (m);
    ``x_max`` (6,) state bound (None: 20 radii, velocities alike); ``lambdas`` the
    fuel-assignment ratios of Eq. 8 (default all 1); ``sign`` +1 for the PCO inclined at
    +26.56 deg, -1 for -26.56 deg (Eqs 19-20); ``final`` equality (Eqs 16-18, S = 3 or 4) or
    inequality (Eqs 16, 22); default equality for S = 3 or 4. ``transcription`` printed: Eqs 11
    and 13 with the paper's signs (not Hill's equations; only to compare with Tables 2-4).
    """

    x0: NDArray
    omega: float
    n_intervals: int = 16
    tau_f: float = math.pi
    radius_m: float = 1000.0
    keep_out_m: float = 50.0
    u_max: float | None = None
    x_max: NDArray | None = None
    mu_weight: float = 0.0
    lambdas: tuple[float, ...] | None = None
    sign: int = 1
    final: FinalForm | None = None
    transcription: Transcription = "hermite_simpson"
    # Four satellites, equality form: the two diagonals of the square (set by ``solve``).
    diagonals: tuple[tuple[int, int], tuple[int, int]] = ((0, 2), (1, 3))

    def __post_init__(self) -> None:
        x0 = np.atleast_2d(np.asarray(self.x0, dtype=float))
        object.__setattr__(self, "x0", x0)
        if x0.shape[1] != 6 or x0.shape[0] < 2:
            raise PlanningError(f"collocation: x0 must be (S >= 2, 6), got {x0.shape}")
        if self.u_max is None:
            object.__setattr__(self, "u_max", PAPER_ACCEL_MAX_MPS2 / self.omega**2)
        if self.x_max is None:
            r = 20.0 * self.radius_m
            object.__setattr__(self, "x_max", np.full(6, r))
        if self.lambdas is None:
            object.__setattr__(self, "lambdas", (1.0,) * self.n_sat)
        if len(self.lambdas) != self.n_sat:
            raise PlanningError(
                f"collocation: {self.n_sat} satellites, {len(self.lambdas)} lambdas"
            )
        if self.final is None:
            object.__setattr__(self, "final", "equality" if self.n_sat in (3, 4) else "inequality")
        if self.final == "equality" and self.n_sat not in (3, 4):
            raise PlanningError(
                "collocation: the equality final form (Eqs 17-18) needs S = 3 or 4"
            )
        if self.sign not in (1, -1):
            raise PlanningError(f"collocation: sign must be +1 or -1, got {self.sign}")

    @property
    def n_sat(self) -> int:
        return int(self.x0.shape[0])

    @property
    def h(self) -> float:
        """Delta tau between nodes (Eq. 3, equally spaced)."""
        return self.tau_f / self.n_intervals

    @property
    def tau(self) -> NDArray:
        return np.linspace(0.0, self.tau_f, self.n_intervals + 1)

    @property
    def pairs(self) -> list[tuple[int, int]]:
        return list(itertools.combinations(range(self.n_sat), 2))

    def layout(self) -> Layout:
        return Layout(self.n_sat, self.n_intervals)


@dataclass(frozen=True)
class Layout:
    """Where Eq. 4 puts things in z = [X; U]: X (S, N, 6) at nodes 1..N, U (S, N+1, 3)."""

    n_sat: int
    n_intervals: int

    @property
    def n_x(self) -> int:
        return self.n_sat * self.n_intervals * 6

    @property
    def n_u(self) -> int:
        return self.n_sat * (self.n_intervals + 1) * 3

    @property
    def n_z(self) -> int:
        return self.n_x + self.n_u

    def split(self, z: NDArray) -> tuple[NDArray, NDArray]:
        X = z[: self.n_x].reshape(self.n_sat, self.n_intervals, 6)
        U = z[self.n_x : self.n_z].reshape(self.n_sat, self.n_intervals + 1, 3)
        return X, U

    def join(self, X: NDArray, U: NDArray) -> NDArray:
        return np.concatenate([np.ravel(X), np.ravel(U)])

    def x_index(self, p: int, i: int) -> int:
        """Index in z of the first component of satellite p's state at node i (1..N)."""
        return (p * self.n_intervals + (i - 1)) * 6

    def u_index(self, p: int, i: int) -> int:
        return self.n_x + (p * (self.n_intervals + 1) + i) * 3


# --- Hermite-Simpson defects (Eqs 11-14) --------------------------------------------------


def defect_matrices(
    h: float, transcription: Transcription = "hermite_simpson"
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """(Ci, Cj, Di, Dj) with the defect of one interval Delta_i = Ci x_i + Cj x_i+1 + Di u_i +
    Dj u_i+1 (Eqs 11-14 for x' = A x + B u in tau).

    Eq. 11 as printed has B(u_i + u_i+1); the Hermite midpoint is (x_i + x_i+1)/2 + h/8 (f_i -
    f_i+1), i.e. B(u_i - u_i+1). Eq. 13 as printed has A(x_i - x_i+1); the Hermite slope is
    -3/(2h)(x_i - x_i+1) - (f_i + f_i+1)/4, i.e. A(x_i + x_i+1). With the printed signs the
    defects do not vanish on an exact trajectory (test_collocation checks both). The printed
    signs (``transcription="printed"``) are what Tables 2-4 were computed with: they reproduce
    the tables' per-satellite and between-case ratios (reports/lim_bang_report.py).
    """
    A, B, eye = A_SCALED, B_SCALED, np.eye(6)
    printed = transcription == "printed"
    # x_c = 1/2 (x_i + x_j) + h/8 (A x_i + B u_i - A x_j - B u_j)
    xc_i, xc_j = 0.5 * eye + h / 8 * A, 0.5 * eye - h / 8 * A
    uc_i, uc_j = h / 8 * B, (1 if printed else -1) * h / 8 * B
    # xdot_c = 3/(2h) (x_j - x_i) - 1/4 (A x_i + B u_i + A x_j + B u_j)
    dc_i, dc_j = -1.5 / h * eye - 0.25 * A, 1.5 / h * eye + (0.25 if printed else -0.25) * A
    du = -0.25 * B
    # Delta = A x_c + B u_c - xdot_c, u_c = (u_i + u_j) / 2 (Eq. 12)
    Ci = A @ xc_i - dc_i
    Cj = A @ xc_j - dc_j
    Di = A @ uc_i + 0.5 * B - du
    Dj = A @ uc_j + 0.5 * B - du
    return Ci, Cj, Di, Dj


def defects(prob: CollocationProblem, z: NDArray) -> NDArray:
    """All defects (S, N, 6) of Eq. 14 at the interval centres, x_p0 = prob.x0[p]."""
    lay = prob.layout()
    X, U = lay.split(np.asarray(z, dtype=float))
    Xf = np.concatenate([prob.x0[:, None, :], X], axis=1)
    Ci, Cj, Di, Dj = defect_matrices(prob.h, prob.transcription)
    return (
        Xf[:, :-1] @ Ci.T + Xf[:, 1:] @ Cj.T + U[:, :-1] @ Di.T + U[:, 1:] @ Dj.T
    )  # fmt: skip


def defect_jacobian(prob: CollocationProblem) -> sp.csr_matrix:
    """The constant sparse Jacobian of ``defects`` (flattened) with respect to z."""
    lay = prob.layout()
    Ci, Cj, Di, Dj = defect_matrices(prob.h, prob.transcription)
    rows, cols, vals = [], [], []

    def put(r0: int, c0: int, M: NDArray) -> None:
        rr, cc = np.nonzero(M)
        rows.extend(r0 + rr)
        cols.extend(c0 + cc)
        vals.extend(M[rr, cc])

    for p in range(prob.n_sat):
        for i in range(prob.n_intervals):
            r0 = (p * prob.n_intervals + i) * 6
            if i > 0:
                put(r0, lay.x_index(p, i), Ci)
            put(r0, lay.x_index(p, i + 1), Cj)
            put(r0, lay.u_index(p, i), Di)
            put(r0, lay.u_index(p, i + 1), Dj)
    return sp.csr_matrix((vals, (rows, cols)), shape=(lay.n_x, lay.n_z))


def reduced_map(prob: CollocationProblem) -> tuple[NDArray, NDArray]:
    """(G, H) with a satellite's states at nodes 1..N (flattened, N*6) = G u + H x0, u its
    controls (N+1)*3: the exact solution of its defect equations (same for every satellite)."""
    Ci, Cj, Di, Dj = defect_matrices(prob.h, prob.transcription)
    N = prob.n_intervals
    Cj_inv = np.linalg.inv(Cj)
    G = np.zeros((N * 6, (N + 1) * 3))
    H = np.zeros((N * 6, 6))
    prev_G, prev_H = np.zeros((6, (N + 1) * 3)), np.eye(6)
    for i in range(N):
        # x_i+1 = -Cj^-1 (Ci x_i + Di u_i + Dj u_i+1)
        g = -Cj_inv @ (Ci @ prev_G)
        g[:, 3 * i : 3 * i + 3] += -Cj_inv @ Di
        g[:, 3 * i + 3 : 3 * i + 6] += -Cj_inv @ Dj
        hh = -Cj_inv @ Ci @ prev_H
        G[6 * i : 6 * i + 6], H[6 * i : 6 * i + 6] = g, hh
        prev_G, prev_H = g, hh
    return G, H


# --- fuel (Eq. 7) and cost (Eq. 8) ---------------------------------------------------------


def fuel_matrix(n_intervals: int, h: float) -> NDArray:
    """Q with f = u^T Q u for one satellite's controls u ((N+1)*3): Eq. 7, the exact integral
    of the squared linear interpolant, h/3 (u_i^2 + u_i u_i+1 + u_i+1^2) per interval."""
    n = n_intervals + 1
    T = np.zeros((n, n))
    for i in range(n_intervals):
        T[i, i] += h / 3
        T[i + 1, i + 1] += h / 3
        T[i, i + 1] += h / 6
        T[i + 1, i] += h / 6
    return np.kron(T, np.eye(3))


def fuel(prob: CollocationProblem, U: NDArray) -> NDArray:
    """f_p of Eq. 7 (scaled: m^2 per rad^3) for controls U (S, N+1, 3), as the printed sum."""
    U = np.asarray(U, dtype=float)
    d = U[:, 1:] - U[:, :-1]
    terms = U[:, :-1] ** 2 + d**2 / 3 + U[:, :-1] * d
    return terms.sum(axis=(1, 2)) * prob.h


def assignment_term(prob: CollocationProblem, f: NDArray) -> float:
    """The sum over pairs of |lambda_q f_p - lambda_p f_q| (Eq. 8)."""
    lam = prob.lambdas
    return float(sum(abs(lam[q] * f[p] - lam[p] * f[q]) for p, q in prob.pairs))


# --- constraints in the full space z, analytic sparse Jacobians ----------------------------


def pco_final_state(radius_m: float, phase_rad: float, sign: int = 1) -> NDArray:
    """Scaled state on the PCO at phase alpha (Eq. 19 with tau + alpha = phase)."""
    s, c = math.sin(phase_rad), math.cos(phase_rad)
    rho = radius_m
    return np.array([rho / 2 * s, rho * c, sign * rho * s, rho / 2 * c, -rho * s, sign * rho * c])


@dataclass(frozen=True)
class Constraints:
    """Equality (== 0) and inequality (>= 0) constraints of one problem on z, with sparse
    Jacobians. Lengths are divided by ``radius_m`` so every row is O(1)."""

    prob: CollocationProblem

    @property
    def _L(self) -> float:
        return self.prob.radius_m

    def _final(self, z: NDArray) -> NDArray:
        lay = self.prob.layout()
        X, _ = lay.split(z)
        return X[:, -1] / self._L

    def _final_cols(self, p: int) -> int:
        return self.prob.layout().x_index(p, self.prob.n_intervals)

    def equality(self, z: NDArray) -> NDArray:
        """Eqs 16, 20, 21 for every satellite, and Eqs 17-18 in the equality form.

        Eq. 18 (Heron: a triangle of three of the four has area rho^2) is stationary at the
        square: among rectangles inscribed in the circle (Eqs 16-17) that area is largest for
        the square, so its gradient vanishes there and an SQP linearisation is singular. The
        equivalent condition used instead: the rectangle's diagonals are perpendicular
        (``diagonals``, from the starting point); ``heron_residual`` reports Eq. 18 itself."""
        prob, xf, sg = self.prob, self._final(z), self.prob.sign
        x, y, zz, xd, yd, zd = xf.T
        rows = [y**2 + zz**2 - 1.0, yd + sg * zz, zd - sg * y, 2 * xd - sg * zd, 2 * x + yd]
        out = np.concatenate(rows)
        if prob.final == "equality":
            extra = [y.sum(), zz.sum()]
            if prob.n_sat == 4:
                (a, b), (c, d) = prob.diagonals
                extra.append((xf[a, 1:3] - xf[b, 1:3]) @ (xf[c, 1:3] - xf[d, 1:3]))
            out = np.concatenate([out, extra])
        return out

    def equality_jac(self, z: NDArray) -> sp.csr_matrix:
        prob, xf, sg, L = self.prob, self._final(z), self.prob.sign, self._L
        S = prob.n_sat
        rows, cols, vals = [], [], []
        for p in range(S):
            c0 = self._final_cols(p)
            # (row block, component, derivative)
            entries = [
                (0, 1, 2 * xf[p, 1]),
                (0, 2, 2 * xf[p, 2]),
                (1, 4, 1.0),
                (1, 2, sg),
                (2, 5, 1.0),
                (2, 1, -sg),
                (3, 3, 2.0),
                (3, 5, -sg),
                (4, 0, 2.0),
                (4, 4, 1.0),
            ]
            for blk, comp, d in entries:
                rows.append(blk * S + p)
                cols.append(c0 + comp)
                vals.append(d / L)
        r = 5 * S
        if prob.final == "equality":
            for p in range(S):
                c0 = self._final_cols(p)
                rows += [r, r + 1]
                cols += [c0 + 1, c0 + 2]
                vals += [1 / L, 1 / L]
            if S == 4:
                (a, b), (c, d) = prob.diagonals
                dab, dcd = xf[a, 1:3] - xf[b, 1:3], xf[c, 1:3] - xf[d, 1:3]
                for p, g in ((a, dcd), (b, -dcd), (c, dab), (d, -dab)):
                    c0 = self._final_cols(p)
                    rows += [r + 2, r + 2]
                    cols += [c0 + 1, c0 + 2]
                    vals += [g[0] / L, g[1] / L]
        m = r + (0 if prob.final != "equality" else (3 if S == 4 else 2))
        return sp.csr_matrix((vals, (rows, cols)), shape=(m, prob.layout().n_z))

    def inequality(self, z: NDArray) -> NDArray:
        """Eq. 15 at nodes 1..N for every pair, ((d / rho)^2 - (R_a / rho)^2), then in the
        inequality form Eq. 22 squared: D_pq^2 - side^2 (Eq. 23)."""
        prob, L = self.prob, self._L
        X, _ = prob.layout().split(z)
        r = X[:, :, :3] / L
        out = [
            ((r[p] - r[q]) ** 2).sum(axis=1) - (prob.keep_out_m / L) ** 2 for p, q in prob.pairs
        ]
        if prob.final == "inequality":
            yz = r[:, -1, 1:3]
            side2 = 2.0 - 2.0 * math.cos(2 * math.pi / prob.n_sat)
            out.append(np.array([((yz[p] - yz[q]) ** 2).sum() - side2 for p, q in prob.pairs]))
        return np.concatenate(out)

    def inequality_jac(self, z: NDArray) -> sp.csr_matrix:
        prob, L, lay = self.prob, self._L, self.prob.layout()
        X, _ = lay.split(z)
        r = X[:, :, :3] / L
        N = prob.n_intervals
        rows, cols, vals = [], [], []
        row = 0
        for p, q in prob.pairs:
            for i in range(1, N + 1):
                d = 2 * (r[p, i - 1] - r[q, i - 1]) / L
                for k in range(3):
                    rows += [row, row]
                    cols += [lay.x_index(p, i) + k, lay.x_index(q, i) + k]
                    vals += [d[k], -d[k]]
                row += 1
        if prob.final == "inequality":
            for p, q in prob.pairs:
                d = 2 * (r[p, -1, 1:3] - r[q, -1, 1:3]) / L
                for k in range(2):
                    rows += [row, row]
                    cols += [lay.x_index(p, N) + 1 + k, lay.x_index(q, N) + 1 + k]
                    vals += [d[k], -d[k]]
                row += 1
        return sp.csr_matrix((vals, (rows, cols)), shape=(row, lay.n_z))


def heron_residual(yz: NDArray, radius_m: float) -> float:
    """|A - rho^2| / rho^2 of Eq. 18 for the triangle of the first three (y, z) points."""
    area = math.sqrt(max(_heron16(yz), 0.0)) / 4
    return abs(area - radius_m**2) / radius_m**2


def _heron16(yz: NDArray) -> float:
    """16 A^2 of the triangle of three (y, z) points by Heron's formula (Eq. 18) in the
    squared-lengths form 2(a2 b2 + b2 c2 + c2 a2) - a2^2 - b2^2 - c2^2 (smooth, no roots)."""
    a2 = ((yz[0] - yz[1]) ** 2).sum()
    b2 = ((yz[0] - yz[2]) ** 2).sum()
    c2 = ((yz[1] - yz[2]) ** 2).sum()
    return float(2 * (a2 * b2 + b2 * c2 + c2 * a2) - a2**2 - b2**2 - c2**2)


# --- the solution ----------------------------------------------------------------------------


@dataclass
class CollocationSolution:
    """A solved problem: nodes tau (N+1,), states X (S, N+1, 6) with node 0, controls U
    (S, N+1, 3), all scaled; fuel per satellite (scaled and m^2/s^3); constraint residuals
    (scaled by rho); separations."""

    prob: CollocationProblem
    z: NDArray
    X: NDArray
    U: NDArray
    fuel_scaled: NDArray
    cost: float
    success: bool
    message: str
    iterations: int
    wall_s: float
    residuals: dict[str, float]
    min_node_separation_m: float
    min_interp_separation_m: float
    start: dict = field(default_factory=dict)

    @property
    def fuel_si(self) -> NDArray:
        """f_p in m^2/s^3: the integral of |u(t)|^2 dt, = omega^3 times the scaled fuel."""
        return self.fuel_scaled * self.prob.omega**3

    @property
    def max_violation(self) -> float:
        return max(self.residuals.values())

    def state_at(self, tau: float) -> NDArray:
        """States (S, 6) at tau on the Hermite cubic through the nodes (the collocation's
        own interpolant, Eq. 11)."""
        return hermite_states(self.prob, self.X, self.U, np.array([tau]))[:, 0]

    def control_at(self, tau: float) -> NDArray:
        """Controls (S, 3) at tau, linear between nodes (Eq. 6); zero outside [0, tau_f]."""
        if not 0.0 <= tau <= self.prob.tau_f:
            return np.zeros((self.prob.n_sat, 3))
        t = self.prob.tau
        return np.stack([[np.interp(tau, t, self.U[p, :, k]) for k in range(3)]
                         for p in range(self.prob.n_sat)])  # fmt: skip


def hermite_states(prob: CollocationProblem, X: NDArray, U: NDArray, taus: NDArray) -> NDArray:
    """States (S, len(taus), 6) on the piecewise Hermite cubic through the nodes' states and
    slopes A x + B u (Hargraves & Paris 1987, the interpolant behind Eq. 11)."""
    h, tau = prob.h, prob.tau
    F = X @ A_SCALED.T + U @ B_SCALED.T
    out = np.empty((prob.n_sat, len(taus), 6))
    for j, t in enumerate(taus):
        i = int(min(max(np.searchsorted(tau, t, side="right") - 1, 0), prob.n_intervals - 1))
        s = (t - tau[i]) / h
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        out[:, j] = h00 * X[:, i] + h10 * h * F[:, i] + h01 * X[:, i + 1] + h11 * h * F[:, i + 1]
    return out


def min_separation(positions: NDArray) -> tuple[float, tuple[int, int], int]:
    """Least distance over sample times between any two satellites: (d, (p, q), sample)."""
    best = (math.inf, (0, 0), 0)
    S = positions.shape[0]
    for p, q in itertools.combinations(range(S), 2):
        d = np.linalg.norm(positions[p, :, :3] - positions[q, :, :3], axis=1)
        k = int(np.argmin(d))
        if d[k] < best[0]:
            best = (float(d[k]), (p, q), k)
    return best


# --- the solver ----------------------------------------------------------------------------


SAMPLES_PER_INTERVAL = 20  # interpolated collision check between nodes
PHASE_GRID = 360  # rotations of the final polygon tried for the starting point


@dataclass(frozen=True)
class _Reduced:
    """The NLP on w = [U (S*(N+1)*3), slacks]: z(w) = Z w + z0 satisfies every defect."""

    prob: CollocationProblem
    G: NDArray
    H: NDArray
    Q: NDArray
    Z: sp.csr_matrix
    z0: NDArray
    n_slack: int

    @classmethod
    def build(cls, prob: CollocationProblem) -> _Reduced:
        G, H = reduced_map(prob)
        lay = prob.layout()
        S = prob.n_sat
        n_slack = len(prob.pairs) if prob.mu_weight > 0 else 0
        Zx = sp.block_diag([sp.csr_matrix(G)] * S)
        Zu = sp.identity(lay.n_u)
        Z = sp.vstack([Zx, Zu]).tocsr()
        z0 = np.concatenate([np.ravel((H @ prob.x0.T).T), np.zeros(lay.n_u)])
        Q = fuel_matrix(prob.n_intervals, prob.h)
        return cls(prob, G, H, Q, Z, z0, n_slack)

    def z(self, w: NDArray) -> NDArray:
        return self.Z @ w[: self.prob.layout().n_u] + self.z0

    def fuels(self, w: NDArray) -> NDArray:
        U = w[: self.prob.layout().n_u].reshape(self.prob.n_sat, -1)
        return np.einsum("pi,ij,pj->p", U, self.Q, U)

    def fuel_grads(self, w: NDArray) -> NDArray:
        U = w[: self.prob.layout().n_u].reshape(self.prob.n_sat, -1)
        return 2 * U @ self.Q

    def scale(self) -> float:
        """Cost divisor: fuel of a control of size rho over the window."""
        return self.prob.radius_m**2 * self.prob.tau_f

    def cost(self, w: NDArray) -> float:
        # The slacks are in the cost's units already (slack_rows divides the fuels).
        return self.fuels(w).sum() / self.scale() + self.prob.mu_weight * w[self.n_u :].sum()

    def cost_grad(self, w: NDArray) -> NDArray:
        g = np.zeros_like(w)
        g[: self.n_u] = self.fuel_grads(w).ravel() / self.scale()
        g[self.n_u :] = self.prob.mu_weight
        return g

    @property
    def n_u(self) -> int:
        return self.prob.layout().n_u

    def slack_rows(self, w: NDArray) -> tuple[NDArray, NDArray]:
        """s_pq -+ (lambda_q f_p - lambda_p f_q) >= 0 (scaled like the cost), and Jacobian."""
        prob, lam = self.prob, self.prob.lambdas
        f, gf = self.fuels(w) / self.scale(), self.fuel_grads(w) / self.scale()
        n = len(w)
        vals, jac = [], []
        nu1 = self.n_u // prob.n_sat
        for k, (p, q) in enumerate(prob.pairs):
            e = lam[q] * f[p] - lam[p] * f[q]
            de = np.zeros(n)
            de[p * nu1 : (p + 1) * nu1] += lam[q] * gf[p]
            de[q * nu1 : (q + 1) * nu1] -= lam[p] * gf[q]
            for sgn in (1.0, -1.0):
                row = -sgn * de
                row[self.n_u + k] = 1.0
                vals.append(w[self.n_u + k] - sgn * e)
                jac.append(row)
        return np.array(vals), np.array(jac)


def _start(prob: CollocationProblem, red: _Reduced) -> tuple[NDArray, dict]:
    """Controls of the best fixed-end minimum-fuel solution over rotations of the final
    regular polygon (PHASE_GRID) and assignments of satellites to its corners (closed form:
    per satellite f = r^T M r, r = x_f - H_N x0, M = (G_N Q^-1 G_N^T)^-1)."""
    S = prob.n_sat
    GN, HN = red.G[-6:], red.H[-6:]
    Qinv = np.linalg.inv(red.Q)
    W = GN @ Qinv @ GN.T
    M = np.linalg.inv(W)
    free = prob.x0 @ HN.T  # (S, 6): where each satellite coasts to
    phases = np.linspace(0, 2 * np.pi, PHASE_GRID, endpoint=False)
    targets = np.array([pco_final_state(prob.radius_m, a, prob.sign) for a in phases])
    r = targets[None, :, :] - free[:, None, :]
    cost = np.einsum("pai,ij,paj->pa", r, M, r)  # (S, phases)
    best = (math.inf, None, None)
    for perm in itertools.permutations(range(S)):
        tot = np.zeros(PHASE_GRID)
        for p, slot in enumerate(perm):
            idx = (np.arange(PHASE_GRID) + (slot * PHASE_GRID) // S) % PHASE_GRID
            tot += cost[p, idx]
        k = int(np.argmin(tot))
        if tot[k] < best[0]:
            best = (float(tot[k]), perm, k)
    _, perm, k = best
    U = np.zeros((S, (prob.n_intervals + 1) * 3))
    for p, slot in enumerate(perm):
        a = phases[k] + 2 * np.pi * slot / S
        rr = pco_final_state(prob.radius_m, a, prob.sign) - free[p]
        U[p] = Qinv @ GN.T @ (M @ rr)
    info = {
        "assignment": list(perm),
        "phase0_deg": float(np.degrees(phases[k])),
        "fixed_end_fuel_scaled": best[0],
    }
    return U.ravel(), info


def _assigned_start(prob: CollocationProblem, red: _Reduced, u: NDArray) -> NDArray:
    """``u`` with fuel added to each satellite, along a control that leaves its final state
    unchanged, until the fuels stand in the ratios lambda_p (for mu > 0). A minimum-fuel
    solution is a stationary point of the mu > 0 cost (wasting fuel is second order there),
    so SLSQP would not leave it on its own."""
    if prob.mu_weight <= 0:
        return u
    S = prob.n_sat
    U = u.reshape(S, -1).copy()
    GN = red.G[-6:]
    Qinv = np.linalg.inv(red.Q)
    P = np.eye(GN.shape[1]) - Qinv @ GN.T @ np.linalg.inv(GN @ Qinv @ GN.T) @ GN
    lam = np.asarray(prob.lambdas)
    f = red.fuels(u)
    goal = lam * (f / lam).max()
    n = U.shape[1] // 3
    ramp = np.repeat(np.sin(np.linspace(0, 2 * np.pi, n)), 3)  # any smooth pattern
    for p in range(S):
        d = P @ (ramp + U[p] / (np.abs(U[p]).max() + 1e-30))
        dd = d @ red.Q @ d
        extra = goal[p] - f[p]
        if extra > 0 and dd > 0:
            # f(U + c d) = f + 2c U^T Q d + c^2 d^T Q d, with U^T Q d ~ 0 at a minimum
            b = U[p] @ red.Q @ d
            c = (-b + math.sqrt(b * b + dd * extra)) / dd
            U[p] = U[p] + c * d
    return np.clip(U.ravel(), -prob.u_max, prob.u_max)


def solve(
    prob: CollocationProblem,
    warm: CollocationSolution | None = None,
    *,
    ftol: float = 1e-12,
    max_iter: int = 500,
) -> CollocationSolution:
    """Solve the NLP of ``prob`` (module docstring); ``warm``: a solution to start from
    (same layout, e.g. mu = 0 for a mu > 0 problem). ``success`` and ``residuals`` say how
    it went (``collocation_plan`` refuses a failed solve)."""
    # SLSQP's small dense LAPACK calls are ~100 times slower with a multi-threaded BLAS on
    # a loaded machine (measured: 0.17 s against 2 ms per call); one thread is fastest.
    with threadpool_limits(limits=1, user_api="blas"):
        return _solve(prob, warm, ftol, max_iter)


def _solve(
    prob: CollocationProblem, warm: CollocationSolution | None, ftol: float, max_iter: int
) -> CollocationSolution:
    t_start = time.perf_counter()
    red = _Reduced.build(prob)
    cons = Constraints(prob)
    lay = prob.layout()
    if warm is not None:
        u0, start = _assigned_start(prob, red, np.ravel(warm.U)), {"warm": True}
    else:
        u0, start = _start(prob, red)
    if prob.n_sat == 4 and prob.final == "equality":
        prob = replace(prob, diagonals=_diagonals(prob, red, u0))
        red, cons = replace(red, prob=prob), Constraints(prob)
    w0 = np.concatenate([u0, np.zeros(red.n_slack)])
    if red.n_slack:
        f0 = red.fuels(w0) / red.scale()
        lam = prob.lambdas
        w0[red.n_u :] = [abs(lam[q] * f0[p] - lam[p] * f0[q]) for p, q in prob.pairs]
    Zd = red.Z.toarray()

    def zero_pad(J: NDArray) -> NDArray:
        return np.hstack([J, np.zeros((J.shape[0], red.n_slack))]) if red.n_slack else J

    constraints = [
        {
            "type": "eq",
            "fun": lambda w: cons.equality(red.z(w)),
            "jac": lambda w: zero_pad(np.asarray(cons.equality_jac(red.z(w)) @ Zd)),
        },
        {
            "type": "ineq",
            "fun": lambda w: cons.inequality(red.z(w)),
            "jac": lambda w: zero_pad(np.asarray(cons.inequality_jac(red.z(w)) @ Zd)),
        },
    ]
    if red.n_slack:
        constraints.append(
            {
                "type": "ineq",
                "fun": lambda w: red.slack_rows(w)[0],
                "jac": lambda w: red.slack_rows(w)[1],
            }
        )
    # SLSQP works on v = w / sc: controls in radii, so its first Hessian guess (identity) is
    # the right size (unscaled, the line searches take hundreds of iterations).
    sc = np.concatenate([np.full(red.n_u, prob.radius_m), np.ones(red.n_slack)])
    lim = prob.u_max / prob.radius_m
    bounds = [(-lim, lim)] * red.n_u + [(0.0, None)] * red.n_slack
    state_rows: list[int] = []
    iterations = 0
    for _ in range(3):  # state bounds (Eq. 5): added only where the solution violates them
        cs = list(constraints)
        if state_rows:
            cs.append(_state_bound_constraint(prob, red, Zd, state_rows))
        cs = [
            {"type": c["type"], "fun": _at(c["fun"], sc), "jac": _at(c["jac"], sc, sc)} for c in cs
        ]
        res = minimize(
            _at(red.cost, sc),
            w0 / sc,
            jac=_at(red.cost_grad, sc, sc),
            method="SLSQP",
            bounds=bounds,
            constraints=cs,
            options={"ftol": ftol, "maxiter": max_iter},
        )
        iterations += int(res.nit)
        res.x = res.x * sc
        w0 = res.x
        z = red.z(res.x)
        X, _ = lay.split(z)
        lim = np.tile(prob.x_max, prob.n_sat * prob.n_intervals)
        over = np.nonzero(np.abs(X.reshape(-1)) > lim + 1e-9)[0]
        new = sorted(set(over.tolist()) - set(state_rows))
        if not new:
            break
        state_rows += new
    sol = _solution(prob, red, cons, res, iterations, time.perf_counter() - t_start, start)
    return sol


def _at(fun, sc: NDArray, out_scale: NDArray | None = None):
    """``fun`` of the scaled variables v = w / sc; with ``out_scale`` (a gradient or a
    Jacobian) its columns scaled by the chain rule."""
    if out_scale is None:
        return lambda v: fun(v * sc)
    return lambda v: fun(v * sc) * out_scale


def _diagonals(prob: CollocationProblem, red: _Reduced, u: NDArray):
    """Opposite corners of the square the controls ``u`` end on: by angle in the y-z plane."""
    X, _ = prob.layout().split(red.z(np.concatenate([u, np.zeros(red.n_slack)])))
    order = np.argsort(np.arctan2(X[:, -1, 2], X[:, -1, 1]))
    return ((int(order[0]), int(order[2])), (int(order[1]), int(order[3])))


def _state_bound_constraint(prob: CollocationProblem, red: _Reduced, Zd: NDArray, rows: list[int]):
    lim = np.tile(prob.x_max, prob.n_sat * prob.n_intervals)[rows]
    Zr = Zd[rows]
    z0 = red.z0[rows]
    pad = np.zeros((len(rows), red.n_slack))

    def fun(w: NDArray) -> NDArray:
        x = Zr @ w[: red.n_u] + z0
        return np.concatenate([lim - x, lim + x]) / prob.radius_m

    def jac(w: NDArray) -> NDArray:
        return np.vstack([np.hstack([-Zr, pad]), np.hstack([Zr, pad])]) / prob.radius_m

    return {"type": "ineq", "fun": fun, "jac": jac}


def _solution(prob, red, cons, res, iterations, wall_s, start) -> CollocationSolution:
    lay = prob.layout()
    z = red.z(res.x)
    Xn, U = lay.split(z)
    X = np.concatenate([prob.x0[:, None, :], Xn], axis=1)
    f = fuel(prob, U)
    eq = cons.equality(z)
    ineq = cons.inequality(z)
    L = prob.radius_m
    residuals = {
        **({"heron_eq18": heron_residual(Xn[:3, -1, 1:3], L)} if prob.n_sat == 4 else {}),
        "defects": float(np.abs(defects(prob, z)).max() / L),
        "final_equalities": float(np.abs(eq).max()),
        "inequalities": float(max(0.0, -ineq.min())),
        "control_bounds": float(max(0.0, np.abs(U).max() - prob.u_max) / L),
        "state_bounds": float(max(0.0, (np.abs(Xn) - prob.x_max).max()) / L),
    }
    node_sep = min_separation(X[:, 1:])[0]
    taus = np.linspace(0, prob.tau_f, prob.n_intervals * SAMPLES_PER_INTERVAL + 1)
    interp_sep = min_separation(hermite_states(prob, X, U, taus))[0]
    cost = float(f.sum() + prob.mu_weight * assignment_term(prob, f))
    return CollocationSolution(
        prob=prob,
        z=z,
        X=X,
        U=U,
        fuel_scaled=f,
        cost=cost,
        success=bool(res.success),
        message=str(res.message),
        iterations=iterations,
        wall_s=wall_s,
        residuals=residuals,
        min_node_separation_m=node_sep,
        min_interp_separation_m=interp_sep,
        start=start,
    )


def with_weights(
    prob: CollocationProblem, mu_weight: float, lambdas: tuple[float, ...] | None = None
) -> CollocationProblem:
    """The same problem with another mu and lambda_p of Eq. 8."""
    return replace(prob, mu_weight=mu_weight, lambdas=lambdas or (1.0,) * prob.n_sat)


def exact_states(prob: CollocationProblem, U: NDArray, taus: NDArray) -> NDArray:
    """States (S, len(taus), 6) of Hill's equations driven by the linearly interpolated
    control (Eq. 6) from x0, integrated exactly (the HCW STM plus the response to a ramp)."""
    taus = np.asarray(taus, dtype=float)
    out = np.empty((prob.n_sat, len(taus), 6))
    grid = prob.tau
    from scipy.linalg import expm

    # Augmented exponential of x' = A x + B u, u' = const: exact over each interval.
    for j, t in enumerate(taus):
        x = prob.x0.copy()
        for i in range(prob.n_intervals):
            lo, hi = grid[i], min(grid[i + 1], t)
            if hi <= lo:
                break
            dt = hi - lo
            M = np.zeros((12, 12))
            M[:6, :6] = A_SCALED
            M[:6, 6:9] = B_SCALED
            M[6:9, 9:12] = np.eye(3)
            E = expm(M * dt)
            for p in range(prob.n_sat):
                # [x, u, u'] with u' = (u_i+1 - u_i) / h constant on the interval
                aug = np.concatenate([x[p], U[p, i], (U[p, i + 1] - U[p, i]) / prob.h])
                x[p] = (E @ aug)[:6]
        out[:, j] = x
    return out
