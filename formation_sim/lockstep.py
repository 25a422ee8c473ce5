"""Lockstep barrier (no ROS): the sim steps from t only once every registered node answered t.

Protocol (topic ``/lockstep/ack``, std_msgs/msg/Header, documented in msgs_py.topics):
the sim publishes /clock and every state stamped t; each registered node reads them, does
its work for t, publishes what it commands for t (accel_cmd stamped t, schedules) and then
an ack, header.stamp = t and header.frame_id = its lockstep id (formation-guidance uses
``formation_guidance/<deputy>``, the name of its diagnostics status). The sim waits for the
acks of all ids in its ``lockstep_nodes`` parameter, takes every message already received,
and only then steps t -> t + step_s. An ack for a later time also answers t (a node that
acts only every few steps may ack ahead); an ack from an unregistered id is ignored.
While it waits the sim publishes the messages of t again (``Reoffer``: after 0.5 s, then
less often, up to every 2 s): a node that joined late or was restarted mid-flight, or that
got them before its own publishers had matched, answers t then. The barrier keeps the latest ack
per id, not per process: a node killed after acking t and restarted answers the next time.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from formation_guidance.errors import ParameterError


@dataclass
class LockstepBarrier:
    """Which registered nodes have answered which sim time."""

    expected: tuple[str, ...]
    _latest: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(set(self.expected)) != len(self.expected):
            raise ParameterError(f"parameter lockstep_nodes: repeated id in {list(self.expected)}")

    def ack(self, node_id: str, t_s: float) -> bool:
        """Record an ack; returns False (ignored) for an unregistered id."""
        if node_id not in self.expected:
            return False
        self._latest[node_id] = max(t_s, self._latest.get(node_id, -float("inf")))
        return True

    def missing(self, t_s: float) -> list[str]:
        """Registered ids that have not answered sim time t_s yet, in registration order."""
        # Stamps travel as integer ns (convert.time_from_seconds): compare at that resolution.
        return [n for n in self.expected if self._latest.get(n, -float("inf")) < t_s - 5e-10]

    def last_answered(self, node_id: str) -> float | None:
        return self._latest.get(node_id)


@dataclass
class Reoffer:
    """When the sim, waiting for the acks of t, publishes the messages of t again (wall s).

    ``first_s`` after they went out, and again every ``first_s`` while ``joined`` (the first
    time, or a state reader joined since: its subscriptions may not all be matched yet);
    otherwise each wait twice the last, up to ``max_s``. A node that got the messages before
    it could answer them (its own publishers not matched yet) waits for them again, which
    the sim cannot see; a node planning is indistinguishable from it and takes a while, and
    each offer repeats every per-step topic: hence the back-off."""

    first_s: float = 0.5
    max_s: float = 2.0
    _last: float = 0.0
    _wait: float = 0.0

    def start(self, now: float) -> None:
        """The messages of a new time went out at ``now``."""
        self._last, self._wait = now, self.first_s

    def due(self, now: float, joined: bool) -> bool:
        """Whether to offer them again at ``now``; True counts as an offer."""
        if now - self._last <= (self.first_s if joined else self._wait):
            return False
        self._last = now
        self._wait = self.first_s if joined else min(2.0 * self._wait, self.max_s)
        return True
