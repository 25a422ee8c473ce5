"""Point-mass plus zonal (J2..J6, any subset) gravity, vectorised over many positions.

The potential is U = mu/r [1 - sum_n J_n (Re/r)^n P_n(z/r)] and the acceleration its
gradient, evaluated with the Legendre recursions for P_n and P_n' (no closed-form per degree).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from formation_guidance.constants import J_ZONAL, MU_EARTH, R_EARTH

SUPPORTED_DEGREES = (2, 3, 4, 5, 6)


@dataclass(frozen=True)
class GravityModel:
    """Gravity field: mu (m^3/s^2), Re (m) and the zonal coefficients used, keyed by degree."""

    mu: float = MU_EARTH
    re_m: float = R_EARTH
    zonals: Mapping[int, float] = field(default_factory=lambda: dict(J_ZONAL))

    @classmethod
    def with_degrees(
        cls, degrees: tuple[int, ...] | list[int], mu: float = MU_EARTH, re_m: float = R_EARTH
    ) -> GravityModel:
        """Earth's zonals for these degrees only (empty: point mass)."""
        return cls(mu=mu, re_m=re_m, zonals={int(n): J_ZONAL[int(n)] for n in degrees})

    @property
    def max_degree(self) -> int:
        return max(self.zonals, default=0)

    def coefficient_array(self) -> NDArray:
        """J_n for n = 0..max_degree (zeros where unused)."""
        J = np.zeros(self.max_degree + 1)
        for n, jn in self.zonals.items():
            J[n] = jn
        return J


def _legendre(u: NDArray, nmax: int) -> tuple[NDArray, NDArray]:
    """P_n(u) and P_n'(u) for n = 0..nmax, shape (nmax + 1, *u.shape)."""
    P = np.empty((nmax + 1, *u.shape))
    dP = np.empty_like(P)
    P[0] = 1.0
    dP[0] = 0.0
    if nmax >= 1:
        P[1] = u
        dP[1] = 1.0
    for n in range(2, nmax + 1):
        P[n] = ((2 * n - 1) * u * P[n - 1] - (n - 1) * P[n - 2]) / n
        dP[n] = n * P[n - 1] + u * dP[n - 1]
    return P, dP


def zonal_potential(r_eci_m: NDArray, model: GravityModel) -> NDArray:
    """Gravitational potential U (m^2/s^2, positive convention, a = grad U) at (..., 3)."""
    r_vec = np.asarray(r_eci_m, dtype=float)
    r = np.linalg.norm(r_vec, axis=-1)
    u = r_vec[..., 2] / r
    U = np.ones_like(r)
    if model.zonals:
        P, _ = _legendre(u, model.max_degree)
        for n, jn in model.zonals.items():
            U = U - jn * (model.re_m / r) ** n * P[n]
    return model.mu / r * U


def zonal_coefficients(model: GravityModel) -> NDArray:
    """Monomial table C (nmax + 1, 2 (nmax + 1)) of the zonal acceleration factors.

    With q = Re/r and u = z/r: sum_n J_n q^n [(n + 1) P_n(u) + u P_n'(u)] = sum C[n, k] q^n u^k
    (radial factor) and sum_n J_n q^n P_n'(u) = sum C[n, K + k] q^n u^k (polar factor), K =
    nmax + 1; the two factors of the gradient of U. Built from numpy's Legendre-to-power
    conversion, once per set of coefficients (cached, read-only).
    """
    return _coefficient_table(tuple(sorted((int(n), float(j)) for n, j in model.zonals.items())))


@functools.lru_cache(maxsize=32)
def _coefficient_table(zonals: tuple[tuple[int, float], ...]) -> NDArray:
    from numpy.polynomial import legendre, polynomial

    k = max((n for n, _ in zonals), default=0) + 1
    C = np.zeros((k, 2 * k))
    for n, jn in zonals:
        p_n = legendre.leg2poly(np.eye(k)[n])
        dp_n = polynomial.polyder(p_n)
        radial = polynomial.polyadd((n + 1) * p_n, polynomial.polymulx(dp_n))
        C[n, : radial.size] = jn * radial
        C[n, k : k + dp_n.size] = jn * dp_n
    C.setflags(write=False)
    return C


def gravity_accel(r_eci_m: NDArray, model: GravityModel, coeffs: NDArray | None = None) -> NDArray:
    """Acceleration (m/s^2) of point-mass plus zonal gravity at positions (..., 3).

    The zonal part is a double polynomial in q = Re/r and u = z/r (``zonal_coefficients``),
    evaluated with one power table and one matrix product, so a call costs a fixed, small
    number of array operations whatever the batch size. Pass ``coeffs`` to skip rebuilding
    the table (the propagator does, once per call). Keeps a floating input dtype.
    """
    r_vec = np.asarray(r_eci_m)
    if r_vec.dtype.kind != "f":
        r_vec = r_vec.astype(float)
    z = r_vec[..., 2]
    inv_r2 = 1.0 / np.einsum("...i,...i->...", r_vec, r_vec)
    inv_r = np.sqrt(inv_r2)
    mu_r3 = model.mu * inv_r2 * inv_r
    if not model.zonals:
        return -mu_r3[..., None] * r_vec
    C = zonal_coefficients(model) if coeffs is None else coeffs
    k = C.shape[0]
    # Powers of (q, u) side by side: pw[..., 0, j] = q^j, pw[..., 1, j] = u^j.
    pw = np.empty((*z.shape, 2, k), dtype=r_vec.dtype)
    pw[..., 0, 0] = 1.0
    pw[..., 1, 0] = 1.0
    pw[..., 0, 1] = model.re_m * inv_r
    pw[..., 1, 1] = z * inv_r
    for j in range(2, k):
        np.multiply(pw[..., j - 1], pw[..., 1], out=pw[..., j])
    by_u = (pw[..., 0, :] @ C.astype(r_vec.dtype, copy=False)).reshape(*z.shape, 2, k)
    factors = np.einsum("...fk,...k->...f", by_u, pw[..., 1, :])
    # grad of -mu Jn Re^n r^-(n+1) Pn(u), with grad u = e_z / r - z r_vec / r^3.
    acc = (mu_r3 * (factors[..., 0] - 1.0))[..., None] * r_vec
    acc[..., 2] -= mu_r3 * factors[..., 1] / inv_r
    return acc
