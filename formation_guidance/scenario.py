"""Scenario YAML (DESIGN.md schema): load, validate with messages naming the bad key, resolve.

``load_scenario`` accepts a built-in name (see ``builtin_scenarios``), a path, or a dict.
``initial_states`` gives the (1 + N, 6) ECI stack [chief, deputies...] at t = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from formation_guidance import methods
from formation_guidance.constants import J_ZONAL, MU_EARTH, R_EARTH
from formation_guidance.elements import OrbitalElements, eci_from_elements, elements_from_eci
from formation_guidance.errors import ScenarioError
from formation_guidance.frames import eci_from_lvlh
from formation_guidance.gravity import SUPPORTED_DEGREES, GravityModel, gravity_accel
from formation_guidance.lyapunov import GAIN_KEYS
from formation_guidance.problem import GuidanceSpec, Thruster
from formation_guidance.relative_orbits import FormationSpec

SCENARIO_DIR = Path(__file__).parent / "scenarios"
MIN_PERIGEE_ALT_M = 100e3


@dataclass(frozen=True)
class NavigationSpec:
    """Navigation error of one spacecraft's published state: zero-mean Gaussian, independent
    per ECI component, sigmas in m and m/s (0 = exact)."""

    pos_sigma_m: float = 0.0
    vel_sigma_mps: float = 0.0

    @property
    def exact(self) -> bool:
        return self.pos_sigma_m == 0.0 and self.vel_sigma_mps == 0.0


@dataclass(frozen=True)
class DeputySpec:
    name: str
    initial: FormationSpec
    target: FormationSpec | None
    thruster: Thruster
    navigation: NavigationSpec = NavigationSpec()
    fuel_ratio: float = 1.0  # lambda_p of Lim & Bang 2008 Eq. 8 (collocation)


# The PCO's tilt to the horizontal (y-z) plane is fixed by Hill's equations: atan(1/2).
PCO_INCLINATION_DEG = math.degrees(math.atan(0.5))


@dataclass(frozen=True)
class FormationTarget:
    """``formation_target``: every deputy on one PCO of ``radius_m``, a regular polygon in
    the horizontal plane (Lim & Bang 2008 Sec. 3.2); ``sign`` +1 for +26.56 deg, -1 for
    -26.56 deg; ``constraints`` equality (Eqs 16-18) or inequality (Eq. 22), None: by count."""

    type: str
    radius_m: float
    sign: int
    constraints: str | None = None


@dataclass(frozen=True)
class ManeuverSpec:
    """What guidance does: method, horizon (periods or duration_s), tolerances, options."""

    method: str = "stm"
    periods: float | None = 1.0
    duration_s: float | None = None
    pos_tol_m: float = 2.5
    vel_tol_mps: float = 0.1
    options: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class MissionPhase:
    """One reconfiguration of a mission (issue 16 item 7): the target and manoeuvre of
    ``scenario`` (method, window, tolerances, options), planned at ``t_start_s`` after
    ``coast_s`` in the formation reached before; the spacecraft, orbit and force model are the
    mission's."""

    scenario: Scenario
    coast_s: float
    t_start_s: float  # the plan epoch (s from the mission's epoch)
    window_s: float

    @property
    def name(self) -> str:
        return self.scenario.name

    @property
    def t_final_s(self) -> float:
        return self.t_start_s + self.window_s


@dataclass(frozen=True)
class Mission:
    """``mission``: reconfigurations flown one after the other in one flight, each formation
    held (coasted) for a number of chief orbits before the next, ``final_coast_s`` after the
    last. The timeline is fixed at t = 0: phase k starts at the sum of the coasts and windows
    before it (chief orbits at t = 0, as ``maneuver.periods``)."""

    phases: tuple[MissionPhase, ...]
    final_coast_s: float

    @property
    def t_end_s(self) -> float:
        return self.phases[-1].t_final_s + self.final_coast_s


@dataclass(frozen=True)
class Scenario:
    name: str
    chief_name: str
    chief_r_eci_m: NDArray
    chief_v_eci_mps: NDArray
    deputies: tuple[DeputySpec, ...]
    maneuver: ManeuverSpec
    gravity: GravityModel
    source: dict[str, Any] = field(default_factory=dict, compare=False)
    chief_navigation: NavigationSpec = NavigationSpec()
    navigation_seed: int = 0
    formation_target: FormationTarget | None = None
    mission: Mission | None = None

    def navigation(self, name: str) -> NavigationSpec:
        """Navigation error spec of a spacecraft (chief or deputy) by name."""
        if name == self.chief_name:
            return self.chief_navigation
        return self.deputy(name).navigation

    @property
    def chief_elements(self) -> OrbitalElements:
        return elements_from_eci(self.chief_r_eci_m, self.chief_v_eci_mps, self.gravity.mu)

    @property
    def mean_motion(self) -> float:
        """HCW rate n = sqrt(mu / a^3) of the chief's osculating a at t = 0 (rad/s)."""
        return self.chief_elements.mean_motion(self.gravity.mu)

    @property
    def period_s(self) -> float:
        return 2.0 * math.pi / self.mean_motion

    @property
    def t_final_s(self) -> float:
        m = self.maneuver
        if m.duration_s is not None:
            return float(m.duration_s)
        return float(m.periods) * self.period_s

    @property
    def spacecraft_names(self) -> list[str]:
        return [self.chief_name] + [d.name for d in self.deputies]

    def deputy(self, name: str | None = None) -> DeputySpec:
        if name is None:
            return self.deputies[0]
        for d in self.deputies:
            if d.name == name:
                return d
        raise ScenarioError(f"deputy '{name}' is not in scenario '{self.name}'")

    def deputy_index(self, name: str) -> int:
        """Index of a deputy in the state stack (the chief is 0)."""
        return 1 + [d.name for d in self.deputies].index(self.deputy(name).name)

    def guidance_spec(self, deputy: str | None = None, method: str | None = None) -> GuidanceSpec:
        """The onboard guidance task of one deputy (the scenario's method unless ``method``):
        the one place a scenario is translated for the planners and executives. The window is
        fixed to the scenario's ``t_final_s`` (periods of the chief's orbit at t = 0)."""
        if self.mission is not None:
            names = ", ".join(p.name for p in self.mission.phases)
            raise ScenarioError(
                f"scenario '{self.name}' is a mission of {len(self.mission.phases)} "
                f"reconfigurations ({names}), flown phase after phase by formation-guidance "
                "(docs/soak.md); plan, simulate or demo one of them"
            )
        d = self.deputy(deputy)
        if d.target is None:
            raise ScenarioError(f"deputy '{d.name}' has no target")
        m = self.maneuver
        return GuidanceSpec(
            deputy=d.name,
            method=method or m.method,
            target=d.target,
            thruster=d.thruster,
            gravity=self.gravity,
            duration_s=self.t_final_s,
            periods=None,
            pos_tol_m=m.pos_tol_m,
            vel_tol_mps=m.vel_tol_mps,
            options=dict(m.options),
            chief=self.chief_name,
            name=self.name,
            initial=d.initial,
        )

    def phase_spec(
        self, k: int, deputy: str | None = None, method: str | None = None
    ) -> GuidanceSpec:
        """The guidance task of phase ``k`` of the mission for one deputy: the phase
        scenario's target and manoeuvre, this scenario's thruster, force model and chief, the
        window fixed to the phase's ``window_s``."""
        assert self.mission is not None
        phase = self.mission.phases[k]
        d = self.deputy(deputy)
        spec = phase.scenario.guidance_spec(d.name, method)
        return replace(
            spec,
            thruster=d.thruster,
            gravity=self.gravity,
            duration_s=phase.window_s,
            chief=self.chief_name,
            initial=None,  # the start is the state reached, not a formation of the phase
        )

    def initial_states(self) -> NDArray:
        """ECI states (1 + N, 6) of the chief and every deputy at t = 0."""
        rows = [np.concatenate([self.chief_r_eci_m, self.chief_v_eci_mps])]
        a_c = gravity_accel(self.chief_r_eci_m, self.gravity)
        for d in self.deputies:
            rows.append(self._deputy_initial(d, a_c))
        return np.array(rows)

    def _deputy_initial(self, d: DeputySpec, a_c: NDArray) -> NDArray:
        spec = d.initial
        if spec.type == "eci":
            return np.concatenate([spec.params["r_eci_m"], spec.params["v_eci_mps"]])
        if spec.type == "pco_elements":
            from formation_guidance.formation_design import pco_mean_elements
            from formation_guidance.mean_elements import eci_from_mean_elements

            j2, mu, re_m = self.gravity.zonals.get(2, 0.0), self.gravity.mu, self.gravity.re_m
            el = pco_mean_elements(
                self.chief_r_eci_m, self.chief_v_eci_mps, spec.params, mu, j2, re_m
            )
            return np.concatenate(eci_from_mean_elements(el, mu, j2, re_m))
        if spec.type == "elements_delta":
            el = self.chief_elements
            p = spec.params
            r, v = eci_from_elements(
                OrbitalElements(
                    el.a_m + p["da_m"],
                    el.e + p["de"],
                    el.i_rad + p["di_rad"],
                    el.raan_rad + p["draan_rad"],
                    el.argp_rad + p["dargp_rad"],
                    el.M_rad + p["dM_rad"],
                ),
                self.gravity.mu,
            )
            return np.concatenate([r, v])
        if spec.params.get("design"):
            from formation_guidance.formation_design import design_deputy

            chief = np.concatenate([self.chief_r_eci_m, self.chief_v_eci_mps])
            return design_deputy(chief, spec, spec.params["design"], self.gravity).deputy_x
        x = spec.lvlh_state(self.mean_motion, 0.0)
        r, v = eci_from_lvlh(self.chief_r_eci_m, self.chief_v_eci_mps, x[:3], x[3:], a_c)
        return np.concatenate([r, v])


# --- the key table: one declaration per section, used to validate and to write the docs ------


class _Required:
    def __repr__(self) -> str:
        return "required"


REQUIRED: Any = _Required()  # Key.default of a key that must be given


@dataclass(frozen=True)
class Key:
    """One scenario key: its kind, range, default and meaning.

    ``kind``: number, integer, string, name (identifier-like), bool, choice, method, vector3,
    zonals, mapping (of ``section``), list (of ``section``), formation, or refused (the
    key is recognised but not implemented; ``doc`` says why). ``default`` is the value of an
    absent key (None: none); ``shown`` is how the docs state a default the code derives.
    """

    name: str
    kind: str
    doc: str
    default: Any = None
    lo: float | None = None
    lo_open: bool = False
    hi: float | None = None
    choices: tuple[str, ...] = ()
    section: str = ""
    shown: str = ""

    @property
    def unit(self) -> str:
        """The SI unit the name's suffix declares (DESIGN.md Conventions)."""
        for suffix, unit in UNIT_SUFFIXES:
            if self.name.endswith(suffix):
                return unit
        return ""


UNIT_SUFFIXES = (
    ("_mps2", "m/s^2"),
    ("_mps", "m/s"),
    ("_kg", "kg"),
    ("_deg", "deg"),
    ("_s", "s"),
    ("_m", "m"),
)


@dataclass(frozen=True)
class Section:
    """The keys of one mapping in the document; ``path`` is how the docs name it."""

    path: str
    doc: str
    keys: tuple[Key, ...]

    def key(self, name: str) -> Key:
        return next(k for k in self.keys if k.name == name)


# maneuver keys the ManeuverSpec holds itself; every other maneuver key is an option.
MANEUVER_FIELDS = ("method", "periods", "duration_s", "pos_tol_m", "vel_tol_mps")
_POS = {"lo": 0.0, "lo_open": True}
NAVIGATION_KEY = Key(
    "navigation", "mapping", "navigation error of its published state", section="navigation",
    shown="{}",
)  # fmt: skip

SECTIONS: dict[str, Section] = {
    s.path: s
    for s in (
        Section(
            "scenario",
            "The document: a mapping with these keys.",
            (
                Key(
                    "name",
                    "string",
                    "scenario name (plans and results carry it)",
                    shown="file stem",
                ),
                Key("description", "string", "one line for `formation scenarios`"),
                Key("chief", "mapping", "the chief's orbit at t = 0", REQUIRED, section="chief"),
                Key(
                    "deputies",
                    "list",
                    "the deputies, at least one",
                    REQUIRED,
                    section="deputies[k]",
                ),
                Key("maneuver", "mapping", "what guidance does", section="maneuver", shown="{}"),
                Key("gravity", "mapping", "the force model", section="gravity", shown="{}"),
                Key(
                    "navigation_seed",
                    "integer",
                    "seed of the navigation-error generator",
                    0,
                    lo=0.0,
                ),
                Key(
                    "formation_target",
                    "mapping",
                    "every deputy to one polygon PCO at once (Lim & Bang 2008; method "
                    "collocation); the deputies then need no target",
                    section="formation_target",
                ),
                Key(
                    "mission",
                    "mapping",
                    "reconfigurations flown one after the other in one flight (issue 16 item "
                    "7); then maneuver and the deputies' targets come from the phases",
                    section="mission",
                ),
            ),
        ),
        Section(
            "mission",
            "`mission`: the phases in order, each a reconfiguration defined by a scenario "
            "(its target and maneuver; the spacecraft, orbit and gravity are this one's); the "
            "run ends final_coast_periods after the last window.",
            (
                Key(
                    "phases",
                    "list",
                    "the reconfigurations, at least one",
                    REQUIRED,
                    section="mission.phases[k]",
                ),
                Key(
                    "final_coast_periods",
                    "number",
                    "chief orbits (at t = 0) coasted in the last formation",
                    0.0,
                    lo=0.0,
                ),
            ),
        ),
        Section(
            "mission.phases[k]",
            "One reconfiguration: planned from the states reached once the coast is over, "
            "judged at the end of its window.",
            (
                Key(
                    "scenario",
                    "string",
                    "built-in name or path (relative: to this file) of a scenario giving each "
                    "deputy of this one (by name) a target, with a method the guidance node "
                    "flies as burns (stm, stm_corrected, gauss_impulsive, vadali_multi_impulse)",
                    REQUIRED,
                ),
                Key(
                    "coast_periods",
                    "number",
                    "chief orbits (at t = 0) coasted in the formation before it",
                    0.0,
                    lo=0.0,
                ),
            ),
        ),
        Section(
            "chief",
            "Osculating elements at t = 0 (this form, or the state form below). Give a_m or "
            "perigee_alt_m, and M_deg or nu_deg, not both of a pair.",
            (
                Key("name", "name", "spacecraft name", "chief"),
                Key("perigee_alt_m", "number", "perigee altitude above re_m (or a_m)"),
                Key("a_m", "number", "semi-major axis (or perigee_alt_m)", **_POS),
                Key("e", "number", "eccentricity", REQUIRED, lo=0.0, hi=1.0),
                Key("i_deg", "number", "inclination", REQUIRED, lo=0.0, hi=180.0 + 1e-12),
                Key("raan_deg", "number", "right ascension of the ascending node", 0.0),
                Key("argp_deg", "number", "argument of perigee", 0.0),
                Key("M_deg", "number", "mean anomaly (or nu_deg)", 0.0),
                Key("nu_deg", "number", "true anomaly (or M_deg)"),
                NAVIGATION_KEY,
            ),
        ),
        Section(
            "chief (state form)",
            "An ECI state at t = 0 instead of elements (chosen when r_eci_m or v_eci_mps is "
            "given).",
            (
                Key("name", "name", "spacecraft name", "chief"),
                Key("r_eci_m", "vector3", "ECI position", REQUIRED),
                Key("v_eci_mps", "vector3", "ECI velocity", REQUIRED),
                NAVIGATION_KEY,
            ),
        ),
        Section(
            "navigation",
            "`chief.navigation`, `deputies[k].navigation`: zero-mean Gaussian error per ECI "
            "component of the published state (0 = exact).",
            (
                Key("pos_sigma_m", "number", "position sigma", 0.0, lo=0.0),
                Key("vel_sigma_mps", "number", "velocity sigma", 0.0, lo=0.0),
            ),
        ),
        Section(
            "deputies[k]",
            "One deputy.",
            (
                Key("name", "name", "spacecraft name, unique", shown="deputy<k+1>"),
                Key("initial", "formation", "its relative orbit at t = 0", REQUIRED),
                Key(
                    "target",
                    "formation",
                    "the relative orbit to reach (ato, pco, lvlh, pco_elements; "
                    "elements_delta for continuous methods and vadali_multi_impulse); needed "
                    "unless maneuver.method is none",
                ),
                Key("thruster", "mapping", "its thruster", section="thruster", shown="{}"),
                NAVIGATION_KEY,
                Key(
                    "fuel_ratio",
                    "number",
                    "collocation: its share lambda_p of the fuel (Lim & Bang 2008 Eq. 8)",
                    1.0,
                    **_POS,
                ),
            ),
        ),
        Section(
            "formation_target",
            "`formation_target` (Lim & Bang 2008 Sec. 3.2): the deputies end on one projected "
            "circular orbit, a regular polygon in the horizontal (y-z) plane.",
            (
                Key("type", "choice", "the formation", REQUIRED, choices=("pco_polygon",)),
                Key(
                    "radius_m", "number", "radius of the projected circle (rho)", REQUIRED, **_POS
                ),
                Key(
                    "inclination_deg",
                    "number",
                    "tilt of the PCO to the horizontal plane: +26.56 or -26.56 (atan(1/2))",
                    26.56,
                ),
                Key(
                    "constraints",
                    "choice",
                    "final-configuration form: equality (Eqs 16-18, 3 or 4 deputies) or "
                    "inequality (Eqs 16, 22, any number)",
                    choices=("equality", "inequality"),
                    shown="equality for 3 or 4 deputies, else inequality",
                ),
            ),
        ),
        Section(
            "thruster",
            "`deputies[k].thruster`.",
            (
                Key("accel_max_mps2", "number", "thrust acceleration limit", 0.0008475, **_POS),
                Key("mass_kg", "number", "wet mass (with isp_s: mass depletion)", **_POS),
                Key("isp_s", "number", "specific impulse; needs mass_kg", **_POS),
                Key(
                    "dv_budget_mps",
                    "number",
                    "delta-v the sim delivers at most (then thrust stops); none: unlimited",
                    **_POS,
                ),
            ),
        ),
        Section(
            "maneuver",
            "What guidance does. The keys after vel_tol_mps are method options "
            "(`ManeuverSpec.options`, only those given); their defaults are the readers'.",
            (
                Key("method", "method", "guidance method (docs/methods/)", "stm"),
                Key(
                    "periods",
                    "number",
                    "window in chief orbits at t = 0 (or duration_s)",
                    1.0,
                    **_POS,
                ),
                Key("duration_s", "number", "window length (or periods)", **_POS),
                Key("pos_tol_m", "number", "per-axis final position tolerance", 2.5, **_POS),
                Key("vel_tol_mps", "number", "per-axis final velocity tolerance", 0.1, **_POS),
                Key(
                    "t1_s",
                    "number",
                    "stm, stm_corrected: fixed first impulse time (with t2_s; default: optimised)",
                    lo=0.0,
                ),
                Key("t2_s", "number", "stm, stm_corrected: fixed second impulse time", lo=0.0),
                Key(
                    "control_period_s",
                    "number",
                    "continuous methods: control period",
                    10.0,
                    **_POS,
                ),
                Key(
                    "gains",
                    "mapping",
                    "lyapunov: gains (Sengupta 2003 Table 5.4; default: estimated from n)",
                    section="gains",
                ),
                Key(
                    "desired",
                    "choice",
                    "continuous methods: desired motion from the truth or the mean-element model",
                    "truth",
                    choices=("truth", "mean"),
                ),
                Key(
                    "desired_at_orbits",
                    "number",
                    "continuous methods: the desired motion "
                    "reaches the target this many orbits on",
                    0.0,
                    lo=0.0,
                ),
                Key("perturbation_terms", "bool", "lyapunov: cancel the J2 terms", True),
                Key("oe_gain_scale", "number", "mean_oe_feedback: gain scale", 1.0, **_POS),
                Key(
                    "keep_out_m",
                    "number",
                    "planned methods: least distance between any two spacecraft (chief "
                    "included); a plan coming closer is re-timed or refused",
                    10.0,
                    lo=0.0,
                ),
                Key(
                    "impulses",
                    "integer",
                    "vadali_multi_impulse: number of impulses (Vadali 1999: up to six)",
                    6,
                    lo=1.0,
                    hi=6.0,
                ),
                Key(
                    "starts",
                    "integer",
                    "vadali_multi_impulse: SLSQP starts (the cheapest feasible is kept)",
                    3,
                    lo=1.0,
                ),
                Key(
                    "correct",
                    "bool",
                    "vadali_multi_impulse: correct the burns against the nonlinear model "
                    "(beyond Vadali 1999)",
                    True,
                ),
                Key(
                    "isp_min_s",
                    "number",
                    "low_thrust: least specific impulse (Vadali 1999 Eq. 32)",
                    1200.0,
                    **_POS,
                ),
                Key(
                    "isp_max_s", "number", "low_thrust: greatest specific impulse", 2500.0, **_POS
                ),
                Key("power_w", "number", "low_thrust: electric power P (W)", 1000.0, **_POS),
                Key(
                    "efficiency",
                    "number",
                    "low_thrust: efficiency eps of Eq. 30 (thrust = 2 eps P / (g Isp))",
                    0.5,
                    lo=0.0,
                    lo_open=True,
                    hi=1.0,
                ),
                Key(
                    "collocation_nodes",
                    "integer",
                    "collocation: nodes N + 1 (Lim & Bang 2008 Eq. 3)",
                    17,
                    lo=3.0,
                ),
                Key(
                    "fuel_weight",
                    "number",
                    "collocation: weight mu of the fuel-assignment term (Eq. 8)",
                    0.0,
                    lo=0.0,
                ),
                Key(
                    "robust",
                    "mapping",
                    "stm: choose (t1, t2) minimising the 95th percentile of Ex under these "
                    "execution dispersions instead of the nominal Ex (docs/campaign.md)",
                    section="robust",
                ),
                Key(
                    "converged_dwell_s",
                    "number",
                    "continuous methods: time within tolerance before the status says "
                    "converged (default 0.1 chief orbit)",
                    lo=0.0,
                ),
            ),
        ),
        Section(
            "robust",
            "`maneuver.robust`: Gaussian 1-sigma execution errors of each burn, and the search.",
            (
                Key("burn_start_s", "number", "start time error", 0.0, lo=0.0),
                Key("thrust_magnitude_frac", "number", "thrust magnitude error", 0.0, lo=0.0),
                Key("pointing_deg", "number", "pointing error per axis normal to it", 0.0, lo=0.0),
                Key("samples", "integer", "dispersed samples per candidate", 100, lo=1),
                Key(
                    "candidates",
                    "integer",
                    "design-space candidates besides the optimum",
                    24,
                    lo=0,
                ),
                Key("seed", "integer", "seed of the samples", 0, lo=0),
            ),
        ),
        Section(
            "gains",
            "`maneuver.gains` (Sengupta 2003 Table 5.4): all five, each > 0.",
            tuple(Key(g, "number", "gain", REQUIRED, **_POS) for g in GAIN_KEYS),
        ),
        Section(
            "gravity",
            "The force model (point mass plus zonal harmonics J2..J6, DESIGN.md constants).",
            (
                Key(
                    "zonals",
                    "zonals",
                    "zonal degrees to include, each of 2..6 once",
                    SUPPORTED_DEGREES,
                ),
                Key("mu", "number", "gravitational parameter (m^3/s^2)", MU_EARTH, **_POS),
                Key("re_m", "number", "equatorial radius", R_EARTH, **_POS),
            ),
        ),
    )
}

# A relative orbit (deputies[k].initial, deputies[k].target) by its `type`. Keys ending _deg
# are stored in FormationSpec.params as radians under _rad.
DESIGNS = ("hcw", "table32", "vadali1", "vadali2")  # formation_design.DESIGN_METHODS
DESIGN_KEY = Key(
    "design",
    "choice",
    "initial conditions by formation_design.design_deputy (docs/formation_design.md); a "
    "target's design is for the continuous methods (their desired motion)",
    None,
    choices=DESIGNS,
    shown="none: initial HCW state; target as before (continuous: truth rate matched)",
)
FORMATIONS: dict[str, Section] = {
    s.path: s
    for s in (
        Section(
            "ato",
            "along-track orbit: ahead of the chief, at rest",
            (Key("separation_m", "number", "along-track separation (y)", REQUIRED), DESIGN_KEY),
        ),
        Section(
            "pco",
            "projected circular orbit (Sengupta 2003 Eq. 3.12, HCW)",
            (
                Key("radius_m", "number", "projected circle radius", REQUIRED, **_POS),
                Key("phase_deg", "number", "phase a0 of Eq. 3.12", 0.0),
                DESIGN_KEY,
            ),
        ),
        Section(
            "pco_elements",
            "PCO as mean element differences, J2 rate matched (Sengupta 2003 Table 3.2)",
            (
                Key("radius_m", "number", "projected circle radius", REQUIRED, **_POS),
                Key("phase_deg", "number", "phase a0", 0.0),
            ),
        ),
        Section(
            "lvlh",
            "a relative state in the chief's LVLH frame",
            (
                Key("r_m", "vector3", "LVLH position", REQUIRED),
                Key("v_mps", "vector3", "LVLH velocity (rate in the rotating frame)", REQUIRED),
            ),
        ),
        Section(
            "eci",
            "an absolute ECI state (initial only)",
            (
                Key("r_eci_m", "vector3", "ECI position", REQUIRED),
                Key("v_eci_mps", "vector3", "ECI velocity", REQUIRED),
            ),
        ),
        Section(
            "elements_delta",
            "element offsets from the chief: osculating as initial, mean as a target "
            "(continuous methods, vadali_multi_impulse)",
            (
                Key("da_m", "number", "semi-major axis offset", 0.0),
                Key("de", "number", "eccentricity offset", 0.0),
                Key("di_deg", "number", "inclination offset", 0.0),
                Key("draan_deg", "number", "RAAN offset", 0.0),
                Key("dargp_deg", "number", "argument of perigee offset", 0.0),
                Key("dM_deg", "number", "mean anomaly offset", 0.0),
            ),
        ),
    )
}
FORMATION_TYPES = tuple(FORMATIONS)
TARGET_TYPES = ("ato", "pco", "lvlh", "pco_elements", "elements_delta")


def builtin_scenarios() -> dict[str, Path]:
    """Built-in scenario names and their files."""
    return {p.stem: p for p in sorted(SCENARIO_DIR.glob("*.yaml"))}


def load_scenario(source: str | Path | dict[str, Any]) -> Scenario:
    """Load and validate a scenario from a built-in name, a YAML path, or a dict.

    Every failure is one ScenarioError line: not a file, not UTF-8 text, not YAML, not a
    mapping, or the first bad key by its path."""
    if isinstance(source, dict):
        return parse_scenario(source)
    builtin = builtin_scenarios()
    path = builtin.get(str(source), Path(source))
    if not path.is_file():
        names = ", ".join(builtin)
        raise ScenarioError(f"scenario '{source}' is neither a file nor a built-in ({names})")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{path}: not valid YAML: {_yaml_problem(exc)}") from None
    if not isinstance(data, dict):
        got = "an empty document" if data is None else f"a {type(data).__name__}"
        raise ScenarioError(f"{path}: a scenario must be a mapping, got {got}")
    data.setdefault("name", path.stem)
    return parse_scenario(data, path.parent)


def _yaml_problem(exc: yaml.YAMLError) -> str:
    """One line for a YAML error: what and where (PyYAML's text spans several lines)."""
    if isinstance(exc, yaml.MarkedYAMLError) and exc.problem_mark is not None:
        mark = exc.problem_mark
        return f"{exc.problem} (line {mark.line + 1}, column {mark.column + 1})"
    return " ".join(str(exc).split())


# --- validation: the table above drives it; each message starts with the key's path ---------


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _mapping(data: Any, key: str) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise ScenarioError(f"{key}: must be a mapping, got {type(data).__name__}")
    return data


def _number(v: Any, path: str, key: Key) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ScenarioError(f"{path}: must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ScenarioError(f"{path}: must be finite, got {v!r}")
    lo = key.lo
    if lo is not None and (v < lo or (key.lo_open and v == lo)):
        raise ScenarioError(f"{path}: must be {'>' if key.lo_open else '>='} {lo:g}, got {v:g}")
    if key.hi is not None and v >= key.hi:
        raise ScenarioError(f"{path}: must be < {key.hi:g}, got {v:g}")
    return v


def _vector(v: Any, path: str) -> NDArray:
    if not isinstance(v, list) or len(v) != 3:
        raise ScenarioError(f"{path}: must be a list of 3 numbers, got {v!r}")
    any_number = Key("c", "number", "")
    return np.array([_number(c, f"{path}[{i}]", any_number) for i, c in enumerate(v)])


def _zonals(v: Any, path: str) -> list[int]:
    if not isinstance(v, list):
        raise ScenarioError(f"{path}: must be a list of degrees, got {v!r}")
    for z in v:
        if isinstance(z, bool) or z not in SUPPORTED_DEGREES:
            raise ScenarioError(f"{path}: unknown zonal degree {z!r} (supported: 2, 3, 4, 5, 6)")
    if len(set(v)) != len(v):
        raise ScenarioError(f"{path}: repeated degree in {v}")
    return [int(z) for z in v]


def _value(v: Any, path: str, key: Key) -> Any:
    """The checked value of one key (numbers as float); nested mappings by their section."""
    kind = key.kind
    if kind == "number":
        return _number(v, path, key)
    if kind == "integer":
        if isinstance(v, bool) or not isinstance(v, int) or (key.lo is not None and v < key.lo):
            raise ScenarioError(f"{path}: must be an integer >= {key.lo:g}, got {v!r}")
        return v
    if kind == "string":
        if not isinstance(v, str) or not v:
            raise ScenarioError(f"{path}: must be a non-empty string")
        return v
    if kind == "name":
        if not isinstance(v, str) or not v.isidentifier():
            raise ScenarioError(f"{path}: must be an identifier-like string, got {v!r}")
        return v
    if kind == "bool":
        if not isinstance(v, bool):
            raise ScenarioError(f"{path}: must be true or false, got {v!r}")
        return v
    if kind == "choice":
        if v not in key.choices:
            raise ScenarioError(f"{path}: must be one of {', '.join(key.choices)}, got {v!r}")
        return v
    if kind == "method":
        return methods.method(v, path).name
    if kind == "vector3":
        return _vector(v, path)
    if kind == "zonals":
        return _zonals(v, path)
    if kind == "mapping" and key.section:
        return check_section(v, SECTIONS[key.section], path)
    if kind == "refused":
        raise ScenarioError(f"{path}: {key.doc}")
    return v  # mapping without section, list, formation: checked by their parsers


def check_section(data: Any, section: Section, path: str) -> dict[str, Any]:
    """The keys of ``data`` checked against ``section``: an unknown key, a missing required
    key or a bad value raises ScenarioError naming its path. Returns the given keys' values;
    absent keys are left out (``_get`` supplies the declared default)."""
    data = _mapping(data, path or "scenario")
    allowed = {k.name for k in section.keys if k.kind != "refused"}
    declared = {k.name for k in section.keys}
    unknown = sorted(set(data) - declared)
    if unknown:
        raise ScenarioError(
            f"{_join(path or 'scenario', unknown[0])}: unknown key "
            f"(allowed: {', '.join(sorted(allowed))})"
        )
    out: dict[str, Any] = {}
    for key in section.keys:
        if key.name in data:
            out[key.name] = _value(data[key.name], _join(path, key.name), key)
        elif key.default == REQUIRED:
            raise ScenarioError(f"{_join(path, key.name)}: missing")
    return out


def _get(values: dict[str, Any], section: Section, name: str) -> Any:
    """A checked value, or the key's declared default (None when it has none)."""
    return values[name] if name in values else section.key(name).default


def _sub(values: dict[str, Any], section: Section, name: str, path: str) -> dict[str, Any]:
    """A checked nested mapping; an absent one is checked as {} (its required keys)."""
    if name in values:
        return values[name]
    return check_section({}, SECTIONS[section.key(name).section], _join(path, name))


def _parse_chief(
    data: Any, mu: float, re_m: float
) -> tuple[str, NavigationSpec, NDArray, NDArray]:
    """The chief's name, navigation and ECI state at t = 0 (elements or state form)."""
    path = "chief"
    data = _mapping(data, path)
    if "r_eci_m" in data or "v_eci_mps" in data:
        sec = SECTIONS["chief (state form)"]
        vals = check_section(data, sec, path)
        r, v = vals["r_eci_m"], vals["v_eci_mps"]
        el = elements_from_eci(r, v, mu)
        if not el.e < 1.0 or el.a_m <= 0:
            raise ScenarioError(f"{path}: the state is not an elliptic orbit (e = {el.e:.4g})")
        if el.a_m * (1 - el.e) - re_m < MIN_PERIGEE_ALT_M:
            raise ScenarioError(f"{path}: perigee altitude below {MIN_PERIGEE_ALT_M / 1e3:g} km")
    else:
        sec = SECTIONS["chief"]
        vals = check_section(data, sec, path)
        r, v = _chief_from_elements(vals, re_m, mu)
    nav = _navigation(_sub(vals, sec, "navigation", path))
    return _get(vals, sec, "name"), nav, r, v


def _chief_from_elements(vals: dict[str, Any], re_m: float, mu: float) -> tuple[NDArray, NDArray]:
    path, sec = "chief", SECTIONS["chief"]
    e = vals["e"]
    if "a_m" in vals and "perigee_alt_m" in vals:
        raise ScenarioError(f"{path}: give either a_m or perigee_alt_m, not both")
    if "a_m" in vals:
        a = vals["a_m"]
    elif "perigee_alt_m" in vals:
        a = (re_m + vals["perigee_alt_m"]) / (1.0 - e)
    else:
        raise ScenarioError(f"{path}.perigee_alt_m: missing (or give a_m)")
    if a * (1 - e) - re_m < MIN_PERIGEE_ALT_M:
        key = "a_m" if "a_m" in vals else "perigee_alt_m"
        raise ScenarioError(
            f"{path}.{key}: perigee altitude {(a * (1 - e) - re_m) / 1e3:.1f} km is below "
            f"{MIN_PERIGEE_ALT_M / 1e3:g} km"
        )
    if "nu_deg" in vals and "M_deg" in vals:
        raise ScenarioError(f"{path}: give either M_deg or nu_deg, not both")
    if "nu_deg" in vals:
        from formation_guidance.kepler import mean_from_true

        M = float(mean_from_true(math.radians(vals["nu_deg"]), e))
    else:
        M = math.radians(_get(vals, sec, "M_deg"))
    angles = [math.radians(_get(vals, sec, k)) for k in ("i_deg", "raan_deg", "argp_deg")]
    return eci_from_elements(OrbitalElements(a, e, *angles, M), mu)


def _navigation(vals: dict[str, Any]) -> NavigationSpec:
    sec = SECTIONS["navigation"]
    return NavigationSpec(_get(vals, sec, "pos_sigma_m"), _get(vals, sec, "vel_sigma_mps"))


def _parse_formation(data: Any, path: str) -> FormationSpec:
    """A relative orbit by its ``type`` (FORMATIONS); _deg keys are stored as _rad."""
    data = _mapping(data, path)
    kind = data.get("type")
    if kind not in FORMATIONS:
        raise ScenarioError(
            f"{path}.type: must be one of {', '.join(FORMATION_TYPES)}, got {kind!r}"
        )
    sec = FORMATIONS[kind]
    type_key = Key("type", "choice", "", REQUIRED, choices=FORMATION_TYPES)
    vals = check_section(data, Section(sec.path, sec.doc, (type_key, *sec.keys)), path)
    params = {}
    for key in sec.keys:
        v = _get(vals, sec, key.name)
        if v is None:  # an absent optional key without a default (design) is not stored
            continue
        if key.name.endswith("_deg"):
            params[key.name.removesuffix("_deg") + "_rad"] = math.radians(v)
        else:
            params[key.name] = v
    return FormationSpec(kind, params)


def _parse_deputy(data: Any, k: int, seen: set[str]) -> DeputySpec:
    path, sec = f"deputies[{k}]", SECTIONS["deputies[k]"]
    vals = check_section(data, sec, path)
    name = vals.get("name", f"deputy{k + 1}")
    if name in seen:
        raise ScenarioError(f"{path}.name: duplicate spacecraft name '{name}'")
    seen.add(name)
    initial = _parse_formation(data["initial"], f"{path}.initial")
    target = _parse_formation(data["target"], f"{path}.target") if "target" in data else None
    if target is not None and target.type not in TARGET_TYPES:
        raise ScenarioError(f"{path}.target.type: a target must be {', '.join(TARGET_TYPES)}")
    th_sec = SECTIONS["thruster"]
    th = _sub(vals, sec, "thruster", path)
    thruster = Thruster(*(_get(th, th_sec, k.name) for k in th_sec.keys))
    if thruster.isp_s is not None and thruster.mass_kg is None:
        raise ScenarioError(f"{path}.thruster.isp_s: needs mass_kg (mass depletion)")
    nav = _navigation(_sub(vals, sec, "navigation", path))
    return DeputySpec(name, initial, target, thruster, nav, _get(vals, sec, "fuel_ratio"))


def _parse_formation_target(vals: dict[str, Any], n_deputies: int) -> FormationTarget:
    path, sec = "formation_target", SECTIONS["formation_target"]
    incl = _get(vals, sec, "inclination_deg")
    if abs(abs(incl) - PCO_INCLINATION_DEG) > 0.01:
        raise ScenarioError(
            f"{path}.inclination_deg: a PCO of Hill's equations is inclined at +-"
            f"{PCO_INCLINATION_DEG:.2f} deg, got {incl:g}"
        )
    form = vals.get("constraints")
    if n_deputies < 2:
        raise ScenarioError(f"{path}: needs at least two deputies, got {n_deputies}")
    if form == "equality" and n_deputies not in (3, 4):
        raise ScenarioError(
            f"{path}.constraints: equality needs 3 or 4 deputies (Lim & Bang Eqs 17-18), "
            f"got {n_deputies}; use inequality"
        )
    if form is None and n_deputies == 2:
        form = "inequality"
    return FormationTarget(vals["type"], vals["radius_m"], 1 if incl > 0 else -1, form)


def _parse_maneuver(vals: dict[str, Any]) -> ManeuverSpec:
    sec = SECTIONS["maneuver"]
    if "periods" in vals and "duration_s" in vals:
        raise ScenarioError("maneuver: give either periods or duration_s, not both")
    duration = vals.get("duration_s")
    return ManeuverSpec(
        method=_get(vals, sec, "method"),
        periods=None if duration is not None else _get(vals, sec, "periods"),
        duration_s=duration,
        pos_tol_m=_get(vals, sec, "pos_tol_m"),
        vel_tol_mps=_get(vals, sec, "vel_tol_mps"),
        # Only the options given, checked: their readers apply their own defaults.
        options={k: v for k, v in vals.items() if k not in MANEUVER_FIELDS},
    )


def _check_orbit(state: NDArray, mu: float, re_m: float, path: str) -> None:
    """A resolved initial state must be a finite elliptic orbit with perigee >= 100 km."""
    if not np.all(np.isfinite(state)):
        raise ScenarioError(f"{path}: the initial state is not finite")
    r, v = state[:3], state[3:]
    energy = 0.5 * float(v @ v) - mu / float(np.linalg.norm(r))
    if energy >= 0.0:
        raise ScenarioError(f"{path}: the initial state is not an elliptic orbit (e >= 1)")
    el = elements_from_eci(r, v, mu)
    alt = el.a_m * (1.0 - el.e) - re_m
    if alt < MIN_PERIGEE_ALT_M:
        raise ScenarioError(
            f"{path}: perigee altitude {alt / 1e3:.1f} km is below {MIN_PERIGEE_ALT_M / 1e3:g} km"
        )


def _phase_scenario(source: str, base_dir: Path | None, path: str) -> Scenario:
    """A phase's scenario: a built-in name, else a path (relative: to ``base_dir``)."""
    if source not in builtin_scenarios() and base_dir is not None:
        candidate = base_dir / source
        source = str(candidate) if candidate.is_file() else source
    try:
        sc = load_scenario(source)
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}") from None
    if sc.mission is not None:
        raise ScenarioError(f"{path}: '{sc.name}' is itself a mission")
    m = methods.METHODS[sc.maneuver.method]
    if m.kind != "impulsive" or not m.node:
        flies = ", ".join(n for n in methods.names("impulsive", node=True))
        raise ScenarioError(
            f"{path}: '{sc.name}' has method '{m.name}'; a phase is flown as burns by the "
            f"guidance node ({flies})"
        )
    return sc


def _parse_mission(
    data: dict[str, Any],
    deputies: list[DeputySpec],
    n_rad_s: float,
    gravity: GravityModel,
    base_dir: Path | None,
) -> tuple[Mission, ManeuverSpec, list[DeputySpec]]:
    """The mission's timeline, its maneuver (the first phase's method and tolerances, the
    window the whole mission, so ``t_final_s`` is the run's end) and the deputies with the
    last phase's targets (the formation the mission ends in)."""
    for key in ("maneuver", "formation_target"):
        if key in data:
            raise ScenarioError(f"{key}: not with mission (each phase's scenario gives it)")
    for k, raw in enumerate(data["deputies"]):
        if "target" in raw:
            raise ScenarioError(
                f"deputies[{k}].target: not with mission (each phase's scenario gives it)"
            )
    sec = SECTIONS["mission"]
    vals = check_section(data["mission"], sec, "mission")
    raw_phases = vals["phases"]
    if not isinstance(raw_phases, list) or not raw_phases:
        raise ScenarioError("mission.phases: must be a non-empty list")
    period_s = 2.0 * math.pi / n_rad_s
    phase_sec = SECTIONS["mission.phases[k]"]
    phases: list[MissionPhase] = []
    t = 0.0
    for k, raw in enumerate(raw_phases):
        path = f"mission.phases[{k}]"
        pv = check_section(raw, phase_sec, path)
        sc = _phase_scenario(pv["scenario"], base_dir, f"{path}.scenario")
        for d in deputies:
            if d.name not in [e.name for e in sc.deputies] or sc.deputy(d.name).target is None:
                raise ScenarioError(
                    f"{path}.scenario: '{sc.name}' gives no target for deputy '{d.name}'"
                )
        m = sc.maneuver
        window = m.duration_s if m.duration_s is not None else m.periods * period_s
        coast = _get(pv, phase_sec, "coast_periods") * period_s
        t += coast
        phases.append(MissionPhase(sc, coast, t, float(window)))
        t += window
    mission = Mission(tuple(phases), _get(vals, sec, "final_coast_periods") * period_s)
    first = phases[0].scenario.maneuver
    maneuver = ManeuverSpec(
        method=first.method,
        periods=None,
        duration_s=mission.t_end_s,
        pos_tol_m=first.pos_tol_m,
        vel_tol_mps=first.vel_tol_mps,
    )
    last = phases[-1].scenario
    deputies = [replace(d, target=last.deputy(d.name).target) for d in deputies]
    return mission, maneuver, deputies


def parse_scenario(data: dict[str, Any], base_dir: Path | None = None) -> Scenario:
    """Validate a scenario mapping against SECTIONS; raises ScenarioError naming the first
    bad key by its path. ``base_dir``: where relative phase scenario paths are (the file's
    folder; else the working directory)."""
    top = SECTIONS["scenario"]
    # Unknown and refused keys first; the nested mappings after, the force model first (the
    # chief's orbit needs mu and re).
    shallow = tuple(replace(k, section="") for k in top.keys)
    vals = check_section(data, Section(top.path, top.doc, shallow), "")
    grav_sec = SECTIONS["gravity"]
    grav = check_section(data.get("gravity", {}), grav_sec, "gravity")
    mu, re_m = _get(grav, grav_sec, "mu"), _get(grav, grav_sec, "re_m")
    zonals = _get(grav, grav_sec, "zonals")
    gravity = GravityModel(mu=mu, re_m=re_m, zonals={z: J_ZONAL[z] for z in zonals})

    chief_name, chief_nav, r_c, v_c = _parse_chief(data["chief"], mu, re_m)
    deps_raw = data["deputies"]
    if not isinstance(deps_raw, list) or not deps_raw:
        raise ScenarioError("deputies: must be a non-empty list")
    seen = {chief_name}
    deputies = [_parse_deputy(d, k, seen) for k, d in enumerate(deps_raw)]
    maneuver = _parse_maneuver(
        check_section(data.get("maneuver", {}), SECTIONS["maneuver"], "maneuver")
    )
    mission = None
    if "mission" in data:
        mission, maneuver, deputies = _parse_mission(
            data, deputies, elements_from_eci(r_c, v_c, mu).mean_motion(mu), gravity, base_dir
        )
    target = None
    if "formation_target" in data:
        ft = check_section(
            data["formation_target"], SECTIONS["formation_target"], "formation_target"
        )
        target = _parse_formation_target(ft, len(deputies))
    formation_kind = methods.METHODS[maneuver.method].kind == "formation"
    if target is not None and not formation_kind:
        raise ScenarioError(
            f"formation_target: needs a method that plans the deputies together "
            f"({', '.join(methods.names('formation'))}), maneuver.method is "
            f"'{maneuver.method}'"
        )
    if target is None and formation_kind:
        raise ScenarioError(f"formation_target: missing (method '{maneuver.method}' needs one)")
    if maneuver.method != "none" and target is None:
        for k, d in enumerate(deputies):
            if d.target is None:
                raise ScenarioError(
                    f"deputies[{k}].target: missing (method '{maneuver.method}' needs one)"
                )
            design = d.target.params.get("design")
            if design not in (None, "hcw") and not methods.is_continuous(maneuver.method):
                raise ScenarioError(
                    f"deputies[{k}].target.design: '{design}' shapes the desired motion of "
                    f"the continuous methods; method '{maneuver.method}' targets the HCW state"
                )
    scenario = Scenario(
        name=vals.get("name", "unnamed"),
        chief_name=chief_name,
        chief_r_eci_m=np.asarray(r_c),
        chief_v_eci_mps=np.asarray(v_c),
        deputies=tuple(deputies),
        maneuver=maneuver,
        gravity=gravity,
        source=data,
        chief_navigation=chief_nav,
        navigation_seed=_get(vals, top, "navigation_seed"),
        formation_target=target,
        mission=mission,
    )
    # Deputies given as ECI states or element offsets can describe any orbit: check them too.
    for k, state in enumerate(scenario.initial_states()[1:]):
        _check_orbit(state, mu, re_m, f"deputies[{k}].initial")
    return scenario
