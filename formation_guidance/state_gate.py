"""The one gate on received states: missing, non-finite, not an orbit, stale, synchronised.

Both executives and the guidance node's lockstep path ask this gate whether the latest chief
and deputy states can be used, and whether they describe the same sim instant.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

# Stamps closer than this are the same sim instant. Sim times come from the sim's step grid
# (exact in lockstep and in the golden bags); the margin only absorbs a stamp that went
# through a ROS Time (integer ns): 1 ns rounding is far inside it, one sim step far outside.
SAME_TIME_S = 1e-6
# A position this close to the centre of the central body is no orbit (r = 0 divides by zero
# in gravity, frames and elements); the chief's angular momentum must not vanish either, or
# its LVLH frame (z = h/|h|) is undefined. Real states are ~1e6 times farther out.
MIN_RADIUS_M = 1.0
MIN_ANGULAR_MOMENTUM_M2PS = 1e-6


def same_time(t0_s: float, t1_s: float) -> bool:
    """Whether two sim times are the same sim instant."""
    return abs(t0_s - t1_s) <= SAME_TIME_S


class StateGate:
    """Latest (t, x) of each named spacecraft, judged against the sim time ``now_s``.

    ``names`` are in stack order (chief first); states of other names are ignored.
    """

    def __init__(self, names: Sequence[str], stale_after_s: float = 60.0) -> None:
        self.names = tuple(names)
        self.stale_after_s = float(stale_after_s)
        self._latest: dict[str, tuple[float, NDArray]] = {}
        # Set by the node's wall-clock watchdog while no /clock or state arrives: sim-time
        # staleness cannot see a sim that stopped publishing altogether.
        self.silence: str | None = None

    def on_state(self, name: str, t_s: float, x: NDArray) -> bool:
        """Keep a received state; False (ignored) when ``name`` is not gated."""
        if name not in self.names:
            return False
        self._latest[name] = (float(t_s), np.asarray(x, dtype=float))
        return True

    def latest(self, name: str) -> tuple[float, NDArray] | None:
        return self._latest.get(name)

    def missing(self) -> str | None:
        """The first name with no state received yet, or None."""
        return next((n for n in self.names if n not in self._latest), None)

    def problem(self, now_s: float) -> str | None:
        """Why the states cannot be used at ``now_s`` (missing, non-finite, no orbit: at the
        centre or, for the chief, without angular momentum; stale; silent in wall time), or
        None."""
        if self.silence is not None and self.missing() is None:
            return self.silence
        for n in self.names:
            if n not in self._latest:
                return f"no state of {n} received yet"
            t, x = self._latest[n]
            if not np.all(np.isfinite(x)):
                return f"state of {n} is not finite"
            orbit = _orbit_problem(x, chief=n == self.names[0])
            if orbit:
                return f"state of {n} {orbit}"
            if now_s - t > self.stale_after_s:
                return f"state of {n} is stale ({now_s - t:.1f} s old)"
        return None

    def synchronized(self) -> tuple[float, NDArray] | None:
        """(t, (len(names), 6) states) when every latest state is of the same sim time
        (``same_time``), stamped with the first name's time; else None."""
        if self.missing() is not None:
            return None
        t0 = self._latest[self.names[0]][0]
        if not all(same_time(self._latest[n][0], t0) for n in self.names):
            return None
        return t0, np.array([self._latest[n][1] for n in self.names])


def _orbit_problem(x: NDArray, chief: bool) -> str | None:
    """Why a finite ECI state is no orbit to plan or fly from, or None."""
    r = float(np.linalg.norm(x[:3]))
    if r < MIN_RADIUS_M:
        return f"is at r = {r:.3g} m (the centre of the central body)"
    if chief and float(np.linalg.norm(np.cross(x[:3], x[3:6]))) < MIN_ANGULAR_MOMENTUM_M2PS:
        return "has no angular momentum (r parallel to v: no LVLH frame)"
    return None
