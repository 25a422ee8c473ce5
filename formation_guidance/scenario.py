"""Scenario YAML (DESIGN.md schema): load, validate with messages naming the bad key, resolve.

``load_scenario`` accepts a built-in name (see ``builtin_scenarios``), a path, or a dict.
``initial_states`` gives the (1 + N, 6) ECI stack [chief, deputies...] at t = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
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
from formation_guidance.problem import GuidanceSpec, Thruster
from formation_guidance.relative_orbits import FormationSpec

SCENARIO_DIR = Path(__file__).parent / "scenarios"
FORMATION_TYPES = ("ato", "pco", "lvlh", "eci", "elements_delta", "pco_elements")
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
        x = spec.lvlh_state(self.mean_motion, 0.0)
        r, v = eci_from_lvlh(self.chief_r_eci_m, self.chief_v_eci_mps, x[:3], x[3:], a_c)
        return np.concatenate([r, v])


def builtin_scenarios() -> dict[str, Path]:
    """Built-in scenario names and their files."""
    return {p.stem: p for p in sorted(SCENARIO_DIR.glob("*.yaml"))}


def load_scenario(source: str | Path | dict[str, Any]) -> Scenario:
    """Load and validate a scenario from a built-in name, a YAML path, or a dict."""
    if isinstance(source, dict):
        return parse_scenario(source)
    builtin = builtin_scenarios()
    path = builtin.get(str(source), Path(source))
    if not path.is_file():
        names = ", ".join(builtin)
        raise ScenarioError(f"scenario '{source}' is neither a file nor a built-in ({names})")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: a scenario must be a mapping")
    data.setdefault("name", path.stem)
    return parse_scenario(data)


# --- validation helpers: each names the key it checks -------------------------------------


def _mapping(data: Any, key: str) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise ScenarioError(f"{key}: must be a mapping, got {type(data).__name__}")
    return data


def _number(
    data: dict,
    key: str,
    path: str,
    *,
    default: Any = ...,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
) -> float:
    if key not in data:
        if default is ...:
            raise ScenarioError(f"{path}.{key}: missing")
        return default
    v = data[key]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ScenarioError(f"{path}.{key}: must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ScenarioError(f"{path}.{key}: must be finite, got {v!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ScenarioError(f"{path}.{key}: must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
    if hi is not None and v >= hi:
        raise ScenarioError(f"{path}.{key}: must be < {hi:g}, got {v:g}")
    return v


def _vector(data: dict, key: str, path: str) -> NDArray:
    v = data.get(key)
    if v is None:
        raise ScenarioError(f"{path}.{key}: missing")
    if not isinstance(v, list) or len(v) != 3:
        raise ScenarioError(f"{path}.{key}: must be a list of 3 numbers, got {v!r}")
    arr = np.array([_number({"c": c}, "c", f"{path}.{key}[{i}]") for i, c in enumerate(v)])
    return arr


def _reject_unknown(data: dict, allowed: set[str], path: str) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ScenarioError(
            f"{path}.{unknown[0]}: unknown key (allowed: {', '.join(sorted(allowed))})"
        )


def _parse_chief(data: dict, mu: float, re_m: float) -> tuple[NDArray, NDArray]:
    path = "chief"
    if "r_eci_m" in data or "v_eci_mps" in data:
        _reject_unknown(data, {"r_eci_m", "v_eci_mps", "name", "navigation"}, path)
        r, v = _vector(data, "r_eci_m", path), _vector(data, "v_eci_mps", path)
        el = elements_from_eci(r, v, mu)
        if not el.e < 1.0 or el.a_m <= 0:
            raise ScenarioError(f"{path}: the state is not an elliptic orbit (e = {el.e:.4g})")
        if el.a_m * (1 - el.e) - re_m < MIN_PERIGEE_ALT_M:
            raise ScenarioError(f"{path}: perigee altitude below {MIN_PERIGEE_ALT_M / 1e3:g} km")
        return r, v
    allowed = {"perigee_alt_m", "a_m", "e", "i_deg", "raan_deg", "argp_deg", "M_deg", "nu_deg"}
    _reject_unknown(data, allowed | {"name", "navigation"}, path)
    e = _number(data, "e", path, lo=0.0, hi=1.0)
    if "a_m" in data and "perigee_alt_m" in data:
        raise ScenarioError(f"{path}: give either a_m or perigee_alt_m, not both")
    if "a_m" in data:
        a = _number(data, "a_m", path, lo=0.0, lo_open=True)
    else:
        a = (re_m + _number(data, "perigee_alt_m", path)) / (1.0 - e)
    if a * (1 - e) - re_m < MIN_PERIGEE_ALT_M:
        key = "a_m" if "a_m" in data else "perigee_alt_m"
        raise ScenarioError(
            f"{path}.{key}: perigee altitude {(a * (1 - e) - re_m) / 1e3:.1f} km is below "
            f"{MIN_PERIGEE_ALT_M / 1e3:g} km"
        )
    i = math.radians(_number(data, "i_deg", path, lo=0.0, hi=180.0 + 1e-12))
    raan = math.radians(_number(data, "raan_deg", path, default=0.0))
    argp = math.radians(_number(data, "argp_deg", path, default=0.0))
    if "nu_deg" in data and "M_deg" in data:
        raise ScenarioError(f"{path}: give either M_deg or nu_deg, not both")
    if "nu_deg" in data:
        from formation_guidance.kepler import mean_from_true

        M = float(mean_from_true(math.radians(_number(data, "nu_deg", path)), e))
    else:
        M = math.radians(_number(data, "M_deg", path, default=0.0))
    return eci_from_elements(OrbitalElements(a, e, i, raan, argp, M), mu)


def _parse_navigation(data: Any, path: str) -> NavigationSpec:
    data = _mapping(data, path)
    _reject_unknown(data, {"pos_sigma_m", "vel_sigma_mps"}, path)
    return NavigationSpec(
        _number(data, "pos_sigma_m", path, default=0.0, lo=0.0),
        _number(data, "vel_sigma_mps", path, default=0.0, lo=0.0),
    )


def _reject_non_finite(data: Any, path: str) -> None:
    """NaN or infinity anywhere in the document (options included) is refused by its key."""
    if isinstance(data, float) and not math.isfinite(data):
        raise ScenarioError(f"{path}: must be finite, got {data!r}")
    if isinstance(data, dict):
        for k, v in data.items():
            _reject_non_finite(v, f"{path}.{k}" if path else str(k))
    elif isinstance(data, list):
        for k, v in enumerate(data):
            _reject_non_finite(v, f"{path}[{k}]")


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


def _parse_formation(data: Any, path: str) -> FormationSpec:
    data = _mapping(data, path)
    kind = data.get("type")
    if kind not in FORMATION_TYPES:
        raise ScenarioError(
            f"{path}.type: must be one of {', '.join(FORMATION_TYPES)}, got {kind!r}"
        )
    if kind == "ato":
        _reject_unknown(data, {"type", "separation_m"}, path)
        return FormationSpec(kind, {"separation_m": _number(data, "separation_m", path)})
    if kind in ("pco", "pco_elements"):
        _reject_unknown(data, {"type", "radius_m", "phase_deg"}, path)
        return FormationSpec(
            kind,
            {
                "radius_m": _number(data, "radius_m", path, lo=0.0, lo_open=True),
                "phase_rad": math.radians(_number(data, "phase_deg", path, default=0.0)),
            },
        )
    if kind == "lvlh":
        _reject_unknown(data, {"type", "r_m", "v_mps"}, path)
        return FormationSpec(
            kind, {"r_m": _vector(data, "r_m", path), "v_mps": _vector(data, "v_mps", path)}
        )
    if kind == "eci":
        _reject_unknown(data, {"type", "r_eci_m", "v_eci_mps"}, path)
        return FormationSpec(
            kind,
            {
                "r_eci_m": _vector(data, "r_eci_m", path),
                "v_eci_mps": _vector(data, "v_eci_mps", path),
            },
        )
    keys = {
        "da_m": 1.0,
        "de": 1.0,
        "di_deg": math.pi / 180,
        "draan_deg": math.pi / 180,
        "dargp_deg": math.pi / 180,
        "dM_deg": math.pi / 180,
    }
    _reject_unknown(data, set(keys) | {"type"}, path)
    params = {}
    for k, scale in keys.items():
        params[k.replace("_deg", "_rad")] = scale * _number(data, k, path, default=0.0)
    return FormationSpec(kind, params)


def parse_scenario(data: dict[str, Any]) -> Scenario:
    """Validate a scenario mapping; raises ScenarioError naming the first bad key."""
    data = _mapping(data, "scenario")
    _reject_unknown(
        data,
        {
            "name",
            "description",
            "chief",
            "deputies",
            "maneuver",
            "gravity",
            "formation_target",
            "navigation_seed",
        },
        "scenario",
    )
    _reject_non_finite(data, "")
    seed = data.get("navigation_seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"navigation_seed: must be an integer >= 0, got {seed!r}")
    name = data.get("name", "unnamed")
    if not isinstance(name, str) or not name:
        raise ScenarioError("name: must be a non-empty string")

    grav = _mapping(data.get("gravity", {}), "gravity")
    _reject_unknown(grav, {"zonals", "mu", "re_m"}, "gravity")
    mu = _number(grav, "mu", "gravity", default=MU_EARTH, lo=0.0, lo_open=True)
    re_m = _number(grav, "re_m", "gravity", default=R_EARTH, lo=0.0, lo_open=True)
    zonals = grav.get("zonals", list(SUPPORTED_DEGREES))
    if not isinstance(zonals, list):
        raise ScenarioError(f"gravity.zonals: must be a list of degrees, got {zonals!r}")
    for z in zonals:
        if isinstance(z, bool) or z not in SUPPORTED_DEGREES:
            raise ScenarioError(
                f"gravity.zonals: unknown zonal degree {z!r} (supported: 2, 3, 4, 5, 6)"
            )
    if len(set(zonals)) != len(zonals):
        raise ScenarioError(f"gravity.zonals: repeated degree in {zonals}")
    gravity = GravityModel(mu=mu, re_m=re_m, zonals={int(z): J_ZONAL[int(z)] for z in zonals})

    if "chief" not in data:
        raise ScenarioError("chief: missing")
    chief = _mapping(data["chief"], "chief")
    chief_name = chief.get("name", "chief")
    if not isinstance(chief_name, str) or not chief_name.isidentifier():
        raise ScenarioError(f"chief.name: must be an identifier-like string, got {chief_name!r}")
    chief_nav = _parse_navigation(chief.get("navigation", {}), "chief.navigation")
    chief = {k: v for k, v in chief.items() if k != "navigation"}
    r_c, v_c = _parse_chief(chief, mu, re_m)

    deps_raw = data.get("deputies")
    if not isinstance(deps_raw, list) or not deps_raw:
        raise ScenarioError("deputies: must be a non-empty list")
    deputies = []
    seen = {chief_name}
    for k, d in enumerate(deps_raw):
        path = f"deputies[{k}]"
        d = _mapping(d, path)
        _reject_unknown(d, {"name", "initial", "target", "thruster", "navigation"}, path)
        dname = d.get("name", f"deputy{k + 1}")
        if not isinstance(dname, str) or not dname.isidentifier():
            raise ScenarioError(f"{path}.name: must be an identifier-like string, got {dname!r}")
        if dname in seen:
            raise ScenarioError(f"{path}.name: duplicate spacecraft name '{dname}'")
        seen.add(dname)
        if "initial" not in d:
            raise ScenarioError(f"{path}.initial: missing")
        initial = _parse_formation(d["initial"], f"{path}.initial")
        target = _parse_formation(d["target"], f"{path}.target") if "target" in d else None
        if target is not None and target.type not in ("ato", "pco", "lvlh", "pco_elements"):
            raise ScenarioError(
                f"{path}.target.type: a target must be ato, pco, lvlh or pco_elements"
            )
        th = _mapping(d.get("thruster", {}), f"{path}.thruster")
        _reject_unknown(th, {"accel_max_mps2", "mass_kg", "isp_s"}, f"{path}.thruster")
        thruster = Thruster(
            _number(
                th, "accel_max_mps2", f"{path}.thruster", default=0.0008475, lo=0.0, lo_open=True
            ),
            _number(th, "mass_kg", f"{path}.thruster", default=None, lo=0.0, lo_open=True),
            _number(th, "isp_s", f"{path}.thruster", default=None, lo=0.0, lo_open=True),
        )
        if thruster.isp_s is not None and thruster.mass_kg is None:
            raise ScenarioError(f"{path}.thruster.isp_s: needs mass_kg (mass depletion)")
        nav = _parse_navigation(d.get("navigation", {}), f"{path}.navigation")
        deputies.append(DeputySpec(dname, initial, target, thruster, nav))

    man = _mapping(data.get("maneuver", {}), "maneuver")
    method = methods.method(man.get("method", "stm")).name
    if "periods" in man and "duration_s" in man:
        raise ScenarioError("maneuver: give either periods or duration_s, not both")
    duration = _number(man, "duration_s", "maneuver", default=None, lo=0.0, lo_open=True)
    periods = (
        None
        if duration is not None
        else _number(man, "periods", "maneuver", default=1.0, lo=0.0, lo_open=True)
    )
    known = {"method", "periods", "duration_s", "pos_tol_m", "vel_tol_mps"}
    options = {k: v for k, v in man.items() if k not in known}
    for k, v in options.items():
        if isinstance(v, float) and not math.isfinite(v):
            raise ScenarioError(f"maneuver.{k}: must be finite, got {v!r}")
    maneuver = ManeuverSpec(
        method=method,
        periods=periods,
        duration_s=duration,
        pos_tol_m=_number(man, "pos_tol_m", "maneuver", default=2.5, lo=0.0, lo_open=True),
        vel_tol_mps=_number(man, "vel_tol_mps", "maneuver", default=0.1, lo=0.0, lo_open=True),
        options=options,
    )
    if method != "none":
        for k, d in enumerate(deputies):
            if d.target is None and "formation_target" not in data:
                raise ScenarioError(f"deputies[{k}].target: missing (method '{method}' needs one)")
    scenario = Scenario(
        name=name,
        chief_name=chief_name,
        chief_r_eci_m=np.asarray(r_c),
        chief_v_eci_mps=np.asarray(v_c),
        deputies=tuple(deputies),
        maneuver=maneuver,
        gravity=gravity,
        source=data,
        chief_navigation=chief_nav,
        navigation_seed=seed,
    )
    # Deputies given as ECI states or element offsets can describe any orbit: check them too.
    for k, state in enumerate(scenario.initial_states()[1:]):
        _check_orbit(state, mu, re_m, f"deputies[{k}].initial")
    return scenario
