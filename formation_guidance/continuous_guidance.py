"""Continuous-control guidance executive (no ROS): methods ``lyapunov``, ``mean_oe_feedback``
and ``low_thrust`` (an open-loop arc solved at the first synchronized states, low_thrust.py).

Fed ECI states and sim time, it answers with a thrust-acceleration command (ECI, m/s^2,
held by the sim until the next one) plus a status with V, its terms and the error states.
On the first synchronized chief/deputy states it fixes the desired deputy trajectory
(``formation_design.DesiredTrajectory``, Sengupta 2003 Sec. 5.3.5). A missing, stale or
non-finite state gives a zero command and a status saying why.

Any target that maps to desired relative motion (``formation_design.desired_initial``:
ato, pco, lvlh, pco_elements, elements_delta). The status stage is ``controlling`` until the
LVLH errors against the desired state have stayed within the spec's tolerances
(``problem.within_tolerance``) for ``converged_dwell_s``, then ``converged`` (back to
``controlling`` when they leave).

Options (``GuidanceSpec.options``, the scenario's ``maneuver`` keys): control_period_s (10),
desired (truth | mean), desired_at_orbits (N of Sec. 5.3.5, default 0), perturbation_terms
(true), gains: {c1_sqrt_c2, c2_n2, c3_sqrt_2c4, c4_n2, c5_n} (Table 5.4 form; default
Eqs 5.30-5.31 with c2 = n^2), oe_gain_scale (mean_oe_feedback, 1.0), converged_dwell_s
(default 0.1 of the chief's orbit period).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation_guidance import methods
from formation_guidance.elements import elements_from_eci
from formation_guidance.errors import ScenarioError
from formation_guidance.formation_design import (
    DESIRED_KINDS,
    LVLH_TARGETS,
    DesiredTrajectory,
    desired_initial,
)
from formation_guidance.frames import lvlh_from_eci
from formation_guidance.gravity import gravity_accel
from formation_guidance.guidance_status import GuidanceStatus
from formation_guidance.low_thrust import LowThrustConfig, LowThrustGuidance, config_from_spec
from formation_guidance.lyapunov import GAIN_KEYS, LyapunovGains, lyapunov_control
from formation_guidance.mean_elements import mean_elements_from_eci
from formation_guidance.mean_oe_feedback import (
    ERROR_NAMES,
    default_gain_matrix,
    mean_oe_feedback,
)
from formation_guidance.problem import GuidanceSpec, within_tolerance
from formation_guidance.state_gate import StateGate, same_time

TARGET_TYPES = (*LVLH_TARGETS, "pco_elements", "elements_delta")
DWELL_ORBITS = 0.1  # default converged dwell, in chief orbits


@dataclass(frozen=True)
class ContinuousConfig:
    """Validated continuous-control settings of one deputy.

    ``gain_table`` is the Table 5.4 form (multiples of n, n^2), or None for the Eqs 5.30-5.31
    default; ``gains_for`` turns it into gains for the chief's orbit, known at the first
    synchronized states (onboard, nothing knows the chief's orbit before navigation does).
    """

    method: str
    control_period_s: float
    desired: str
    desired_at_orbits: float
    perturbation_terms: bool
    gain_table: Mapping[str, float] | None
    oe_gain_scale: float
    accel_max_mps2: float
    stale_after_s: float
    converged_dwell_s: float | None = None  # None: DWELL_ORBITS of the chief's period
    low_thrust: LowThrustConfig | None = None  # method low_thrust: its thruster (low_thrust.py)

    @classmethod
    def from_spec(cls, spec: GuidanceSpec, stale_after_s: float = 60.0) -> ContinuousConfig:
        opts, method = spec.options, spec.method
        if not methods.is_continuous(method):
            raise ScenarioError(f"maneuver.method: {method!r} is not a continuous method")
        if spec.target.type not in TARGET_TYPES:
            raise ScenarioError(
                f"{spec.deputy}.target.type: {method} needs a target of type "
                f"{', '.join(TARGET_TYPES)}, got {spec.target.type!r}"
            )

        def num(key: str, default: float, zero_ok: bool = False) -> float:
            v = opts.get(key, default)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ScenarioError(f"maneuver.{key}: must be a finite number, got {v!r}")
            if v < 0 or (v == 0 and not zero_ok):
                raise ScenarioError(f"maneuver.{key}: must be {'>=' if zero_ok else '>'} 0")
            return float(v)

        desired = opts.get("desired", "truth")
        if desired not in DESIRED_KINDS:
            raise ScenarioError(f"maneuver.desired: must be truth or mean, got {desired!r}")
        pert = opts.get("perturbation_terms", True)
        if not isinstance(pert, bool):
            raise ScenarioError(f"maneuver.perturbation_terms: must be true/false, got {pert!r}")
        raw = opts.get("gains")
        if raw is not None:
            if not isinstance(raw, Mapping) or set(raw) != set(GAIN_KEYS):
                raise ScenarioError(f"maneuver.gains: must give exactly {', '.join(GAIN_KEYS)}")
            for k, v in raw.items():
                if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
                    raise ScenarioError(f"maneuver.gains.{k}: must be a number > 0, got {v!r}")
            raw = {k: float(v) for k, v in raw.items()}
        return cls(
            method=method,
            control_period_s=num("control_period_s", 10.0),
            desired=desired,
            desired_at_orbits=num("desired_at_orbits", 0.0, zero_ok=True),
            perturbation_terms=pert,
            gain_table=raw,
            oe_gain_scale=num("oe_gain_scale", 1.0),
            accel_max_mps2=spec.accel_max_mps2,
            stale_after_s=stale_after_s,
            converged_dwell_s=(
                num("converged_dwell_s", 0.0, zero_ok=True)
                if "converged_dwell_s" in opts
                else None
            ),
            low_thrust=config_from_spec(spec) if method == "low_thrust" else None,
        )

    def dwell_s(self, chief_x0: NDArray, mu: float) -> float:
        """How long the errors must stay within tolerance before the status says converged."""
        if self.converged_dwell_s is not None:
            return self.converged_dwell_s
        el = elements_from_eci(chief_x0[:3], chief_x0[3:], mu)
        return DWELL_ORBITS * el.period_s(mu)

    def gains_for(self, chief_x0: NDArray, mu: float) -> LyapunovGains:
        """Gains for the chief's osculating orbit at ECI state ``chief_x0`` (n, a)."""
        el = elements_from_eci(chief_x0[:3], chief_x0[3:], mu)
        n, a = el.mean_motion(mu), el.a_m
        if self.gain_table is None:
            return LyapunovGains.estimate(n, 1.0, a * a)
        return LyapunovGains.from_table(n, **self.gain_table, attitude_weight_m2=a * a)


def desired_trajectory(
    spec: GuidanceSpec, config: ContinuousConfig, t0_s: float, chief_x0: NDArray
) -> DesiredTrajectory:
    """The desired deputy motion fixed from the chief's ECI state at t0_s: the target's mean
    elements about the chief's (``desired_initial``), N orbits on (Sengupta 2003
    Sec. 5.3.5). Both methods fly toward this one trajectory."""
    mean0, x0 = desired_initial(
        chief_x0, spec.target, t0_s, spec.gravity, config.desired_at_orbits
    )
    return DesiredTrajectory(mean0, t0_s, spec.gravity, config.desired, x0)


@dataclass(frozen=True)
class ControlStep:
    """One control decision: ECI command (m/s^2) held from t_s on, and the status."""

    t_s: float
    accel_eci_mps2: NDArray
    status: GuidanceStatus

    @property
    def level(self) -> str:
        return self.status.level

    @property
    def message(self) -> str:
        return self.status.message

    @property
    def values(self) -> dict[str, object]:
        return self.status.values

    @property
    def holding(self) -> bool:
        return self.status.holding


class ContinuousGuidanceExecutive:
    """Closed-loop continuous control of one deputy toward its target's desired motion."""

    def __init__(self, spec: GuidanceSpec, config: ContinuousConfig) -> None:
        self.spec = spec
        self.deputy = spec.deputy
        self.config = config
        self.gate = StateGate((spec.chief, spec.deputy), config.stale_after_s)
        self.desired: DesiredTrajectory | None = None
        self.gains: LyapunovGains | None = None  # fixed with ``desired``
        self.tcr_mps = 0.0  # integral of |u| dt of the (held) commands
        self._last: tuple[float, float] | None = None  # (t, |u|) of the last command
        self._j2 = spec.gravity.zonals.get(2, 0.0)
        self.dwell_s = math.inf  # fixed with ``desired``
        self._inside_since: float | None = None  # errors within tolerance since then
        self.low_thrust = (
            None if config.low_thrust is None else LowThrustGuidance(spec, config.low_thrust)
        )

    def on_state(self, name: str, t_s: float, x: NDArray) -> None:
        self.gate.on_state(name, t_s, x)

    def prefetch(self, t_s: float) -> None:
        """Work ahead for a step at t_s that no state decides (the desired motion's
        propagation, ``DesiredTrajectory.prefetch``): for a caller idle until then, as a
        lockstep guidance node is between its ack and the next states. Commands stay the
        same bit for bit."""
        if self.desired is not None:
            self.desired.prefetch(t_s)

    def synchronized(self, t_s: float) -> bool:
        """Whether the latest chief and deputy states are both of sim time t_s."""
        sync = self.gate.synchronized()
        return sync is not None and same_time(sync[0], t_s)

    def hold(self, now_s: float, why: str, level: str = "warn") -> ControlStep:
        """Zero thrust from now_s on, for an outside reason (a deactivated node, a publisher
        gone silent); the next ``step`` commands again from the latest states."""
        return self._hold(now_s, why, level)

    def _hold(self, now_s: float, why: str, level: str = "warn") -> ControlStep:
        self._account(now_s, 0.0)
        self._inside_since = None
        status = GuidanceStatus(level, f"holding zero thrust: {why}", {}, "holding", True)
        return ControlStep(now_s, np.zeros(3), status)

    def _account(self, t_s: float, u_mag: float) -> None:
        if self._last is not None and t_s > self._last[0]:
            self.tcr_mps += self._last[1] * (t_s - self._last[0])
        self._last = (t_s, u_mag)

    def step(self, now_s: float) -> ControlStep:
        """The command to hold from now_s on, from the latest states."""
        problem = self.gate.problem(now_s)
        if problem is not None:
            return self._hold(now_s, problem, "warn" if self.gate.missing() else "error")
        sync = self.gate.synchronized()
        if sync is None:
            (tc, _), (td, _) = (self.gate.latest(n) for n in self.gate.names)
            return self._hold(now_s, f"chief and deputy states differ in time ({tc}, {td})")
        tc, (xc, xd) = sync
        if self.desired is None:
            self.desired = desired_trajectory(self.spec, self.config, tc, xc)
            self.gains = self.config.gains_for(xc, self.spec.gravity.mu)
            self.dwell_s = self.config.dwell_s(xc, self.spec.gravity.mu)
        x_des = self.desired.state(tc)
        if self.low_thrust is not None:
            u_eci, values = self.low_thrust.command(tc, xc, xd)
            if self.low_thrust.failure:
                return self._hold(tc, self.low_thrust.failure, "error")
        elif self.config.method == "lyapunov":
            u_eci, values = self._lyapunov(xd, x_des)
        else:
            u_eci, values = self._mean_oe(tc, xd)
        mag = float(np.linalg.norm(u_eci))
        if mag > self.config.accel_max_mps2:
            u_eci = u_eci * (self.config.accel_max_mps2 / mag)
            mag = self.config.accel_max_mps2
            values["saturated"] = 1.0
        self._account(tc, mag)
        rel = lvlh_from_eci(
            xc[:3], xc[3:], np.array([xd[:3], x_des[:3]]), np.array([xd[3:], x_des[3:]])
        )
        err = np.concatenate([rel[0][0] - rel[0][1], rel[1][0] - rel[1][1]])
        stage = self._stage(tc, err)
        values.update(
            {
                "pos_err_m": float(np.linalg.norm(err[:3])),
                "vel_err_mps": float(np.linalg.norm(err[3:])),
                "tcr_mps": self.tcr_mps,
                "u_mps2": mag,
                "within_tol_s": 0.0 if self._inside_since is None else tc - self._inside_since,
            }
        )
        status = GuidanceStatus("ok", f"{self.config.method}: {stage}", values, stage)
        return ControlStep(tc, u_eci, status)

    def _stage(self, t_s: float, err_lvlh: NDArray) -> str:
        """converged once the LVLH errors have stayed within tolerance for the dwell."""
        if not within_tolerance(err_lvlh, self.spec.pos_tol_m, self.spec.vel_tol_mps):
            self._inside_since = None
            return "controlling"
        if self._inside_since is None:
            self._inside_since = t_s
        return "converged" if t_s - self._inside_since >= self.dwell_s else "controlling"

    def _perturbations(self, xd: NDArray, x_des: NDArray) -> NDArray:
        r = np.array([xd[:3], x_des[:3]])
        rn = np.linalg.norm(r, axis=1)
        return gravity_accel(r, self.spec.gravity) + self.spec.gravity.mu * r / rn[:, None] ** 3

    def _lyapunov(self, xd: NDArray, x_des: NDArray) -> tuple[NDArray, dict]:
        p = self._perturbations(xd, x_des)
        res = lyapunov_control(
            xd,
            x_des,
            p[0],
            p[1],
            self.gains,
            self.spec.gravity.mu,
            self.config.perturbation_terms,
        )
        t = res.terms
        values: dict[str, float | str] = {
            "V": t.V,
            "V_attitude": t.V_attitude,
            "V_rate": t.V_rate,
            "V_radius": t.V_radius,
            "V_radial_rate": t.V_radial_rate,
            "V_dot": t.V_dot,
            **{f"dbeta{k}": t.dbeta[k] for k in range(4)},
            "dw_r_rad_s": t.dw_direct[0],
            "dw_h_rad_s": t.dw_direct[2],
            "dr_m": t.dr_m,
            "drdot_mps": t.drdot_mps,
            **{
                f"u_{c}_mps2": u for c, u in zip(("r", "theta", "h"), res.u_lvlh_mps2, strict=True)
            },
        }
        return np.array(res.u_eci_mps2), values

    def _mean_oe(self, t_s: float, xd: NDArray) -> tuple[NDArray, dict]:
        g = self.spec.gravity
        assert self.desired is not None
        mean_des = self.desired.mean_elements(t_s)
        mean_dep = mean_elements_from_eci(xd[:3], xd[3:], g.mu, self._j2, g.re_m)
        K = default_gain_matrix(self.config.oe_gain_scale)
        u, d, V = mean_oe_feedback(mean_dep, mean_des, K, g.mu)
        r, v = xd[:3], xd[3:]
        xh = r / np.linalg.norm(r)
        zh = np.cross(r, v)
        zh /= np.linalg.norm(zh)
        yh = np.cross(zh, xh)
        values: dict[str, float | str] = {"V": V}
        for k, name in enumerate(ERROR_NAMES):
            values[name] = float(d[k])
        for c, uc in zip(("r", "theta", "h"), u, strict=True):
            values[f"u_{c}_mps2"] = float(uc)
        return u[0] * xh + u[1] * yh + u[2] * zh, values
