"""The chief's LVLH frame (x radial, y along-track, z orbit normal) and relative states.

Sengupta 2003 Eqs 3.2-3.4: position C^T (r_d - r_c); velocity is the rate seen in the
rotating frame, whose angular velocity is omega = (r_c a_n / h) x_hat + (h / r_c^2) z_hat
(a_n: the chief's acceleration along the orbit normal, zero for point-mass gravity).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from formation_guidance.gravity import GravityModel, gravity_accel


def dcm_lvlh_eci(r_c_eci_m: NDArray, v_c_eci_mps: NDArray) -> NDArray:
    """ECI -> LVLH rotation; rows x_hat, y_hat, z_hat in ECI (Sengupta 2003 Eq. 3.2 transposed).

    States (3,) give (3, 3); stacks (..., 3) give (..., 3, 3).
    """
    r = np.asarray(r_c_eci_m, dtype=float)
    h = np.cross(r, np.asarray(v_c_eci_mps, dtype=float))
    x_hat = r / np.linalg.norm(r, axis=-1, keepdims=True)
    z_hat = h / np.linalg.norm(h, axis=-1, keepdims=True)
    y_hat = np.cross(z_hat, x_hat)
    return np.stack([x_hat, y_hat, z_hat], axis=-2)


def lvlh_angular_velocity(
    r_c_eci_m: NDArray, v_c_eci_mps: NDArray, a_c_eci_mps2: NDArray | None = None
) -> NDArray:
    """Angular velocity of the LVLH frame w.r.t. ECI, in LVLH components (rad/s); (..., 3)."""
    r = np.asarray(r_c_eci_m, dtype=float)
    h_vec = np.cross(r, np.asarray(v_c_eci_mps, dtype=float))
    h = np.linalg.norm(h_vec, axis=-1)
    rn = np.linalg.norm(r, axis=-1)
    wx = np.zeros_like(rn)
    if a_c_eci_mps2 is not None:
        wx = rn * np.einsum("...i,...i->...", np.asarray(a_c_eci_mps2, dtype=float), h_vec) / h**2
    return np.stack([wx, np.zeros_like(rn), h / rn**2], axis=-1)


def lvlh_from_eci(
    r_c_eci_m: NDArray,
    v_c_eci_mps: NDArray,
    r_d_eci_m: NDArray,
    v_d_eci_mps: NDArray,
    a_c_eci_mps2: NDArray | None = None,
) -> tuple[NDArray, NDArray]:
    """Deputy position (m) and rotating-frame velocity (m/s) in the chief's LVLH frame.

    ``r_d``/``v_d`` may be (3,) or (N, 3) for N deputies of one chief, or (M, 3) pairs with
    chief stacks (M, 3). Sengupta 2003 Eqs 3.3-3.4.
    """
    C = dcm_lvlh_eci(r_c_eci_m, v_c_eci_mps)
    w = lvlh_angular_velocity(r_c_eci_m, v_c_eci_mps, a_c_eci_mps2)
    dr = np.asarray(r_d_eci_m, dtype=float) - r_c_eci_m
    dv = np.asarray(v_d_eci_mps, dtype=float) - v_c_eci_mps
    rho = np.einsum("...ij,...j->...i", C, dr)
    rho_dot = np.einsum("...ij,...j->...i", C, dv) - np.cross(w, rho)
    return rho, rho_dot


def eci_from_lvlh(
    r_c_eci_m: NDArray,
    v_c_eci_mps: NDArray,
    rho_lvlh_m: NDArray,
    rho_dot_lvlh_mps: NDArray,
    a_c_eci_mps2: NDArray | None = None,
) -> tuple[NDArray, NDArray]:
    """Exact inverse of ``lvlh_from_eci``: deputy ECI position (m) and velocity (m/s); the
    same shapes as ``lvlh_from_eci``."""
    C = dcm_lvlh_eci(r_c_eci_m, v_c_eci_mps)
    w = lvlh_angular_velocity(r_c_eci_m, v_c_eci_mps, a_c_eci_mps2)
    rho = np.asarray(rho_lvlh_m, dtype=float)
    rho_dot = np.asarray(rho_dot_lvlh_mps, dtype=float)
    r_d = r_c_eci_m + np.einsum("...i,...ij->...j", rho, C)
    v_d = v_c_eci_mps + np.einsum("...i,...ij->...j", rho_dot + np.cross(w, rho), C)
    return r_d, v_d


def relative_state(chief: NDArray, deputy: NDArray, model: GravityModel) -> NDArray:
    """Deputy LVLH state [r_m, v_mps] (6,) from ECI states (6,), or (M, 6) for M pairs (M, 6),
    Sengupta 2003 Eqs 3.3-3.4."""
    chief, deputy = np.asarray(chief, dtype=float), np.asarray(deputy, dtype=float)
    a_c = gravity_accel(chief[..., :3], model)
    rho, rho_dot = lvlh_from_eci(
        chief[..., :3], chief[..., 3:], deputy[..., :3], deputy[..., 3:], a_c
    )
    return np.concatenate([rho, rho_dot], axis=-1)


def euler_parameters_313(raan_rad: float, i_rad: float, theta_rad: float) -> NDArray:
    """Euler parameters [b0, b1, b2, b3] of the 3-1-3 rotation (RAAN, i, theta) from ECI to a
    spacecraft's own LVLH frame, theta = argp + true anomaly (Sengupta 2003 Eq. 2.29)."""
    ci, si = np.cos(i_rad / 2), np.sin(i_rad / 2)
    s, d = (raan_rad + theta_rad) / 2, (raan_rad - theta_rad) / 2
    return np.array([ci * np.cos(s), si * np.cos(d), si * np.sin(d), ci * np.sin(s)])


def euler_angles_313(dcm_lvlh_eci_: NDArray) -> tuple[float, float, float]:
    """(RAAN, i, theta) in rad of an ECI -> LVLH rotation (Sengupta 2003 Eq. 2.4); i in (0, pi)."""
    C = np.asarray(dcm_lvlh_eci_)
    raan = float(np.arctan2(C[2, 0], -C[2, 1]))
    i = float(np.arccos(np.clip(C[2, 2], -1.0, 1.0)))
    theta = float(np.arctan2(C[0, 2], C[1, 2]))
    return raan, i, theta


def dcm_from_euler_parameters(beta: NDArray) -> NDArray:
    """Rotation matrix of Euler parameters (Sengupta 2003 Eq. 2.28; its (2,1) entry is printed
    without the factor 2 and with the wrong sign: it is 2 (b1 b2 - b0 b3))."""
    b0, b1, b2, b3 = np.asarray(beta, dtype=float)
    return np.array(
        [
            [b0**2 + b1**2 - b2**2 - b3**2, 2 * (b1 * b2 + b0 * b3), 2 * (b1 * b3 - b0 * b2)],
            [2 * (b1 * b2 - b0 * b3), b0**2 - b1**2 + b2**2 - b3**2, 2 * (b2 * b3 + b0 * b1)],
            [2 * (b1 * b3 + b0 * b2), 2 * (b2 * b3 - b0 * b1), b0**2 - b1**2 - b2**2 + b3**2],
        ]
    )


def relative_euler_parameters(beta: NDArray, beta_des: NDArray) -> NDArray:
    """Error Euler parameters of the current frame w.r.t. the desired one, Sengupta 2003
    Eq. 5.3: C(dbeta) = C(beta) C(beta_des)^T."""
    b0, b1, b2, b3 = np.asarray(beta, dtype=float)
    M = np.array([[b0, b1, b2, b3], [b1, -b0, -b3, b2], [b2, b3, -b0, -b1], [b3, -b2, b1, -b0]])
    return M @ np.asarray(beta_des, dtype=float)
