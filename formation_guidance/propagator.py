"""The one propagator: chief and deputies in ECI under point-mass + zonal gravity with burns.

A burn is a constant ECI acceleration over [t_start, t_start + duration] (DESIGN.md).
Integration runs in segments split at every burn on/off time, so thrust switching is exact
for any integrator. The simulator node and every optimiser evaluate plans with this module.
Default: batched Chebyshev-Picard iteration (one CanX-4&5 orbit with two burns in ~3 ms,
~1e-7 m from an extended-precision reference); ensembles of cases run in one vectorised
call (``propagate_ensemble``). Figures: benchmarks/bench_propagator.py.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from formation_guidance import dop853_tableau
from formation_guidance.errors import PropagationError
from formation_guidance.gravity import GravityModel, gravity_accel, zonal_coefficients


@dataclass(frozen=True)
class Burn:
    """The one burn type, from planner to schedule message to simulator: a constant ECI
    acceleration (m/s^2) over [t_start_s, t_start_s + duration_s] on spacecraft ``index`` of
    the state stack (1: the deputy of a chief/deputy pair).

    ``dv_lvlh_mps`` is the LVLH impulse the burn flies when it was planned from one (Eyer &
    Damaren 2009 Eq. 6: T_on = |dv| / U_max along dv, fixed in ECI at the burn start).
    """

    index: int
    t_start_s: float
    duration_s: float
    accel_eci_mps2: tuple[float, float, float]
    dv_lvlh_mps: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        # Plain float tuples: hashable, comparable, and independent of the caller's arrays.
        object.__setattr__(self, "t_start_s", float(self.t_start_s))
        object.__setattr__(self, "duration_s", float(self.duration_s))
        object.__setattr__(self, "accel_eci_mps2", tuple(map(float, self.accel_eci_mps2)))
        if self.dv_lvlh_mps is not None:
            object.__setattr__(self, "dv_lvlh_mps", tuple(map(float, self.dv_lvlh_mps)))

    @property
    def t_end_s(self) -> float:
        return self.t_start_s + self.duration_s

    @property
    def dv_mps(self) -> float:
        """Delta-v magnitude of the burn, |a| * duration."""
        return float(np.linalg.norm(self.accel_eci_mps2)) * self.duration_s

    def on(self, index: int) -> Burn:
        """The same burn on spacecraft ``index`` of another state stack."""
        return dataclasses.replace(self, index=index)

    def within(self, t0_s: float, t1_s: float) -> Burn | None:
        """The part of the burn inside [t0_s, t1_s], or None when nothing is left."""
        lo, hi = max(self.t_start_s, t0_s), min(self.t_end_s, t1_s)
        if hi <= lo:
            return None
        return dataclasses.replace(self, t_start_s=lo, duration_s=hi - lo)


METHODS = ("picard", "dop853", "rk4", "rk4_quantised", "scipy_dop853", "taylor")


@dataclass(frozen=True)
class IntegratorSettings:
    """How to integrate.

    - ``picard`` (default): batched modified Chebyshev-Picard iteration on arcs of at most a
      third of an orbit, split exactly at burn on/off times; ``rtol`` x |r0| is the position
      tolerance of an arc (``_picard``).
    - ``dop853``: this module's batched Dormand-Prince 8(5,3) with adaptive steps
      (rtol/atol, scipy's error norm), every step landing exactly on burn on/off times.
    - ``rk4``: classical RK4, fixed ``step_s`` shortened so steps land exactly on burn times.
    - ``rk4_quantised``: RK4 on the fixed grid t0 + k step_s with burn on/off times moved to
      the grid point at or before them (switching only at step boundaries, as simple
      fixed-step simulators do); for comparison only, it is off by the quantisation.
    - ``scipy_dop853``: scipy's solve_ivp DOP853, segment by segment; an independent
      reference for tests and benchmarks.
    - ``taylor``: heyoka's compiled adaptive Taylor integrator (optional extra ``fast``,
      ``taylor_kernel``) at tolerance ``rtol``, segment by segment, case by case: ~100x
      faster than ``dop853`` on long single runs (a 20-orbit two-spacecraft coast in 3-15 ms
      here, by load; benchmarks/bench_coast.py).
    """

    method: str = "picard"
    rtol: float = 1e-12
    atol: float = 1e-6
    step_s: float = 1.0

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise PropagationError(
                f"integrator method: must be one of {', '.join(METHODS)}, got {self.method!r}"
            )
        if not (self.step_s > 0 and self.rtol > 0 and self.atol > 0):
            raise PropagationError("integrator step_s, rtol and atol must be > 0")

    def describe(self) -> str:
        if self.method == "rk4":
            return f"RK4 step={self.step_s:g}s, burns split exactly"
        if self.method == "rk4_quantised":
            return f"RK4 step={self.step_s:g}s, burns switched at step boundaries"
        if self.method == "picard":
            return f"Chebyshev-Picard rtol={self.rtol:g}, burns split exactly"
        if self.method == "taylor":
            return f"Taylor (heyoka) tol={self.rtol:g}, burns split exactly"
        name = "scipy DOP853" if self.method == "scipy_dop853" else "DOP853 (batched)"
        return f"{name} rtol={self.rtol:g} atol={self.atol:g}, burns split exactly"


# The compiled Taylor kernel at the one tolerance its callers use (the sim node's
# ``integrator: taylor``, ``formation simulate``'s coasts, benchmarks): 4.5e-6 m from an
# extended-precision reference over 20 orbits (benchmarks/bench_coast.py).
TAYLOR_INTEGRATOR = IntegratorSettings(method="taylor", rtol=1e-15)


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


@dataclass(frozen=True)
class _Segments:
    """Per-case segment plan, padded to a common count S with zero-length segments.

    bounds (M, S + 1) times from t0 to t1; thrust (M, S, N, 3) the constant thrust
    acceleration of every spacecraft over each segment.
    """

    bounds: NDArray
    thrust: NDArray


def _case_segments(
    n_sc: int,
    t0: float,
    t1: float,
    burns: Sequence[Burn],
    extra_cuts: NDArray,
    step_s: float,
    names: Sequence[str] | None = None,
) -> tuple[NDArray, NDArray]:
    """Segment bounds and thrust of one case; ``step_s`` > 0 quantises burn times to the grid."""
    cuts = {float(t) for t in extra_cuts if t0 < t < t1}
    timed = []
    for k, b in enumerate(burns):
        if not 0 <= b.index < n_sc:
            raise PropagationError(f"burn {k}: index {b.index} but only {n_sc} spacecraft")
        who = names[b.index] if names else f"spacecraft {b.index}"
        values = (b.t_start_s, b.duration_s, *b.accel_eci_mps2)
        if len(b.accel_eci_mps2) != 3 or not np.all(np.isfinite(values)):
            raise PropagationError(f"burn {k} of {who}: times and accel_eci_mps2 must be finite")
        if b.duration_s < 0:
            raise PropagationError(f"burn {k} of {who}: duration_s must be >= 0")
        ta, tb = b.t_start_s, b.t_end_s
        if step_s > 0:
            ta = t0 + np.floor((ta - t0) / step_s + 1e-9) * step_s
            tb = t0 + np.floor((tb - t0) / step_s + 1e-9) * step_s
        timed.append((ta, tb, b))
        cuts.update(t for t in (ta, tb) if t0 < t < t1)
    # t0 and t1 always bound at least one (possibly empty) segment.
    bounds = np.array([t0, *sorted(cuts), t1], dtype=float)
    thrust = np.zeros((bounds.size - 1, n_sc, 3))
    mids = 0.5 * (bounds[:-1] + bounds[1:])
    for ta, tb, b in timed:
        on = (ta <= mids) & (mids < tb)
        thrust[on, b.index] += b.accel_eci_mps2
    return bounds, thrust


def _segments(
    n_sc: int,
    t0: float,
    t1: float,
    burns_per_case: Sequence[Sequence[Burn]],
    extra_cuts: NDArray,
    quantise_s: float,
    names: Sequence[str] | None = None,
) -> _Segments:
    cases = [
        _case_segments(n_sc, t0, t1, b, extra_cuts, quantise_s, names) for b in burns_per_case
    ]
    n_seg = max(c[1].shape[0] for c in cases)
    bounds = np.full((len(cases), n_seg + 1), float(t1))
    thrust = np.zeros((len(cases), n_seg, n_sc, 3))
    for m, (b, th) in enumerate(cases):
        bounds[m, : b.size] = b
        thrust[m, : th.shape[0]] = th
    return _Segments(bounds, thrust)


def _tableau(method: str) -> tuple[NDArray, NDArray, NDArray | None, NDArray | None]:
    """Butcher tableau (A, B) and DOP853's two error weightings (None for RK4)."""
    if method == "dop853":
        return dop853_tableau.tableau()
    A = np.zeros((4, 4))
    A[1, 0] = A[2, 1] = 0.5
    A[3, 2] = 1.0
    return A, np.array([1.0, 2.0, 2.0, 1.0]) / 6.0, None, None


MAX_STEPS = 10_000_000
PICARD_NODES = 24  # Chebyshev-Lobatto nodes per arc: 25 samples, degree-24 acceleration
PICARD_ARC_ORBITS = 1.0 / 3.0  # longest arc, in orbital periods (convergence and accuracy)
PICARD_MAX_ITER = 40
PICARD_MIN_ARC = 1e-9  # shortest arc, as a fraction of the longest: below it the run fails


@functools.lru_cache(maxsize=8)
def _picard_matrices(n_nodes: int) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Chebyshev-Lobatto nodes tau (K+1,) on [-1, 1] and, for samples f at the nodes, the
    matrices giving int_{-1}^{tau_j} f (Iv), the double integral (Ix), and the Chebyshev
    coefficients of f (to_coef). Exact for polynomials of degree <= K."""
    from numpy.polynomial import chebyshev

    k = n_nodes
    tau = -np.cos(np.pi * np.arange(k + 1) / k)
    vander = chebyshev.chebvander(tau, k)  # (K+1, K+1), T_j(tau_i)
    to_coef = np.linalg.inv(vander)
    once = np.empty((k + 1, k + 1))
    twice = np.empty((k + 1, k + 1))
    for j in range(k + 1):
        c1 = chebyshev.chebint(np.eye(k + 1)[j], lbnd=-1)
        once[:, j] = chebyshev.chebval(tau, c1)
        twice[:, j] = chebyshev.chebval(tau, chebyshev.chebint(c1, lbnd=-1))
    mats = (tau, once @ to_coef, twice @ to_coef, to_coef)
    for m in mats:
        m.setflags(write=False)  # shared through the cache
    return mats


def _who(names: Sequence[str] | None, n_cases: int, case: int, sc: int) -> str:
    who = names[sc] if names else f"spacecraft {sc}"
    return f"{who} (case {case})" if n_cases > 1 else who


def _worst(bad: NDArray) -> tuple[int, int]:
    """(case, spacecraft) of the largest entry of bad (M, N, ...), NaN counting as largest."""
    b = np.nan_to_num(bad.reshape(*bad.shape[:2], -1).max(axis=-1), nan=np.inf)
    m, n = np.unravel_index(int(np.argmax(b)), b.shape)
    return int(m), int(n)


def _stiffness(y: NDArray, model: GravityModel) -> NDArray:
    """sqrt(|a| / |r|) (rad/s, the local dynamical rate) of states (..., 6); NaN -> inf."""
    with np.errstate(all="ignore"):
        r = np.linalg.norm(y[..., :3], axis=-1)
        a = np.linalg.norm(gravity_accel(y[..., :3], model), axis=-1)
        return np.nan_to_num(np.sqrt(a / r), nan=np.inf)


@dataclass
class _Arc:
    """One Picard arc for all cases: end states, truncation estimate (M,), failure marker."""

    x: NDArray
    v: NDArray
    tail_m: NDArray  # (M, N)
    bad: NDArray | None  # (M, N, 3) badness when the arc failed, None on success
    calls: int


def _picard_arc(
    x0: NDArray, v0: NDArray, w: NDArray, thrust: NDArray, accel, still_m: float
) -> _Arc:
    """Picard iteration on one arc of half-length w (M,) from x0, v0 (M, N, 3)."""
    tau, int_v, int_x, to_coef = _picard_matrices(PICARD_NODES)
    n_nodes = tau.size

    def integral(mat: NDArray, acc: NDArray) -> NDArray:
        return (mat @ acc.reshape(n_nodes, -1)).reshape(acc.shape)

    wt = w[None, :, None, None] * (tau + 1.0)[:, None, None, None]
    ww = (w * w)[None, :, None, None]
    drift = x0[None] + wt * v0[None]
    X = drift + 0.5 * wt * wt * (accel(x0) + thrust)[None]
    calls = 1
    prev = np.inf
    # Nodes far out (apogee) cannot settle below the rounding of their own |r|.
    still_m = max(still_m, 16 * np.finfo(float).eps * float(np.abs(x0).max()))
    with np.errstate(all="ignore"):
        for it in range(PICARD_MAX_ITER):
            acc = accel(X) + thrust
            calls += 1
            X_new = drift + ww * integral(int_x, acc)
            delta = np.abs(X_new - X)
            moved = float(delta.max())
            X = X_new
            if moved <= still_m:
                break
            # Non-finite, or growing after the first few passes: the arc is too long.
            if not np.isfinite(moved) or (it >= 6 and moved > 2.0 * prev):
                return _Arc(x0, v0, np.full(x0.shape[:2], np.inf), delta.max(axis=0), calls)
            prev = moved
        else:
            return _Arc(x0, v0, np.full(x0.shape[:2], np.inf), delta.max(axis=0), calls)
        acc = accel(X) + thrust
        calls += 1
        if not np.all(np.isfinite(acc)):
            return _Arc(x0, v0, np.full(x0.shape[:2], np.inf), np.abs(acc).max(axis=0), calls)
        # Position error of truncating the acceleration series: w^2 x its last coefficients.
        tail = np.abs(integral(to_coef, acc)[-2:]).max(axis=(0, 3)) * (w * w)[:, None]
        V = v0[None] + w[None, :, None, None] * integral(int_v, acc)
        X = drift + ww * integral(int_x, acc)
    return _Arc(X[-1], V[-1], tail, None, calls)


def _picard(
    y0: NDArray,
    seg: _Segments,
    model: GravityModel,
    settings: IntegratorSettings,
    names: Sequence[str] | None = None,
) -> tuple[NDArray, int, int]:
    """Modified Chebyshev-Picard iteration (Bai & Junkins 2011), batched over cases.

    A segment is covered by arcs of at most PICARD_ARC_ORBITS of the shortest local orbital
    time scale 2 pi min(sqrt(r^3/mu), r/|v|). On an arc, positions at K+1 Chebyshev-Lobatto
    nodes are iterated, v = v0 + w int a, x = x0 + w (tau + 1) v0 + w^2 int int a (w = half
    the arc), until the nodes stop moving: each pass is ONE gravity call over all nodes of all
    cases. An arc that does not converge, or whose acceleration series is not resolved (last
    Chebyshev coefficients times w^2 above rtol |r|, e.g. near the perigee of an eccentric
    orbit), is halved and redone; after an arc with a large margin the next one doubles
    again. Returns states at the bounds, gravity calls, and point evaluations (calls x nodes).
    """
    n_nodes = PICARD_NODES + 1
    m_cases, n_sc = y0.shape[:2]
    n_seg = seg.thrust.shape[1]
    coeffs = zonal_coefficients(model)

    def accel(r: NDArray) -> NDArray:
        return gravity_accel(r, model, coeffs)

    states = np.empty((m_cases, n_seg + 1, n_sc, 6))
    states[:, 0] = y0
    r_max = float(np.linalg.norm(y0[..., :3], axis=-1).max())
    tol_m = settings.rtol * r_max
    # Converged when nodes move less than 1% of the tolerance, or than rounding of |r|.
    still_m = max(0.01 * tol_m, 16 * np.finfo(float).eps * r_max)
    x, v = y0[..., :3].copy(), y0[..., 3:].copy()
    calls = points = 0
    for k in range(n_seg):
        t_a = seg.bounds[:, k]
        length = seg.bounds[:, k + 1] - t_a
        longest = float(length.max())
        if longest > 0:
            thrust = seg.thrust[:, k]
            r = np.linalg.norm(x, axis=-1)
            with np.errstate(all="ignore"):
                scale = np.minimum(np.sqrt(r**3 / model.mu), r / np.linalg.norm(v, axis=-1))
            max_arc = PICARD_ARC_ORBITS * 2 * np.pi * float(scale.min())
            max_frac = min(1.0, max_arc / longest) if np.isfinite(max_arc) else 1.0
            frac, step = 0.0, max_frac
            while frac < 1.0:
                df = 1.0 - frac if step >= (1.0 - frac) * (1 - 1e-12) else step
                arc = _picard_arc(x, v, 0.5 * length * df, thrust, accel, still_m)
                calls += arc.calls
                points += 1 + (arc.calls - 1) * n_nodes
                if arc.bad is None and not np.any(arc.tail_m > tol_m):
                    x, v, frac = arc.x, arc.v, frac + df
                    if np.all(arc.tail_m < tol_m * 2.0**-26):
                        step = min(2 * df, max_frac)
                    continue
                if df < PICARD_MIN_ARC * max_frac:
                    # Name the spacecraft whose arc failed, else the stiffest one.
                    bad = arc.bad if arc.bad is not None else arc.tail_m[..., None]
                    if np.all(np.isfinite(bad)):
                        bad = _stiffness(np.concatenate([x, v], axis=-1), model)[..., None]
                    m, n = _worst(bad)
                    t = float(t_a[m] + frac * length[m])
                    raise PropagationError(
                        f"integration failed, the dynamics are not smooth or not finite: "
                        f"{_who(names, m_cases, m, n)} at t={t:.3f}s, |r|="
                        f"{float(np.linalg.norm(x[m, n])):.6g} m",
                        spacecraft=names[n] if names else n,
                        t_s=t,
                    )
                step = 0.5 * df
        states[:, k + 1, :, :3] = x
        states[:, k + 1, :, 3:] = v
    return states, calls, points


RK4_MAX_OMEGA_H = 0.5


def _rate2(y: NDArray, dy: NDArray) -> NDArray:
    """|dv/dt| / |r| of states (M, N, 6) with derivatives dy: the squared dynamical rate."""
    r2 = np.einsum("...i,...i->...", y[..., :3], y[..., :3])
    a2 = np.einsum("...i,...i->...", dy[..., 3:], dy[..., 3:])
    return np.sqrt(a2 / r2)


def _integrate(
    y0: NDArray,
    seg: _Segments,
    model: GravityModel,
    settings: IntegratorSettings,
    names: Sequence[str] | None = None,
) -> tuple[NDArray, int, int]:
    """States (M, S + 1, N, 6) at every segment bound, RHS calls and evaluations per case.

    All M cases advance together, each with its own time, step and segment, so gravity is
    one vectorised call over all M * N spacecraft per stage. A step never crosses a segment
    bound: it is shortened to land on it, so thrust is constant within every step. DOP853
    steps are accepted or rejected per case with scipy's error norm (Hairer's DOP853).
    """
    A, B, E5, E3 = _tableau("dop853" if settings.method == "dop853" else "rk4")
    adaptive = E5 is not None
    n_stages = B.size
    m_cases, n_sc = y0.shape[:2]
    n_seg = seg.thrust.shape[1]
    coeffs = zonal_coefficients(model)
    cases = np.arange(m_cases)
    dtype = y0.dtype

    def rhs(y: NDArray, thrust: NDArray, out: NDArray) -> NDArray:
        out[..., :3] = y[..., 3:]
        out[..., 3:] = gravity_accel(y[..., :3], model, coeffs) + thrust
        return out

    def fail(what: str, bad: NDArray) -> PropagationError:
        m, n = _worst(bad)
        return PropagationError(
            f"{what}: {_who(names, m_cases, m, n)} at t={float(t[m]):.3f}s",
            spacecraft=names[n] if names else n,
            t_s=float(t[m]),
        )

    y = y0.copy()
    t = seg.bounds[:, 0].astype(dtype)
    k_seg = np.zeros(m_cases, dtype=int)
    states = np.empty((m_cases, n_seg + 1, n_sc, 6), dtype=dtype)
    states[:, 0] = y0
    bounds = seg.bounds.astype(dtype)
    thrust = seg.thrust.astype(dtype)
    K = np.empty((n_stages + 1, m_cases, n_sc, 6), dtype=dtype)
    K_flat = K.reshape(n_stages + 1, -1)  # a view: stage combinations are matrix products
    cur_thrust = thrust[cases, 0]
    rhs(y, cur_thrust, K[0])
    evals = 1
    if adaptive:
        # Start at 1% of the shortest r/|v| (a few s in LEO); the control grows it fast.
        r_over_v = np.linalg.norm(y[..., :3], axis=-1) / np.linalg.norm(y[..., 3:], axis=-1)
        h = np.minimum(0.01 * r_over_v.min(axis=1), 60.0).astype(dtype)
    else:
        h = np.full(m_cases, settings.step_s, dtype=dtype)
    scale_shape = (m_cases, 1, 1)
    n_comp = n_sc * 6
    active = np.ones(m_cases, dtype=bool)
    for _ in range(MAX_STEPS):
        # Cases whose time reached their next bound move on (several for empty segments).
        while True:
            nxt = np.minimum(k_seg + 1, n_seg)
            arrived = active & (t >= bounds[cases, nxt])
            if not arrived.any():
                break
            k_seg[arrived] += 1
            states[cases[arrived], k_seg[arrived]] = y[arrived]
            active = k_seg < n_seg
        if not active.any():
            break
        new_thrust = thrust[cases, np.minimum(k_seg, n_seg - 1)]
        K[0][..., 3:] += new_thrust - cur_thrust  # first-same-as-last, under the new thrust
        cur_thrust = new_thrust
        t_next = bounds[cases, np.minimum(k_seg + 1, n_seg)]
        remaining = np.where(active, t_next - t, 0.0)
        if adaptive:
            h_try = np.minimum(h, remaining)
        else:
            n_steps = np.maximum(np.ceil(remaining / settings.step_s - 1e-9), 1.0)
            h_try = remaining / n_steps
        lands = h_try >= remaining
        hh = h_try.reshape(scale_shape)
        with np.errstate(all="ignore"):
            if not adaptive:
                omega2 = _rate2(y, K[0])
            for s in range(1, n_stages):
                dy = (A[s, :s] @ K_flat[:s]).reshape(y.shape)
                y_s = y + hh * dy
                rhs(y_s, cur_thrust, K[s])
                if not adaptive:
                    omega2 = np.maximum(omega2, _rate2(y_s, K[s]))
            y_new = y + hh * (B @ K_flat[:n_stages]).reshape(y.shape)
            rhs(y_new, cur_thrust, K[n_stages])
        evals += n_stages
        if adaptive:
            with np.errstate(all="ignore"):
                scale = settings.atol + settings.rtol * np.maximum(np.abs(y), np.abs(y_new))
                err5 = ((E5 @ K_flat).reshape(y.shape) / scale).reshape(m_cases, -1)
                err3 = ((E3 @ K_flat).reshape(y.shape) / scale).reshape(m_cases, -1)
                e5 = np.einsum("ij,ij->i", err5, err5)
                e3 = np.einsum("ij,ij->i", err3, err3)
                denom = e5 + 0.01 * e3
                err = np.where(denom > 0, h_try * e5 / np.sqrt(denom * n_comp), 0.0)
            # A non-finite stage is treated as a failed step (shorter steps may avoid it);
            # it is an error only when the step size collapses.
            err = np.where(np.isfinite(err), err, np.inf)
            accept = err < 1.0
            with np.errstate(divide="ignore"):
                factor = np.clip(0.9 * err ** (-1.0 / 8.0), 0.2, 10.0)
            factor = np.where(accept, factor, np.minimum(factor, 1.0))
            h = np.where(accept & lands, np.maximum(h, h_try * factor), h_try * factor)
            tiny = active & (h < 1e-9 * np.maximum(1.0, np.abs(t)))
            if np.any(tiny):
                bad = np.where(tiny[:, None], _stiffness(y, model), 0.0)
                raise fail("step size underflow, the dynamics are not smooth or not finite", bad)
        else:
            accept = np.ones(m_cases, dtype=bool)
            if not np.all(np.isfinite(y_new)):
                raise fail("state became non-finite", np.where(np.isfinite(y_new), 0.0, np.inf))
            # A fixed step has no error estimate: refuse steps that do not resolve the local
            # dynamical rate (omega h > 0.5; LEO at 10 s steps has 0.01), e.g. near r = 0.
            omega_h = np.nan_to_num(np.sqrt(omega2) * h_try[:, None], nan=np.inf)
            if np.any(active[:, None] & (omega_h > RK4_MAX_OMEGA_H)):
                raise fail(
                    f"RK4 step {settings.step_s:g} s does not resolve the dynamics "
                    f"(omega h > {RK4_MAX_OMEGA_H})",
                    np.where(active[:, None], omega_h, 0.0),
                )
        acc_idx = np.flatnonzero(accept & active)
        y[acc_idx] = y_new[acc_idx]
        K[0][acc_idx] = K[n_stages][acc_idx]
        t[acc_idx] = np.where(lands[acc_idx], t_next[acc_idx], t[acc_idx] + h_try[acc_idx])
    else:
        raise PropagationError(f"more than {MAX_STEPS} steps")
    return states, evals // n_stages, evals


def _scipy_case(
    y0: NDArray,
    seg: _Segments,
    model: GravityModel,
    settings: IntegratorSettings,
    names: Sequence[str] | None = None,
) -> tuple[NDArray, int]:
    """scipy DOP853 per segment, one case (seg has M = 1): the independent reference.

    scipy.integrate is imported here, not at module load: it costs ~0.4 s of every process.
    """
    from scipy.integrate import solve_ivp

    n_sc = y0.shape[1]
    bounds, thrust = seg.bounds[0], seg.thrust[0]
    states = np.empty((1, bounds.size, n_sc, 6))
    states[0, 0] = y0[0]
    y = y0[0].ravel()
    evals = 0
    for k, (ta, tb) in enumerate(itertools.pairwise(bounds)):
        if tb > ta:

            def f(_t, yy, th=thrust[k]):
                s = yy.reshape(n_sc, 6)
                return np.concatenate([s[:, 3:], gravity_accel(s[:, :3], model) + th], 1).ravel()

            with np.errstate(all="ignore"):
                sol = solve_ivp(
                    f, (ta, tb), y, method="DOP853", rtol=settings.rtol, atol=settings.atol
                )
            if sol.status != 0 or not np.all(np.isfinite(sol.y[:, -1])):
                n = int(np.argmax(_stiffness(sol.y[:, -1].reshape(n_sc, 6), model)))
                raise PropagationError(
                    f"integration failed ({sol.message}): {_who(names, 1, 0, n)} "
                    f"at t={float(sol.t[-1]):.3f}s",
                    spacecraft=names[n] if names else n,
                    t_s=float(sol.t[-1]),
                )
            y, evals = sol.y[:, -1], evals + sol.nfev
        states[0, k + 1] = y.reshape(n_sc, 6)
    return states, evals


def _check_times(t0_s: float, t1_s: float) -> None:
    if not (np.isfinite(t0_s) and np.isfinite(t1_s)):
        raise PropagationError(f"t0_s and t1_s must be finite, got {t0_s}, {t1_s}")
    if not t1_s >= t0_s:
        raise PropagationError(f"t1_s ({t1_s}) is before t0_s ({t0_s})")


def _check_input(
    y0: NDArray, t0_s: float, t1_s: float, names: Sequence[str] | None
) -> Sequence[str] | None:
    _check_times(t0_s, t1_s)
    if y0.ndim != 3 or y0.shape[2] != 6:
        raise PropagationError(f"states0 must be (N, 6) per case, got {y0.shape[1:]}")
    if names is not None and len(names) != y0.shape[1]:
        raise PropagationError(f"{len(names)} names for {y0.shape[1]} spacecraft")
    if not np.all(np.isfinite(y0)):
        m, n = _worst(np.where(np.isfinite(y0), 0.0, np.inf))
        raise PropagationError(
            f"initial state is not finite: {_who(names, y0.shape[0], m, n)} at t={t0_s:.3f}s",
            spacecraft=names[n] if names else n,
            t_s=t0_s,
        )
    return names


def _run(
    y0: NDArray,
    t0_s: float,
    t1_s: float,
    model: GravityModel,
    burns_per_case: Sequence[Sequence[Burn]],
    settings: IntegratorSettings,
    extra_cuts: NDArray,
    names: Sequence[str] | None = None,
) -> tuple[NDArray, NDArray, int, int]:
    """(bounds (M, S+1), states at bounds (M, S+1, N, 6), RHS calls, RHS evaluations)."""
    names = _check_input(y0, t0_s, t1_s, names)
    quantise = settings.step_s if settings.method == "rk4_quantised" else 0.0
    seg = _segments(y0.shape[1], t0_s, t1_s, burns_per_case, extra_cuts, quantise, names)
    if settings.method == "taylor":
        from formation_guidance import taylor_kernel  # heyoka is loaded only when asked for

        runs = []
        for m in range(y0.shape[0]):
            st, steps, t_fail = taylor_kernel.propagate_segments(
                y0[m], seg.bounds[m], seg.thrust[m], model, settings.rtol
            )
            if t_fail is not None:
                # The spacecraft whose last state is not finite, else the stiffest one.
                last = st[np.flatnonzero(~np.all(np.isnan(st), axis=(1, 2)))[-1]]
                n = int(np.argmax(_stiffness(last, model)))
                raise PropagationError(
                    f"integration failed, the dynamics are not smooth or not finite: "
                    f"{_who(names, y0.shape[0], m, n)} at t={t_fail:.3f}s",
                    spacecraft=names[n] if names else n,
                    t_s=t_fail,
                )
            runs.append((st, steps))
        steps = sum(r[1] for r in runs)
        return seg.bounds, np.stack([r[0] for r in runs]), steps, steps
    if settings.method == "scipy_dop853":
        runs = [
            _scipy_case(
                y0[m : m + 1],
                _Segments(seg.bounds[m : m + 1], seg.thrust[m : m + 1]),
                model,
                settings,
                names,
            )
            for m in range(y0.shape[0])
        ]
        evals = sum(r[1] for r in runs)
        return seg.bounds, np.concatenate([r[0] for r in runs]), evals, evals
    run = _picard if settings.method == "picard" else _integrate
    states, calls, evals = run(y0, seg, model, settings, names)
    if not np.all(np.isfinite(states)):  # never hand back a silent wrong state
        m, n = _worst(np.where(np.isfinite(states), 0.0, np.inf).transpose(0, 2, 1, 3))
        raise PropagationError(
            f"state became non-finite: {_who(names, y0.shape[0], m, n)}",
            spacecraft=names[n] if names else n,
        )
    return seg.bounds, states, calls, evals


def propagate(
    states0: NDArray,
    t0_s: float,
    t1_s: float,
    model: GravityModel,
    burns: Sequence[Burn] = (),
    settings: IntegratorSettings | None = None,
    t_eval: NDArray | None = None,
    names: Sequence[str] | None = None,
) -> Trajectory:
    """Propagate N spacecraft (states0: (N, 6) or (6,)) from t0_s to t1_s.

    Returns the states at ``t_eval`` (within [t0, t1]; steps land on each) or, without it,
    at t0 and t1. ``rhs_evals`` counts right-hand-side evaluations of the whole state stack
    (a Picard pass over 25 nodes counts 25); ``info["rhs_calls"]`` the vectorised calls.
    Raises PropagationError, naming the spacecraft (``names`` or its index) and the time,
    when a state becomes non-finite or the integration fails; it never returns such a state.
    """
    settings = settings or IntegratorSettings()
    y0 = np.atleast_2d(np.asarray(states0, dtype=float))
    _check_times(t0_s, t1_s)
    t_out = np.array([t0_s, t1_s]) if t_eval is None else np.asarray(t_eval, dtype=float)
    if t_out.size and not (t_out.min() >= t0_s and t_out.max() <= t1_s):
        raise PropagationError(f"t_eval times must lie within [{t0_s}, {t1_s}]")
    bounds, states, calls, evals = _run(
        y0[None], t0_s, t1_s, model, [burns], settings, t_out, names
    )
    idx = np.searchsorted(bounds[0], t_out)
    # The last bound of a run may be repeated padding; searchsorted finds the first copy.
    info = {"integrator": settings.describe(), "rhs_calls": calls}
    return Trajectory(t_out.copy(), states[0, idx], evals, info)


ENSEMBLE_INTEGRATOR = IntegratorSettings(method="dop853", rtol=1e-13, atol=1e-8)


def propagate_ensemble(
    states0: NDArray,
    t0_s: float,
    t1_s: float,
    model: GravityModel,
    burns: Sequence[Sequence[Burn]],
    settings: IntegratorSettings | None = None,
    names: Sequence[str] | None = None,
) -> NDArray:
    """Final states (M, N, 6) of M independent cases: states0 (M, N, 6), or (N, 6) shared by
    all cases, and one burn list per case.

    Default ``ENSEMBLE_INTEGRATOR`` (batched DOP853): with burn times that differ between
    cases, per-case adaptive steps beat Picard arcs, whose arcs and iterations are set by
    the worst case. One batched integration: every case keeps its own steps and burn
    segmentation, and each stage evaluates gravity for all M * N spacecraft at once. Each
    case agrees with ``propagate`` of that case to the integrators' tolerance (measured:
    ~2e-6 m after one orbit; benchmarks/bench_propagator.py).
    """
    settings = settings or ENSEMBLE_INTEGRATOR
    y0 = np.asarray(states0, dtype=float)
    if y0.ndim == 2:
        y0 = np.broadcast_to(y0, (len(burns), *y0.shape)).copy()
    if y0.ndim != 3 or y0.shape[2] != 6:
        raise PropagationError(f"states0 must be (M, N, 6) or (N, 6), got {y0.shape}")
    if len(burns) != y0.shape[0]:
        raise PropagationError(f"{len(burns)} burn lists for {y0.shape[0]} cases")
    _, states, _, _ = _run(y0, t0_s, t1_s, model, burns, settings, np.empty(0), names)
    return states[:, -1]


REFERENCE_INTEGRATOR = IntegratorSettings(method="dop853", rtol=1e-17, atol=1e-14)


def extended_precision_available() -> bool:
    """True where numpy's longdouble is wider than float64 (x86 Linux: 64-bit mantissa)."""
    return bool(np.finfo(np.longdouble).eps < 1e-18)


def propagate_reference(
    states0: NDArray,
    t0_s: float,
    t1_s: float,
    model: GravityModel,
    burns: Sequence[Burn] = (),
    names: Sequence[str] | None = None,
) -> NDArray:
    """Final states (N, 6) from this module's DOP853 in numpy longdouble at rtol 1e-17.

    A reference for tests and benchmarks, slow (~0.2 s per orbit): float64 integrators
    accumulate ~2e-6 m of round-off over one LEO orbit at rtol 1e-13, this one ~1e-9 m
    (checked against rtol 1e-16). Where longdouble is float64 (``extended_precision_available``
    False) it is only as good as a float64 DOP853.
    """
    y0 = np.atleast_2d(np.asarray(states0, dtype=float)).astype(np.longdouble)
    _, states, _, _ = _run(
        y0[None], t0_s, t1_s, model, [burns], REFERENCE_INTEGRATOR, np.empty(0), names
    )
    return states[0, -1].astype(float)
