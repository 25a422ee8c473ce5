"""Optional compiled kernel of the propagator: heyoka's adaptive Taylor integrator.

heyoka (the ``fast`` extra) compiles the equations of motion of N spacecraft under the same
point-mass + zonal gravity as ``gravity.gravity_accel`` (the same monomial table,
``gravity.zonal_coefficients``) to machine code with LLVM, and integrates them with an
adaptive Taylor method of order ~20 at tolerance ``tol`` (relative and absolute). Thrust is
a runtime parameter per spacecraft, constant over each segment between burn on/off times,
so switching is exact as in the numpy integrators. The numpy DOP853 stays the reference:
test_propagator compares the two.

Compiling takes about a second the first time a system (N spacecraft, zonal set, tolerance)
is seen on a machine; heyoka then keeps the object code in its disk cache
(``~/.cache/heyoka``), and a process builds it again in ~0.05 s. The first compile is
announced on stderr (a marker file per system beside heyoka's cache tells the two apart).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from formation_guidance.errors import PropagationError
from formation_guidance.gravity import GravityModel, zonal_coefficients


def available() -> bool:
    """True when heyoka is installed (``pip install formation-guidance[fast]``)."""
    return importlib.util.find_spec("heyoka") is not None


def _import() -> Any:
    try:
        import heyoka
    except ImportError as exc:
        raise PropagationError(
            "integrator method 'taylor' needs heyoka: pip install 'formation-guidance[fast]'"
        ) from exc
    return heyoka


def _equations(hy: Any, n_sc: int, mu: float, re_m: float, C: NDArray) -> list:
    """(state variable, derivative) pairs of n_sc spacecraft; thrust in par[3k .. 3k + 2].

    The zonal part as in gravity.gravity_accel: with q = Re/r and u = z/r, radial factor
    sum C[n, j] q^n u^j and polar factor sum C[n, K + j] q^n u^j.
    """
    k_deg = C.shape[0]
    names = [f"{c}{k}" for k in range(n_sc) for c in ("x", "y", "z", "vx", "vy", "vz")]
    vs = hy.make_vars(*names)
    out = []
    for k in range(n_sc):
        x, y, z, vx, vy, vz = vs[6 * k : 6 * k + 6]
        inv_r = 1.0 / hy.sqrt(x * x + y * y + z * z)
        mu_r3 = mu * inv_r * inv_r * inv_r
        q, u = re_m * inv_r, z * inv_r
        qp, up = [1.0, q], [1.0, u]
        for _ in range(2, k_deg):
            qp.append(qp[-1] * q)
            up.append(up[-1] * u)
        radial = polar = 0.0
        for n in range(k_deg):
            for j in range(k_deg):
                if C[n, j] != 0:
                    radial = radial + float(C[n, j]) * qp[n] * up[j]
                if C[n, k_deg + j] != 0:
                    polar = polar + float(C[n, k_deg + j]) * qp[n] * up[j]
        f = mu_r3 * (radial - 1.0)
        ax = f * x + hy.par[3 * k]
        ay = f * y + hy.par[3 * k + 1]
        az = f * z - mu_r3 * polar / inv_r + hy.par[3 * k + 2]
        out += [(x, vx), (y, vy), (z, vz), (vx, ax), (vy, ay), (vz, az)]
    return out


@functools.lru_cache(maxsize=8)
def _integrator(thread: int, n_sc: int, mu: float, re_m: float, zonals: tuple, tol: float) -> Any:
    """The compiled integrator of one system, kept per thread (its state is reset by every
    call of ``propagate_segments``; another thread gets its own, ~0.05 s from the cache)."""
    hy = _import()
    C = zonal_coefficients(GravityModel(mu=mu, re_m=re_m, zonals=dict(zonals)))
    key = hashlib.sha256(repr((n_sc, mu, re_m, zonals, tol, hy.__version__)).encode()).hexdigest()
    marker = Path(hy.llvm_state.get_diskcache_path()) / f"formation_{key[:16]}.built"
    first = not marker.exists()
    if first:
        print(
            f"formation: compiling the Taylor integrator for {n_sc} spacecraft (heyoka; "
            "once per machine, about a second; cached)...",
            file=sys.stderr,
            flush=True,
        )
    t = time.perf_counter()
    ta = hy.taylor_adaptive(
        _equations(hy, n_sc, mu, re_m, C),
        np.zeros(6 * n_sc),
        tol=tol,
        pars=np.zeros(3 * n_sc),
        compact_mode=True,  # compiles in ~1 s instead of ~5 s; runs ~2x slower, still ms
    )
    if first:
        try:
            marker.parent.mkdir(parents=True, exist_ok=True)
            marker.write_text(f"compiled in {time.perf_counter() - t:.1f} s\n")
        except OSError:
            pass  # an unwritable cache only means the notice is shown again
    return ta


def propagate_segments(
    y0: NDArray, bounds: NDArray, thrust: NDArray, model: GravityModel, tol: float
) -> tuple[NDArray, int, float | None]:
    """States (S + 1, N, 6) of one case at segment bounds (S + 1,), thrust (S, N, 3) constant
    over each segment; the number of Taylor steps; and the time at which the integration
    failed (non-finite state, step collapse), else None. After a failure the states from
    that segment on are NaN, the last state reached in the failing segment's row."""
    n_sc = y0.shape[0]
    zonals = tuple(sorted((int(n), float(j)) for n, j in model.zonals.items()))
    ta = _integrator(
        threading.get_ident(), n_sc, float(model.mu), float(model.re_m), zonals, float(tol)
    )
    ta.time = float(bounds[0])
    ta.state[:] = np.asarray(y0, dtype=float).ravel()
    states = np.full((bounds.size, n_sc, 6), np.nan)
    states[0] = y0
    steps = 0
    done = _import().taylor_outcome.time_limit
    for k in range(bounds.size - 1):
        if bounds[k + 1] > bounds[k]:
            ta.pars[:] = thrust[k].ravel()
            with np.errstate(all="ignore"):
                outcome = ta.propagate_until(float(bounds[k + 1]))
            steps += int(outcome[3])
            if outcome[0] != done:
                states[k + 1] = ta.state.reshape(n_sc, 6)
                return states, steps, float(ta.time)
        states[k + 1] = ta.state.reshape(n_sc, 6)
    return states, steps, None
