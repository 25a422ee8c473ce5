"""Formation design in mean elements: PCO element differences with J2 rate matching.

Sengupta 2003 Table 3.2 (checked against Tables 3.3, 3.4, 4.1 in the tests) and the
desired-deputy construction of Sec. 5.3.5: the desired elements are fixed N orbits after the
start and carried back to t = 0 with the desired orbit's own mean rates (Eqs 2.15), so the
desired motion is a natural mean-element motion.

``target_mean_elements`` is the one translation "target formation -> desired deputy mean
elements" the continuous methods use, for every target type (docs/methods/lyapunov.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation_guidance.constants import MU_EARTH, R_EARTH
from formation_guidance.elements import OrbitalElements, elements_from_eci
from formation_guidance.errors import PlanningError, ScenarioError
from formation_guidance.frames import dcm_lvlh_eci, eci_from_lvlh, lvlh_from_eci, relative_state
from formation_guidance.gravity import GravityModel, gravity_accel
from formation_guidance.mean_elements import (
    J2_EARTH,
    eci_from_mean_elements,
    mean_elements_from_eci,
    mean_rates,
    propagate_mean,
)
from formation_guidance.propagator import propagate
from formation_guidance.relative_orbits import FormationSpec


def pco_element_differences(
    chief: OrbitalElements,
    radius_m: float,
    phase_rad: float,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
) -> NDArray:
    """Mean element differences [da_m, de, di, draan, dargp, dM] of a PCO (rho, alpha0).

    Sengupta 2003 Table 3.2 with M_C0, omega_C of ``chief`` (mean elements). The da row is the
    rate-matching condition Eq. 3.28a; it is zero without J2.
    """
    a, e, i, w, M0 = chief.a_m, chief.e, chief.i_rad, chief.argp_rad, chief.M_rad
    rho, a0 = radius_m, phase_rad
    de = -rho / (2 * a) * (math.sin(w + a0) + 2 * e * math.sin(M0 + w + a0))
    di = rho / a * math.cos(a0)
    draan = -rho / a * math.sin(a0) / math.sin(i)
    dM = rho / (2 * a * e) * math.cos(w + a0)
    dargp = -dM + rho / a * math.cos(i) * math.sin(a0) / math.sin(i)
    return np.array([rate_matching_da(chief, de, di, j2, re_m), de, di, draan, dargp, dM])


def rate_matching_da(
    chief: OrbitalElements, de: float, di: float, j2: float = J2_EARTH, re_m: float = R_EARTH
) -> float:
    """The da that zeroes the mean along-track drift (w + M + W cos i) for given de, di:
    Sengupta 2003 Eq. 3.28a, the da row of Table 3.2."""
    a, e, i = chief.a_m, chief.e, chief.i_rad
    eta = math.sqrt(1 - e * e)
    return (
        0.5
        * j2
        * (re_m**2 / a)
        * (3 * eta + 4)
        / eta**4
        * (-(1 - 3 * math.cos(i) ** 2) * e / eta**2 * de - math.sin(2 * i) * di)
    )


def add_differences(el: OrbitalElements, d: NDArray) -> OrbitalElements:
    """Elements plus differences [da, de, di, draan, dargp, dM]."""
    return OrbitalElements(
        el.a_m + d[0],
        el.e + d[1],
        el.i_rad + d[2],
        el.raan_rad + d[3],
        el.argp_rad + d[4],
        el.M_rad + d[5],
    )


def desired_deputy_mean_elements(
    chief_mean0: OrbitalElements,
    radius_m: float,
    phase_rad: float,
    n_orbits: float = 0.0,
    mu: float = MU_EARTH,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
) -> OrbitalElements:
    """Desired deputy mean elements at t = 0 for a PCO reached N orbits on (Sec. 5.3.5).

    e_Ddes(NT) = e_C(NT) + delta_e(rho, alpha0, NT), with e_C(NT) from the chief's mean rates
    and T its Keplerian period; then e_Ddes(0) = e_Ddes(NT) minus N T times the desired
    orbit's own mean rates. ``n_orbits = 0`` is Table 3.2 applied at t = 0.
    """
    t_N = n_orbits * 2 * math.pi * math.sqrt(chief_mean0.a_m**3 / mu)
    chief_N = propagate_mean(chief_mean0, t_N, mu, j2, re_m)
    deputy_N = add_differences(
        chief_N, pco_element_differences(chief_N, radius_m, phase_rad, j2, re_m)
    )
    return propagate_mean(deputy_N, -t_N, mu, j2, re_m)


def relative_mean_drift(
    chief: OrbitalElements, deputy: OrbitalElements, mu: float = MU_EARTH, j2: float = J2_EARTH
) -> tuple[float, float]:
    """(d RAAN/dt, d(argp + M + RAAN cos i)/dt) of deputy minus chief, rad/s (Eqs 3.28)."""
    rc, rd = mean_rates(chief, mu, j2), mean_rates(deputy, mu, j2)
    ci = math.cos(chief.i_rad)
    return rd[0] - rc[0], (rd[1] + rd[2] + rd[0] * ci) - (rc[1] + rc[2] + rc[0] * ci)


def pco_mean_elements(
    chief_r_eci_m: NDArray,
    chief_v_eci_mps: NDArray,
    params: dict,
    mu: float = MU_EARTH,
    j2: float = J2_EARTH,
    re_m: float = R_EARTH,
    n_orbits: float = 0.0,
) -> OrbitalElements:
    """Deputy mean elements of a PCO {radius_m, phase_rad} about a chief's ECI state: the
    chief's Brouwer mean elements plus Table 3.2 (at N orbits on, Sec. 5.3.5)."""
    chief = mean_elements_from_eci(chief_r_eci_m, chief_v_eci_mps, mu, j2, re_m)
    return desired_deputy_mean_elements(
        chief, params["radius_m"], params["phase_rad"], n_orbits, mu, j2, re_m
    )


# Targets given as an LVLH state (HCW forms); pco_elements and elements_delta are given in
# mean element differences.
LVLH_TARGETS = ("ato", "pco", "lvlh")
TARGET_DIFFERENCES = ("da_m", "de", "di_rad", "draan_rad", "dargp_rad", "dM_rad")


def truth_rate_matched(
    chief_x0: NDArray, deputy_x0: NDArray, t0_s: float, model: GravityModel, orbits: float = 2.0
) -> NDArray:
    """``deputy_x0`` with its along-track velocity (chief's LVLH y) corrected so that, in the
    truth model, its mean along-track drift relative to the chief is zero over ``orbits``.

    The J2 rate-matching condition (Sengupta 2003 Eq. 3.28a, Vadali 1999 Eq. 17) solved on
    the propagator itself: at e ~ 5e-4 first-order Brouwer mean elements misplace the
    matching a by metres (measured: the wrong sign for a 150 m PCO at 6778 km, 51.6 deg).
    The drift is the slope of a least-squares fit of y(t) to 1, t, sin n t, cos n t (the
    periodic part removed); it is linear in the velocity change, so one secant step."""
    n = elements_from_eci(chief_x0[:3], chief_x0[3:], model.mu).mean_motion(model.mu)
    dcm = dcm_lvlh_eci(chief_x0[:3], chief_x0[3:])
    probe = 1e-3  # m/s along-track: drift ~ 6 pi / n * probe per orbit, far above noise
    kick = deputy_x0.copy()
    kick[3:] += probe * dcm[1]
    t = t0_s + np.linspace(0.0, orbits * 2 * math.pi / n, int(120 * orbits) + 1)
    traj = propagate(np.array([chief_x0, deputy_x0, kick]), t0_s, t[-1], model, t_eval=t)
    X = traj.states  # (K, 3, 6)
    tt = t - t0_s
    basis = np.column_stack([np.ones_like(tt), tt, np.sin(n * tt), np.cos(n * tt)])
    y = np.array(
        [lvlh_from_eci(x[0, :3], x[0, 3:], x[1:, :3], x[1:, 3:])[0][:, 1] for x in X]
    )  # (K, 2) along-track positions of deputy and kicked deputy
    slopes = np.linalg.lstsq(basis, y, rcond=None)[0][1]
    dv = -slopes[0] * probe / (slopes[1] - slopes[0])
    out = deputy_x0.copy()
    out[3:] += dv * dcm[1]
    return out


def desired_initial(
    chief_x0: NDArray,
    target: FormationSpec,
    t0_s: float,
    model: GravityModel,
    n_orbits: float = 0.0,
) -> tuple[OrbitalElements, NDArray | None]:
    """The one translation "target -> desired deputy motion" of the continuous methods: the
    desired deputy's mean elements at t0_s and, where it is not their Brouwer osculating
    state, its ECI state (None otherwise). See docs/methods/lyapunov.md.

    pco_elements: the chief's mean elements plus Table 3.2, reached N orbits on (Sec. 5.3.5;
    ``pco_mean_elements``). elements_delta: the given differences added to the chief's mean
    elements (N orbits on likewise; the user's da is kept), placed about the chief's true
    state by the difference of the two mean-to-osculating maps, so the map's own metre-level
    error cancels. ato / pco with a ``design`` key: ``design_deputy`` at t0_s.
    ato / pco / lvlh otherwise: the target's LVLH state at t0_s (pco: Eq. 3.12 at phase
    n t0 + alpha0) mapped to ECI about the chief (``eci_from_lvlh``, rotating-frame velocity)
    and rate matched in the truth model (``truth_rate_matched``), so J2 does not make it
    drift and the controller does not fight J2 to hold an HCW state.
    """
    mu, re_m = model.mu, model.re_m
    j2 = model.zonals.get(2, 0.0)
    r_c, v_c = chief_x0[:3], chief_x0[3:]
    if target.type == "pco_elements":
        return pco_mean_elements(r_c, v_c, target.params, mu, j2, re_m, n_orbits), None
    if target.type == "elements_delta":
        chief = mean_elements_from_eci(r_c, v_c, mu, j2, re_m)
        t_N = n_orbits * 2 * math.pi * math.sqrt(chief.a_m**3 / mu)
        d = np.array([target.params.get(k, 0.0) for k in TARGET_DIFFERENCES])
        chief_N = propagate_mean(chief, t_N, mu, j2, re_m)
        mean0 = propagate_mean(add_differences(chief_N, d), -t_N, mu, j2, re_m)
        x_dep = np.concatenate(eci_from_mean_elements(mean0, mu, j2, re_m))
        x_chief = np.concatenate(eci_from_mean_elements(chief, mu, j2, re_m))
        return mean0, chief_x0 + (x_dep - x_chief)
    if target.type not in LVLH_TARGETS:
        raise ScenarioError(f"a '{target.type}' target maps to no desired relative motion")
    if target.params.get("design"):
        # A designed target (scenario key `design`): the designed deputy state about the
        # chief's state at t0_s, coasting from there (N orbits on does not apply).
        x0 = design_deputy(chief_x0, target, target.params["design"], model).deputy_x
        return mean_elements_from_eci(x0[:3], x0[3:], mu, j2, re_m), x0
    n = elements_from_eci(r_c, v_c, mu).mean_motion(mu)
    x = target.lvlh_state(n, t0_s)
    r_d, v_d = eci_from_lvlh(r_c, v_c, x[:3], x[3:], gravity_accel(r_c, model))
    x0 = truth_rate_matched(chief_x0, np.concatenate([r_d, v_d]), t0_s, model)
    return mean_elements_from_eci(x0[:3], x0[3:], mu, j2, re_m), x0


DESIRED_KINDS = ("truth", "mean")


@dataclass
class DesiredTrajectory:
    """The desired deputy motion from mean elements at t0_s (Sengupta 2003 Sec. 5.3.5).

    ``mean``: mean elements carried by the mean rates (Eqs 2.15), converted to osculating
    (Brouwer) at each time: the thesis's low-eccentricity implementation. ``truth``: the
    osculating state of those mean elements at t0, propagated thrust-free in the truth model
    with the one propagator: a natural motion, as the thesis needs for high eccentricity.
    Times must not decrease between calls for ``truth`` (it propagates incrementally).
    """

    mean0: OrbitalElements
    t0_s: float
    model: GravityModel
    kind: str = "truth"
    x0: NDArray | None = None  # truth: start here instead of mean0's osculating state

    def __post_init__(self) -> None:
        self._j2 = self.model.zonals.get(2, 0.0)
        self._t = self.t0_s
        self._before: tuple[float, NDArray] | None = None  # (t, x) a prefetch went on from
        if self.x0 is not None:
            self._x = np.array(self.x0, dtype=float)
            return
        r, v = eci_from_mean_elements(self.mean0, self.model.mu, self._j2, self.model.re_m)
        self._x = np.concatenate([r, v])

    def state(self, t_s: float) -> NDArray:
        """Desired ECI state [r_m, v_mps] at t_s."""
        m = self.model
        if self.kind == "mean":
            el = propagate_mean(self.mean0, t_s - self.t0_s, m.mu, self._j2, m.re_m)
            return np.concatenate(eci_from_mean_elements(el, m.mu, self._j2, m.re_m))
        if self._before is not None:
            # A prefetch went on to self._t: kept when asked for exactly that time (the same
            # propagation), else undone, so every answer is what it would have been without.
            if t_s != self._t:
                self._t, self._x = self._before
            self._before = None
        if t_s < self._t - 1e-9:
            self.__post_init__()
        if t_s > self._t:
            self._x = propagate(self._x, self._t, t_s, m).final[0]
            self._t = t_s
        return self._x.copy()

    def prefetch(self, t_s: float) -> None:
        """Propagate ahead to t_s now (``truth``; a no-op for ``mean``, which has nothing to
        carry), for a caller with time to spare before it asks for t_s: a closed loop
        between two steps. Answers stay exactly those without the prefetch (``state``)."""
        if self.kind != "truth" or self._before is not None or not t_s > self._t:
            return
        before = (self._t, self._x.copy())
        self.state(t_s)
        self._before = before

    def mean_elements(self, t_s: float) -> OrbitalElements:
        """Desired Brouwer mean elements at t_s: the mean-rate propagation (``mean``) or the
        mean elements of the propagated truth state (``truth``), so the mean-element error
        of a deputy on the desired motion is zero either way."""
        m = self.model
        if self.kind == "mean":
            return propagate_mean(self.mean0, t_s - self.t0_s, m.mu, self._j2, m.re_m)
        x = self.state(t_s)
        return mean_elements_from_eci(x[:3], x[3:], m.mu, self._j2, m.re_m)


@dataclass(frozen=True)
class FormationDrift:
    """Secular drift of a coasted formation, m per chief orbit (LVLH of the chief)."""

    along_track_m: float  # slope of the orbit-averaged y (signed)
    cross_track_m: float  # slope of the per-orbit peak |z| (signed: + grows)
    along_track_strobe_m: float  # slope of y at t0 + k T (stroboscopic, signed)


def coast_drift(
    chief_x0: NDArray,
    deputy_x0: NDArray,
    model: GravityModel,
    orbits: int = 5,
    t0_s: float = 0.0,
    samples_per_orbit: int = 120,
    period_s: float | None = None,
) -> FormationDrift:
    """Drift per orbit of a deputy coasted with the chief in ``model`` (the one propagator).

    The chief's orbit is the nodal period 2 pi / (M_dot + w_dot) of its mean elements
    (Eqs 2.15). Along-track: least-squares slope over k of y averaged over orbit k (and,
    as ``along_track_strobe_m``, of y(t0 + k T), which needs T to be the motion's own
    period); cross-track: slope of the per-orbit peak |z|. ``period_s`` replaces the nodal
    period (a window off by dT makes a spurious slope of about the y amplitude times
    dT / T: give the motion's own period, e.g. Vadali method 2's t_f, for relative orbits
    of tens of km).
    """
    j2 = model.zonals.get(2, 0.0)
    chief = mean_elements_from_eci(chief_x0[:3], chief_x0[3:], model.mu, j2, model.re_m)
    _, argp_dot, M_dot = mean_rates(chief, model.mu, j2, model.re_m)
    period = 2 * math.pi / (M_dot + argp_dot) if period_s is None else period_s
    k = int(orbits)
    if k < 2:
        raise ValueError("coast_drift needs at least 2 orbits")
    t = t0_s + np.linspace(0.0, k * period, k * samples_per_orbit + 1)
    traj = propagate(np.array([chief_x0, deputy_x0]), t0_s, t[-1], model, t_eval=t)
    rel = np.array(
        [lvlh_from_eci(x[0, :3], x[0, 3:], x[1:, :3], x[1:, 3:])[0][0] for x in traj.states]
    )
    ys, zs, strobe = [], [], rel[::samples_per_orbit, 1]
    for j in range(k):
        w = rel[j * samples_per_orbit : (j + 1) * samples_per_orbit + 1]
        ys.append(np.trapezoid(w[:, 1]) / samples_per_orbit)
        zs.append(np.max(np.abs(w[:, 2])))
    orbit = np.arange(k)
    return FormationDrift(
        float(np.polyfit(orbit, ys, 1)[0]),
        float(np.polyfit(orbit, zs, 1)[0]),
        float(np.polyfit(np.arange(k + 1), strobe, 1)[0]),
    )


# --- `formation design`: a deputy's initial state by one of four methods ---------------------

DESIGN_METHODS = ("hcw", "table32", "vadali1", "vadali2")
DESIGN_FORMATIONS = ("ato", "pco", "delta")  # delta: {di, draan, dargp, dM} (rad, mean)


@dataclass(frozen=True)
class FormationDesign:
    """A designed deputy initial state (SI, ECI) with the mean elements it came from."""

    method: str
    chief_x: NDArray
    deputy_x: NDArray
    relative_lvlh: NDArray  # (6,) [r_m, v_mps], rotating-frame velocity
    chief_mean: OrbitalElements
    deputy_mean: OrbitalElements
    predicted_drift: tuple[float, float]  # (along, cross) m per orbit, mean rates (Eqs 2.15)
    info: dict

    def to_json(self) -> dict:
        """The `formation design --json` object (docs/cli.md)."""

        def el(m: OrbitalElements) -> dict:
            keys = ("a_m", "e", "i_deg", "raan_deg", "argp_deg", "M_deg")
            vals = m.as_array()
            return {
                k: float(math.degrees(v) if k.endswith("_deg") else v)
                for k, v in zip(keys, vals, strict=True)
            }

        return {
            "method": self.method,
            "chief": {
                "r_eci_m": self.chief_x[:3].tolist(),
                "v_eci_mps": self.chief_x[3:].tolist(),
            },
            "deputy": {
                "r_eci_m": self.deputy_x[:3].tolist(),
                "v_eci_mps": self.deputy_x[3:].tolist(),
            },
            "relative_lvlh": {
                "r_m": self.relative_lvlh[:3].tolist(),
                "v_mps": self.relative_lvlh[3:].tolist(),
            },
            "mean_elements": {"chief": el(self.chief_mean), "deputy": el(self.deputy_mean)},
            "predicted_drift_m_per_orbit": {
                "along_track": self.predicted_drift[0],
                "cross_track": self.predicted_drift[1],
            },
        }


def predicted_drift(
    chief: OrbitalElements, deputy: OrbitalElements, mu: float, j2: float, re_m: float
) -> tuple[float, float]:
    """(along-track, cross-track) drift in m per chief orbit from the mean rates (Eqs 2.15):
    a d(w + M + W cos i)/dt T and a sin i dW/dt T, T the nodal period."""
    d_raan, d_lat = relative_mean_drift(chief, deputy, mu, j2)
    _, argp_dot, M_dot = mean_rates(chief, mu, j2, re_m)
    T = 2 * math.pi / (argp_dot + M_dot)
    return chief.a_m * d_lat * T, chief.a_m * math.sin(chief.i_rad) * abs(d_raan) * T


def _ato_dM(chief: OrbitalElements, separation_m: float) -> float:
    """Mean-anomaly offset putting the deputy ``separation_m`` along-track (r d(nu), with
    d nu / dM = (1 + e cos nu)^2 / eta^3)."""
    eta = math.sqrt(1 - chief.e**2)
    return separation_m * eta / (chief.a_m * (1 + chief.e * math.cos(chief.nu_rad)))


def _geometric(chief: OrbitalElements, formation: FormationSpec, j2: float, re_m: float):
    """(di, draan, dargp, dM) of a formation: Table 3.2's rows for a PCO (its de and da are
    what method 1 solves for), dM for an ATO, the given ones for delta."""
    from formation_guidance.vadali_design import GeometricDifferences

    p = formation.params
    if formation.type == "pco":
        _check_table32(chief)
        d = pco_element_differences(chief, p["radius_m"], p["phase_rad"], j2, re_m)
        return GeometricDifferences(d[2], d[3], d[4], d[5])
    if formation.type == "ato":
        return GeometricDifferences(dM=_ato_dM(chief, p["separation_m"]))
    return GeometricDifferences(p["di"], p["draan"], p["dargp"], p["dM"])


def _check_table32(chief: OrbitalElements) -> None:
    """Table 3.2's dM carries 1 / e and its dW 1 / sin i: refuse where they are undefined."""
    if chief.e < 1e-7 or math.sin(chief.i_rad) < 1e-7:
        raise PlanningError(
            f"a PCO by Table 3.2 needs a chief with e > 0 and 0 < i < 180 deg (mean e = "
            f"{chief.e:.3g}, i = {math.degrees(chief.i_rad):.4g} deg); use hcw or delta"
        )


def design_deputy(
    chief_x: NDArray, formation: FormationSpec, method: str, model: GravityModel
) -> FormationDesign:
    """A deputy's initial ECI state for ``formation`` about the chief's state ``chief_x``.

    hcw: the HCW LVLH state (ato at rest; pco Eq. 3.12 at phase alpha0), no J2 matching; for
    delta the chief's mean elements plus the differences with da = de = 0. table32: mean
    elements, Sengupta 2003 Table 3.2 (pco), dM only (ato), or the given differences with
    Table 3.2's da row (Eq. 3.28a, de = 0) (delta). vadali1: Vadali 1999 method 1 (Eqs
    20-21) on the formation's (di, dOmega, domega, dM). vadali2: method 2 (Eqs 22-25, J2
    only) from vadali1 for delta, from table32 for ato / pco (at small e method 1 of a PCO
    is no PCO: vadali_design). Mean elements: the model's J2, exact inverse.
    """
    from formation_guidance import vadali_design as vd

    if method not in DESIGN_METHODS:
        raise ScenarioError(f"design method: one of {', '.join(DESIGN_METHODS)}, got {method!r}")
    if formation.type not in DESIGN_FORMATIONS:
        raise ScenarioError(f"design formation: one of ato, pco, delta, got {formation.type!r}")
    mu, re_m = model.mu, model.re_m
    j2 = model.zonals.get(2, 0.0)
    chief_x = np.asarray(chief_x, dtype=float)
    chief = mean_elements_from_eci(chief_x[:3], chief_x[3:], mu, j2, re_m)
    info: dict = {}
    p = formation.params

    def from_mean(el: OrbitalElements) -> NDArray:
        return np.concatenate(eci_from_mean_elements(el, mu, j2, re_m))

    # vadali2 shoots from the analytic design: method 1 for delta, Table 3.2 otherwise.
    start = (
        method if method != "vadali2" else ("vadali1" if formation.type == "delta" else "table32")
    )
    if start == "hcw" and formation.type != "delta":
        n = elements_from_eci(chief_x[:3], chief_x[3:], mu).mean_motion(mu)
        x = formation.lvlh_state(n, 0.0)
        a_c = gravity_accel(chief_x[:3], model)
        x_dep = np.concatenate(eci_from_lvlh(chief_x[:3], chief_x[3:], x[:3], x[3:], a_c))
    elif start == "table32" and formation.type == "pco":
        _check_table32(chief)
        el = desired_deputy_mean_elements(chief, p["radius_m"], p["phase_rad"], 0.0, mu, j2, re_m)
        x_dep = from_mean(el)
    elif start in ("hcw", "table32"):  # delta (hcw: no matching) or ato / delta (table32)
        g = _geometric(chief, formation, j2, re_m)
        da = 0.0 if start == "hcw" else rate_matching_da(chief, 0.0, g.di, j2, re_m)
        x_dep = from_mean(add_differences(chief, np.array([da, 0, g.di, g.draan, g.dargp, g.dM])))
    else:
        x_dep, _, _ = vd.method1_state(chief_x, _geometric(chief, formation, j2, re_m), model)
    if method == "vadali2":
        sol = vd.method2_state(chief_x, x_dep, model)
        x_dep = sol.deputy_x0
        info = {"t_f_s": sol.t_f_s, "iterations": sol.iterations, "residual": sol.residual}
    deputy = mean_elements_from_eci(x_dep[:3], x_dep[3:], mu, j2, re_m)
    rel = relative_state(chief_x, x_dep, model)
    drift = predicted_drift(chief, deputy, mu, j2, re_m)
    return FormationDesign(method, chief_x, x_dep, rel, chief, deputy, drift, info)
