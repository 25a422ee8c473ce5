"""What the visualization topics show (no ROS): trajectory history, target orbits, burn arrows.

Everything is in the chief's LVLH frame (x radial, y along-track, z orbit normal; m), the
frame of ``/<dep>/relative_state``, so a viewer needs no transform tree.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from formation_guidance.frames import dcm_lvlh_eci
from formation_guidance.propagator import Burn
from formation_guidance.scenario import Scenario

TARGET_ORBIT_SAMPLES = 200


@dataclass
class TrajectoryHistory:
    """Relative positions of one deputy, one kept per ``every_s`` sim seconds (0: all), the
    newest always kept, at most ``max_points`` (the oldest are dropped)."""

    every_s: float = 0.0
    max_points: int = 5000
    times_s: list[float] = field(default_factory=list)
    positions_m: list[NDArray] = field(default_factory=list)
    _last_kept_s: float = field(default=-np.inf, repr=False)
    _tip_is_extra: bool = field(default=False, repr=False)

    def add(self, t_s: float, r_lvlh_m: NDArray) -> bool:
        """Append a sample; False (ignored) if not newer than the newest one."""
        if self.times_s and t_s <= self.times_s[-1]:
            return False
        r = np.asarray(r_lvlh_m, dtype=float)
        keep = not self.times_s or t_s - self._last_kept_s >= self.every_s
        if self._tip_is_extra:
            # The previous newest sample was kept only as the tip: the new one replaces it.
            self.times_s[-1], self.positions_m[-1] = t_s, r
        else:
            self.times_s.append(t_s)
            self.positions_m.append(r)
        self._tip_is_extra = not keep
        if keep:
            self._last_kept_s = t_s
        if len(self.times_s) > self.max_points:
            del self.times_s[0], self.positions_m[0]
        return True


@dataclass(frozen=True)
class BurnArrow:
    """A burn as seen in LVLH: where the deputy was when it started, its thrust direction
    (unit, LVLH at the start) and its delta-v (m/s)."""

    deputy: str
    r_lvlh_m: NDArray
    direction_lvlh: NDArray
    dv_mps: float
    t_start_s: float | None = None  # None when read back from a marker, which has no time


def burn_arrow(deputy: str, burn: Burn, chief_eci: NDArray, r_lvlh_m: NDArray) -> BurnArrow:
    """The arrow of a constant-ECI-acceleration burn (Eyer & Damaren 2009 Eq. 6 fixes its
    direction from the chief's LVLH frame at the burn start; we rotate it back the same way)
    from the chief's ECI state and the deputy's LVLH position at its start."""
    a = np.asarray(burn.accel_eci_mps2, dtype=float)
    norm = float(np.linalg.norm(a))
    direction = dcm_lvlh_eci(chief_eci[:3], chief_eci[3:]) @ (a / norm) if norm > 0 else a
    return BurnArrow(
        deputy,
        np.asarray(r_lvlh_m, dtype=float),
        direction,
        norm * burn.duration_s,
        burn.t_start_s,
    )


def target_orbits(scenario: Scenario, samples: int = TARGET_ORBIT_SAMPLES) -> dict[str, NDArray]:
    """Each guided deputy's target relative orbit, (samples, 6) LVLH [r_m, v_mps], over the
    last chief period before the scenario's end (an ATO target is a single point repeated)."""
    n = scenario.mean_motion
    t_end = scenario.t_final_s
    times = np.linspace(t_end - scenario.period_s, t_end, samples)
    return {
        d.name: np.array([d.target.lvlh_state(n, t) for t in times])
        for d in scenario.deputies
        if d.target is not None and d.target.type in ("ato", "pco", "lvlh")
    }
