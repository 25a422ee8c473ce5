"""Vadali, Schaub & Alfriend 1999: J2-invariant initial conditions of a deputy.

Method 1 (Eqs 20-21): the deputy's mean elements are the chief's plus given geometric
differences (di, dOmega, domega, dM); its mean a and e are solved so that the mean nodal
rates and the mean (omega_dot + M_dot) (Eqs 1-3, ``mean_rates``) are equal, then mapped to
its osculating (Brouwer) state. The energy / H_z form (Eqs 17-18) solves the same two
unknowns so that the deputy's true energy and polar angular momentum differ from the
chief's by the first-order values of Eqs 17-18. Eq. 17 as printed is in canonical units
(mu = Re = 1); derived here (mean energy -mu/2a + mu J2 Re^2 (1 - 3c^2) / (4 a^3 eta^3),
rates matched to first order):

    dE = mu^3 J2 Re^2 cos^4 i (1 + 5 cos^2 i) dH_z / (5 a H_z^5),
    dH_z = -5/4 H_z tan i di                                          (Eq. 18)

Method 2 (Eqs 22-25): shooting on the nonlinear J2 model (THE propagator) for relative
motion periodic in the chief's LVLH frame after an unknown t_f near the nodal period: the
in-plane conditions of Eqs 22-23 solved (least squares) for dy_dot(0) and t_f, the rest of
the start state (method 1, or Table 3.2 for a PCO) kept; see ``method2_state`` for why not
all seven unknowns.

At small e, matching both rates needs de = eta^2 tan i di / (4 e) (Schaub & Alfriend):
method 1 with di != 0 about a near-circular chief is no small formation (0.08 for a PCO
of 1 km at e = 0.005, i = 70 deg), and with di = 0 its de ~ 0 drops the PCO's in-plane
ellipse (a pure cross-track oscillation is left). PCOs there use Sengupta's Table 3.2
(along-track rate only, ``formation_design.pco_element_differences``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation_guidance.elements import OrbitalElements
from formation_guidance.errors import PlanningError
from formation_guidance.frames import eci_from_lvlh, relative_state
from formation_guidance.gravity import GravityModel, gravity_accel, zonal_potential
from formation_guidance.mean_elements import (
    eci_from_mean_elements,
    mean_elements_from_eci,
    mean_rates,
)
from formation_guidance.propagator import propagate


@dataclass(frozen=True)
class GeometricDifferences:
    """Mean element differences given to method 1 (rad): deputy minus chief."""

    di: float = 0.0
    draan: float = 0.0
    dargp: float = 0.0
    dM: float = 0.0  # noqa: N815 (the paper's symbol)


def j2_only(model: GravityModel) -> GravityModel:
    """The model's mu, Re and J2 alone (Vadali 1999 Eqs 5-6)."""
    return GravityModel(mu=model.mu, re_m=model.re_m, zonals={2: model.zonals.get(2, 0.0)})


def _deputy_mean(chief: OrbitalElements, d: GeometricDifferences, a: float, e: float):
    return OrbitalElements(
        a, e, chief.i_rad + d.di, chief.raan_rad + d.draan, chief.argp_rad + d.dargp,
        chief.M_rad + d.dM,
    )  # fmt: skip


def _newton2(fun, x0: NDArray, steps: NDArray, what: str, max_iter: int = 30) -> NDArray:
    """Newton on two unknowns with a forward-difference Jacobian; ``steps`` scale them."""
    x = np.array(x0, dtype=float)
    for _ in range(max_iter):
        r = fun(x)
        J = np.column_stack([(fun(x + h * np.eye(2)[k]) - r) / h for k, h in enumerate(steps)])
        dx = np.linalg.solve(J, -r)
        x = x + dx
        if np.all(np.abs(dx) <= 1e-6 * steps):
            return x
    raise PlanningError(f"{what}: no solution in {max_iter} Newton steps")


def _rates(el: OrbitalElements, model: GravityModel) -> NDArray:
    raan_dot, argp_dot, M_dot = mean_rates(el, model.mu, model.zonals[2], model.re_m)
    return np.array([raan_dot, argp_dot + M_dot])


def method1_mean_elements(
    chief: OrbitalElements, d: GeometricDifferences, model: GravityModel
) -> OrbitalElements:
    """Deputy mean elements of Vadali 1999 method 1: Eqs 20-21 solved for its a and e."""
    target = _rates(chief, model)
    n = chief.mean_motion(model.mu)
    eta2 = 1 - chief.e**2
    # First-order start (Schaub & Alfriend): d eta = -eta tan i di / 4, da ~ 0.
    e_start = chief.e + (eta2 * math.tan(chief.i_rad) * d.di / (4 * chief.e) if chief.e else 0)

    if chief.e < 1e-7 and d.di != 0.0:
        raise PlanningError(
            "vadali1: matching both rates with di != 0 needs de = eta^2 tan i di / (4 e), "
            f"undefined for a circular chief (mean e = {chief.e:.3g})"
        )

    def res(x: NDArray) -> NDArray:
        if not (x[0] > 0 and 0 <= x[1] < 1):
            raise PlanningError(
                f"vadali1: rate matching left the elliptic orbits (e = {x[1]:.4g})"
            )
        return (_rates(_deputy_mean(chief, d, x[0], x[1]), model) - target) / (n * 1e-3)

    a, e = _newton2(res, np.array([chief.a_m, e_start]), np.array([1.0, 1e-7]), "vadali1")
    if not 0 <= e < 1:
        raise PlanningError(f"vadali1: rate matching needs e = {e:.4g} for di = {d.di:.4g}")
    return _deputy_mean(chief, d, a, e)


def energy_hz(x: NDArray, model: GravityModel) -> tuple[float, float]:
    """Energy (Eq. 7, J2 potential) and polar angular momentum H_z (Eq. 8) of an ECI state."""
    U = float(zonal_potential(x[:3], j2_only(model)))
    return 0.5 * float(x[3:] @ x[3:]) - U, float(np.cross(x[:3], x[3:])[2])


def eq17_18_differences(chief: OrbitalElements, di: float, model: GravityModel):
    """(dE, dH_z) of a rate-matched deputy, Eqs 17-18 in SI units (see module docstring)."""
    mu, re, j2 = model.mu, model.re_m, model.zonals[2]
    ci = math.cos(chief.i_rad)
    hz = math.sqrt(mu * chief.a_m * (1 - chief.e**2)) * ci
    dhz = -1.25 * hz * math.tan(chief.i_rad) * di
    dE = mu**3 * j2 * re**2 * ci**4 * (1 + 5 * ci**2) * dhz / (5 * chief.a_m * hz**5)
    return dE, dhz


def method1_energy_mean_elements(
    chief_x0: NDArray, chief: OrbitalElements, d: GeometricDifferences, model: GravityModel
) -> OrbitalElements:
    """Deputy mean elements of method 1 in the energy / H_z form (Eqs 17-18): its a, e so
    that its true E and H_z differ from the chief's by dE and dH_z."""
    m2 = j2_only(model)
    j2 = m2.zonals[2]
    E0, H0 = energy_hz(chief_x0, m2)
    dE, dHz = eq17_18_differences(chief, d.di, m2)
    start = method1_mean_elements(chief, d, m2)

    def res(x: NDArray) -> NDArray:
        el = _deputy_mean(chief, d, x[0], x[1])
        E, H = energy_hz(np.concatenate(eci_from_mean_elements(el, m2.mu, j2, m2.re_m)), m2)
        return np.array([(E - E0 - dE) / abs(E0) * 1e9, (H - H0 - dHz) / abs(H0) * 1e9])

    a, e = _newton2(res, np.array([start.a_m, start.e]), np.array([1.0, 1e-7]), "vadali1")
    return _deputy_mean(chief, d, a, e)


def method1_state(
    chief_x0: NDArray, d: GeometricDifferences, model: GravityModel, energy_form: bool = False
) -> tuple[NDArray, OrbitalElements, OrbitalElements]:
    """(deputy ECI state, chief mean, deputy mean) of method 1 (J2 of ``model``)."""
    m2 = j2_only(model)
    j2 = m2.zonals[2]
    chief = mean_elements_from_eci(chief_x0[:3], chief_x0[3:], m2.mu, j2, m2.re_m)
    if energy_form:
        dep = method1_energy_mean_elements(chief_x0, chief, d, m2)
    else:
        dep = method1_mean_elements(chief, d, m2)
    # Placed about the chief's true state by the difference of the two maps (which is the
    # chief's state exactly, the inverse being exact).
    x_dep = np.concatenate(eci_from_mean_elements(dep, m2.mu, j2, m2.re_m))
    return x_dep, chief, dep


@dataclass(frozen=True)
class PeriodicSolution:
    deputy_x0: NDArray  # ECI
    t_f_s: float
    residual: NDArray  # LVLH state at t_f minus at 0 [dx, dy, dz, dx_dot, dy_dot, dz_dot]
    iterations: int


def method2_state(
    chief_x0: NDArray,
    deputy_start: NDArray,
    model: GravityModel,
    max_iter: int = 20,
) -> PeriodicSolution:
    """Vadali 1999 method 2 on THE propagator with J2 only, from ``deputy_start`` (method 1,
    or Table 3.2 for a PCO): the in-plane periodicity conditions of Eqs 22-23 (dx, dy,
    dx_dot, dy_dot at t_f equal to their values at 0) in least squares (velocities over n)
    for the along-track velocity dy_dot(0) and t_f (started at the chief's nodal period);
    the rest of the start state is kept, which holds the out-of-plane state where the start
    design put it (Eqs 24-25 are that condition for dOmega = 0).

    Why two unknowns, not the paper's seven: the HCW periodic orbits form a family (any
    dx, dy, dx_dot with dy_dot = -2 n dx), so with every periodicity condition the system is
    near-singular under J2 and a Newton step wanders along the family (measured: steps of
    km). Why least squares over the four: dx and dx_dot are in quadrature, so t_f is fixed
    at any phase (dx_dot alone, the printed pair, is flat in t_f at alpha0 = 0). The
    out-of-plane periodicity error (differential nodal precession, Vadali's Fig. 6) is out
    of these unknowns' reach; all errors are in ``residual``.
    """
    m2 = j2_only(model)
    j2 = m2.zonals[2]
    chief = mean_elements_from_eci(chief_x0[:3], chief_x0[3:], m2.mu, j2, m2.re_m)
    _, argp_dot, M_dot = mean_rates(chief, m2.mu, j2, m2.re_m)
    n = argp_dot + M_dot
    t_nodal = 2 * math.pi / n  # nodal (draconitic) period of the chief
    t_f = t_nodal
    rho0 = relative_state(chief_x0, deputy_start, m2)
    a_c = gravity_accel(chief_x0[:3], m2)
    h_v, h_t = 1e-4, 1.0  # finite-difference steps: m/s of dy_dot(0), s of t_f

    def eci(rho: NDArray) -> NDArray:
        return np.concatenate(eci_from_lvlh(chief_x0[:3], chief_x0[3:], rho[:3], rho[3:], a_c))

    for it in range(1, max_iter + 1):
        kick = rho0.copy()
        kick[4] += h_v
        bodies = np.array([chief_x0, eci(rho0), eci(kick)])
        tr = propagate(bodies, 0.0, t_f + h_t, m2, t_eval=np.array([t_f, t_f + h_t]))
        (c0, x0, k0), (c1, x1, _) = tr.states
        rel, rel_k, rel_t = (
            relative_state(c0, x0, m2),
            relative_state(c0, k0, m2),
            relative_state(c1, x1, m2),
        )
        res = rel - rho0
        # In-plane periodicity (dx, dy, dx_dot, dy_dot; velocities over n, in metres), in
        # least squares: dx and dx_dot are in quadrature, so t_f is fixed at every phase.
        w = np.array([1.0, 1.0, 1 / n, 1 / n])
        r = res[[0, 1, 3, 4]] * w
        d_kick = (rel_k - rel) / h_v
        d_kick[4] -= 1.0  # the residual's dy_dot(0) moves with the unknown itself
        J = np.column_stack([d_kick[[0, 1, 3, 4]], (rel_t - rel)[[0, 1, 3, 4]] / h_t])
        step = np.linalg.lstsq(J * w[:, None], -r, rcond=None)[0]
        rho0[4] += step[0]
        t_f += step[1]
        if abs(step[0]) < 1e-9 and abs(step[1]) < 1e-6:
            return PeriodicSolution(eci(rho0), t_f, res, it)
        if not 0.5 * t_nodal < t_f < 1.5 * t_nodal:
            raise PlanningError(
                f"vadali2: the shooting diverged (t_f {t_f:.1f} s, nodal period {t_nodal:.1f} s)"
            )
    raise PlanningError(
        f"vadali2: no converged step in {max_iter} iterations (in-plane residual "
        f"{np.max(np.abs(r)):.3g} m)"
    )
