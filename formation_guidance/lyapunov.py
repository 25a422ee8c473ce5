"""Lyapunov continuous-control reconfiguration, Sengupta 2003 Sec. 5.3 (Eqs 5.3-5.31).

Each spacecraft is described kinematically by r, r_dot, the angular velocity of its own LVLH
frame (Eqs 2.5b, 5.7, 5.8: omega_theta = 0, omega_h = h / r^2, omega_r = a_h / (omega_h r))
and the Euler parameters of that frame (Eq. 2.29). The control of Eqs 5.17a-c drives the
deputy's kinematic state onto the desired one. Checked against the thesis by derivation:

- Eq. 5.16c as printed (K4 dr_dd = -K3 dr_d - K7 dr) does not give Eq. 5.18; the law of
  Eq. 5.17a (dr_dd = -c1 dr_d - c2 dr) does when c1 = K7 / K4 and c2 = K3 / K4 (the printed
  c1 = K3 / K4, c2 = K7 / K4 are swapped).
- With c5 = K5 K1, Eq. 5.16a gives V_dot's first term -K1 c5 dbeta1^2 (Eq. 5.18 prints -K1 K5).
- Eq. 5.30 is dimensionally c2 = c4 / 2 = (c5 / 2)^2 = O(n^2): Eq. 5.29c is first order.
- The error Euler parameters are taken with dbeta0 >= 0 (the same rotation, the short way),
  so V and the law do not jump when an Euler parameter set changes sign.

V is weighted K4 = 1, K3 = c2, K7 = c1 and K2 = ``attitude_weight_m2``, K1 = c4 K2,
K6 = c3 K2 so every term is in m^2/s^2 (K2 = a_C^2 makes attitude errors count as arcs).
The control is in the deputy's own LVLH axes (r, theta, h); ``u_eci_mps2`` is the same in ECI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation_guidance.unit_sphere import relative_euler_parameters

# The Table 5.4 gain names, the keyword arguments of LyapunovGains.from_table.
GAIN_KEYS = ("c1_sqrt_c2", "c2_n2", "c3_sqrt_2c4", "c4_n2", "c5_n")


@dataclass(frozen=True)
class LyapunovGains:
    """Gains c1..c5 of Eqs 5.17 (1/s, 1/s^2, 1/s, 1/s^2, 1/s) and the attitude weight K2."""

    c1: float
    c2: float
    c3: float
    c4: float
    c5: float
    attitude_weight_m2: float = 1.0

    @classmethod
    def estimate(cls, n_rad_s: float, scale: float = 1.0, attitude_weight_m2: float = 1.0):
        """Eqs 5.29-5.31: natural frequency sqrt(scale) n for every channel, critical damping."""
        c2 = scale * n_rad_s**2
        c4 = 2 * c2
        return cls(
            2 * math.sqrt(c2), c2, math.sqrt(2 * c4), c4, 2 * math.sqrt(c2), attitude_weight_m2
        )

    @classmethod
    def from_table(
        cls,
        n_rad_s: float,
        c1_sqrt_c2: float,
        c2_n2: float,
        c3_sqrt_2c4: float,
        c4_n2: float,
        c5_n: float,
        attitude_weight_m2: float = 1.0,
    ):
        """Gains in the form of Sengupta 2003 Table 5.4 (multiples of n_C, n_C^2)."""
        c2 = c2_n2 * n_rad_s**2
        c4 = c4_n2 * n_rad_s**2
        return cls(
            c1_sqrt_c2 * math.sqrt(c2),
            c2,
            c3_sqrt_2c4 * math.sqrt(2 * c4),
            c4,
            c5_n * n_rad_s,
            attitude_weight_m2,
        )


# Sengupta 2003 Table 5.4, keyed by (case, final alpha0 in degrees): Table 5.4's columns.
TABLE_5_4 = {
    (1, 0): {"c1_sqrt_c2": 2.0, "c2_n2": 0.85, "c3_sqrt_2c4": 1.0, "c4_n2": 2.3, "c5_n": 2.0},
    (1, 90): {"c1_sqrt_c2": 2.1, "c2_n2": 10.0, "c3_sqrt_2c4": 1.2, "c4_n2": 2.0, "c5_n": 1.5},
    (2, 0): {"c1_sqrt_c2": 2.0, "c2_n2": 4.0, "c3_sqrt_2c4": 1.0, "c4_n2": 2.0, "c5_n": 4.0},
    (2, 90): {"c1_sqrt_c2": 2.0, "c2_n2": 5.0, "c3_sqrt_2c4": 1.0, "c4_n2": 2.0, "c5_n": 4.0},
}


@dataclass(frozen=True)
class KinematicState:
    """r (m), r_dot (m/s), omega_r, omega_h (rad/s), Euler parameters, LVLH axes in ECI."""

    r_m: float
    rdot_mps: float
    omega_r: float
    omega_h: float
    beta: tuple[float, float, float, float]
    axes: tuple[tuple[float, float, float], ...]  # rows x_hat, y_hat, z_hat (ECI)
    a_pert_lvlh: tuple[float, float, float]  # non-Keplerian gravity in (r, theta, h), m/s^2


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def kinematic_state(
    x_eci: NDArray | tuple, a_pert_eci: NDArray | tuple, u_h_mps2: float = 0.0
) -> KinematicState:
    """Kinematic state of a spacecraft from its ECI state [r, v] and perturbing acceleration.

    Eqs 5.7 and 5.8 (omega_r includes the control's normal component u_h) and Eq. 2.29 with
    the 3-1-3 angles (RAAN, i, theta) read from the LVLH axes (Eq. 2.4).
    """
    rx, ry, rz, vx, vy, vz = (float(c) for c in x_eci)
    r = math.sqrt(rx * rx + ry * ry + rz * rz)
    hv = _cross((rx, ry, rz), (vx, vy, vz))
    h = math.sqrt(_dot(hv, hv))
    xh = (rx / r, ry / r, rz / r)
    zh = (hv[0] / h, hv[1] / h, hv[2] / h)
    yh = _cross(zh, xh)
    ap = tuple(float(c) for c in a_pert_eci)
    a_l = (_dot(ap, xh), _dot(ap, yh), _dot(ap, zh))
    omega_h = h / (r * r)
    omega_r = (a_l[2] + u_h_mps2) / (omega_h * r)
    # 3-1-3 angles: z_hat = (s_i s_O, -s_i c_O, c_i); the third column = (s_t s_i, c_t s_i, c_i).
    raan = math.atan2(zh[0], -zh[1])
    inc = math.acos(max(-1.0, min(1.0, zh[2])))
    theta = math.atan2(xh[2], yh[2])
    ci, si = math.cos(inc / 2), math.sin(inc / 2)
    s, d = (raan + theta) / 2, (raan - theta) / 2
    beta = (ci * math.cos(s), si * math.cos(d), si * math.sin(d), ci * math.sin(s))
    return KinematicState(
        r, _dot((rx, ry, rz), (vx, vy, vz)) / r, omega_r, omega_h, beta, (xh, yh, zh), a_l
    )


@dataclass(frozen=True)
class LyapunovTerms:
    """Error states and V (Eq. 5.11) with its terms; V_dot of Eq. 5.18 (corrected)."""

    dbeta: tuple[float, float, float, float]  # Eq. 5.3, dbeta0 >= 0
    dw_direct: tuple[float, float, float]  # Eq. 5.12, (r, theta, h)
    dw: tuple[float, float, float]  # Eq. 5.10
    dr_m: float
    drdot_mps: float
    V_attitude: float
    V_rate: float
    V_radius: float
    V_radial_rate: float
    V_dot: float

    @property
    def V(self) -> float:
        return self.V_attitude + self.V_rate + self.V_radius + self.V_radial_rate


@dataclass(frozen=True)
class ControlResult:
    u_lvlh_mps2: tuple[float, float, float]  # deputy's own (r, theta, h) axes
    u_eci_mps2: tuple[float, float, float]
    terms: LyapunovTerms


def error_euler_parameters(beta, beta_des) -> tuple[float, float, float, float]:
    """Eq. 5.3 (C(dbeta) = C_D C_Ddes^T: the product of Eq. 3.37), sign chosen so that
    dbeta0 >= 0."""
    e = relative_euler_parameters(beta, beta_des)
    if e[0] < 0:
        return (-e[0], -e[1], -e[2], -e[3])
    return e


def lyapunov_control(
    x_dep_eci: NDArray | tuple,
    x_des_eci: NDArray | tuple,
    a_pert_dep_eci: NDArray | tuple,
    a_pert_des_eci: NDArray | tuple,
    gains: LyapunovGains,
    mu: float,
    perturbation_terms: bool = True,
) -> ControlResult:
    """Control acceleration of Sengupta 2003 Eqs 5.17a-c and the Lyapunov terms.

    ``a_pert_*`` are the non-Keplerian gravity accelerations (ECI, m/s^2) of deputy and
    desired state (the thesis's u_J2); ``perturbation_terms=False`` drops the differential
    perturbation terms as Sec. 5.4.3 tries. The desired state should be a natural motion.
    """
    des = kinematic_state(x_des_eci, a_pert_des_eci)
    dep = kinematic_state(x_dep_eci, a_pert_dep_eci)
    g = gains
    db = error_euler_parameters(dep.beta, des.beta)
    dr = dep.r_m - des.r_m
    drdot = dep.rdot_mps - des.rdot_mps
    dwh = dep.omega_h - des.omega_h
    rD, rd = dep.r_m, des.r_m
    pD = dep.a_pert_lvlh if perturbation_terms else (0.0, 0.0, 0.0)
    pd = des.a_pert_lvlh if perturbation_terms else (0.0, 0.0, 0.0)
    u_r = (
        -g.c1 * drdot
        - g.c2 * dr
        - (dep.omega_h**2 * rD - des.omega_h**2 * rd)
        - (pD[0] - pd[0])
        + (mu / rD**2 - mu / rd**2)
    )  # Eq. 5.17a
    u_t = (
        -g.c3 * dwh * rD
        - g.c4 * db[3] * rD
        - (pD[1] - rD / rd * pd[1])
        + 2 * (dep.omega_h * dep.rdot_mps - rD / rd * des.rdot_mps * des.omega_h)
    )  # Eq. 5.17b
    u_h = -g.c5 * db[1] * dep.omega_h * rD + (
        dep.omega_h * rD / (des.omega_h * rd) * pd[2] - pD[2]
    )  # Eq. 5.17c
    # omega_r of the deputy under this control (Eq. 5.8) for the error rates.
    w_r = (dep.a_pert_lvlh[2] + u_h) / (dep.omega_h * rD)
    dw_direct = (w_r - des.omega_r, 0.0, dwh)
    # Eq. 5.10: omega_D - C_rel omega_Ddes, with C_rel omega_Ddes = C_D (omega_Ddes in ECI).
    wd_eci = tuple(des.omega_r * des.axes[0][k] + des.omega_h * des.axes[2][k] for k in range(3))
    cw = tuple(_dot(dep.axes[k], wd_eci) for k in range(3))
    dw = (w_r - cw[0], -cw[1], dep.omega_h - cw[2])
    K2 = g.attitude_weight_m2
    K1 = g.c4 * K2
    terms = LyapunovTerms(
        dbeta=db,
        dw_direct=dw_direct,
        dw=dw,
        dr_m=dr,
        drdot_mps=drdot,
        V_attitude=K1 * ((1 - db[0]) ** 2 + db[1] ** 2 + db[2] ** 2 + db[3] ** 2),
        V_rate=0.5 * K2 * dwh**2,
        V_radius=0.5 * g.c2 * dr**2,
        V_radial_rate=0.5 * drdot**2,
        V_dot=-K1 * g.c5 * db[1] ** 2 - g.c3 * K2 * dwh**2 - g.c1 * drdot**2,
    )
    ax = dep.axes
    u_eci = tuple(u_r * ax[0][k] + u_t * ax[1][k] + u_h * ax[2][k] for k in range(3))
    return ControlResult((u_r, u_t, u_h), u_eci, terms)


def lyapunov_value(
    x_dep_eci: NDArray,
    x_des_eci: NDArray,
    gains: LyapunovGains,
) -> float:
    """V of Eq. 5.11 from the two ECI states alone (no perturbation needed)."""
    z = np.zeros(3)
    dep = kinematic_state(x_dep_eci, z)
    des = kinematic_state(x_des_eci, z)
    db = error_euler_parameters(dep.beta, des.beta)
    K2 = gains.attitude_weight_m2
    return (
        gains.c4 * K2 * ((1 - db[0]) ** 2 + db[1] ** 2 + db[2] ** 2 + db[3] ** 2)
        + 0.5 * K2 * (dep.omega_h - des.omega_h) ** 2
        + 0.5 * gains.c2 * (dep.r_m - des.r_m) ** 2
        + 0.5 * (dep.rdot_mps - des.rdot_mps) ** 2
    )
