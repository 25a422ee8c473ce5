"""Point-mass plus zonal (J2..J6, any subset) gravity, vectorised over many positions.

The potential is U = mu/r [1 - sum_n J_n (Re/r)^n P_n(z/r)] and the acceleration its
gradient, evaluated with the Legendre recursions for P_n and P_n' (no closed-form per degree).
"""

from __future__ import annotations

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


def gravity_accel(r_eci_m: NDArray, model: GravityModel) -> NDArray:
    """Acceleration (m/s^2) of point-mass plus zonal gravity at positions (..., 3)."""
    r_vec = np.asarray(r_eci_m, dtype=float)
    r2 = np.einsum("...i,...i->...", r_vec, r_vec)
    r = np.sqrt(r2)
    mu_r3 = model.mu / (r2 * r)
    acc = -mu_r3[..., None] * r_vec
    if not model.zonals:
        return acc
    z = r_vec[..., 2]
    u = z / r
    P, dP = _legendre(u, model.max_degree)
    # d/dr_vec of -mu Jn Re^n r^-(n+1) Pn(u), with grad u = e_z / r - z r_vec / r^3.
    radial = np.zeros_like(r)
    polar = np.zeros_like(r)
    q = model.re_m / r
    for n, jn in model.zonals.items():
        c = jn * q**n
        radial = radial + c * ((n + 1) * P[n] + u * dP[n])
        polar = polar + c * dP[n]
    acc = acc + (mu_r3 * radial)[..., None] * r_vec
    acc[..., 2] -= mu_r3 * r * polar
    return acc
