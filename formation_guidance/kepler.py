"""Kepler's equation and anomaly conversions, vectorised, for 0 <= e < 0.99."""

import numpy as np
from numpy.typing import ArrayLike, NDArray


def eccentric_from_mean(M: ArrayLike, e: ArrayLike, tol: float = 1e-14) -> NDArray:
    """Solve Kepler's equation E - e sin E = M for E (rad) by safeguarded Newton.

    Starts from E = M + e sin M for e < 0.8 and E = pi otherwise (reduced M), which converges
    monotonically for every 0 <= e < 1; typically 3-6 iterations.
    """
    M = np.asarray(M, dtype=float)
    e = np.asarray(e, dtype=float)
    Mr = np.remainder(M + np.pi, 2.0 * np.pi) - np.pi  # in [-pi, pi)
    E = np.where(e < 0.8, Mr + e * np.sin(Mr), np.pi * np.sign(Mr + (Mr == 0)))
    for _ in range(50):
        f = E - e * np.sin(E) - Mr
        dE = f / (1.0 - e * np.cos(E))
        E = E - dE
        if np.all(np.abs(dE) < tol):
            break
    return E + (M - Mr)


def true_from_eccentric(E: ArrayLike, e: ArrayLike) -> NDArray:
    """True anomaly (rad) from eccentric anomaly, in the same revolution."""
    E = np.asarray(E, dtype=float)
    e = np.asarray(e, dtype=float)
    turns = 2.0 * np.pi * np.round(E / (2.0 * np.pi))
    Er = E - turns  # in [-pi, pi]: the half-angle arctan2 below is valid only there
    nu = 2.0 * np.arctan2(np.sqrt(1.0 + e) * np.sin(Er / 2), np.sqrt(1.0 - e) * np.cos(Er / 2))
    return nu + turns


def eccentric_from_true(nu: ArrayLike, e: ArrayLike) -> NDArray:
    """Eccentric anomaly (rad) from true anomaly, in the same revolution."""
    nu = np.asarray(nu, dtype=float)
    e = np.asarray(e, dtype=float)
    turns = 2.0 * np.pi * np.round(nu / (2.0 * np.pi))
    nur = nu - turns  # in [-pi, pi]: the half-angle arctan2 below is valid only there
    E = 2.0 * np.arctan2(np.sqrt(1.0 - e) * np.sin(nur / 2), np.sqrt(1.0 + e) * np.cos(nur / 2))
    return E + turns


def mean_from_eccentric(E: ArrayLike, e: ArrayLike) -> NDArray:
    """Mean anomaly (rad) from eccentric anomaly (Kepler's equation)."""
    E = np.asarray(E, dtype=float)
    return E - np.asarray(e, dtype=float) * np.sin(E)


def true_from_mean(M: ArrayLike, e: ArrayLike) -> NDArray:
    """True anomaly (rad) from mean anomaly."""
    return true_from_eccentric(eccentric_from_mean(M, e), e)


def mean_from_true(nu: ArrayLike, e: ArrayLike) -> NDArray:
    """Mean anomaly (rad) from true anomaly."""
    return mean_from_eccentric(eccentric_from_true(nu, e), e)
