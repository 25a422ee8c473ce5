"""A client of the standard lifecycle services of one managed node (``/<node>/change_state``,
``/<node>/get_state``, lifecycle_msgs), for the demo's supervisor and the tests.

Every call is bounded: it spins the given executor until the answer or ``timeout_s`` (wall)
and raises LifecycleError naming the node and the transition otherwise.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from formation_guidance.errors import FormationError

# Transition labels of lifecycle_msgs/msg/Transition, as ``change_state`` takes them, and
# the state each one ends in when it succeeds.
GOAL_STATE = {
    "configure": "inactive",
    "activate": "active",
    "deactivate": "inactive",
    "cleanup": "unconfigured",
    "shutdown": "finalized",
}
TRANSITIONS = tuple(GOAL_STATE)
# A service can look ready before its response writer has matched this client's reader
# (DDS discovers each topic on its own): the answer to a request sent then never comes.
# Such a request is given up after this long and the node's state asked instead.
ATTEMPT_S = 5.0


class LifecycleError(FormationError):
    """A lifecycle service did not answer in time or refused the transition; ``target``
    names the node."""

    def __init__(self, message: str, target: str = "") -> None:
        super().__init__(message)
        self.target = target


class LifecycleClient:
    """``change_state`` and ``get_state`` of the managed node ``target`` (its node name)."""

    def __init__(
        self, node: Any, executor: Any, target: str, alive: Callable[[], bool] | None = None
    ) -> None:
        """``alive`` (e.g. a process's ``running``) ends a wait early when it turns false."""
        from lifecycle_msgs.srv import ChangeState, GetState

        self.target = target
        self._alive = alive
        self._executor = executor
        self._node = node
        self._change = node.create_client(ChangeState, f"/{target}/change_state")
        self._get = node.create_client(GetState, f"/{target}/get_state")

    def _check_alive(self, what: str) -> None:
        if self._alive is not None and not self._alive():
            raise LifecycleError(f"{self.target}: exited before answering {what}", self.target)

    def _call(
        self, client: Any, request: Any, what: str, timeout_s: float, attempt_s: float = 1e9
    ) -> Any:
        """The answer, or None when ``attempt_s`` passed without one (the request is then
        abandoned); LifecycleError after ``timeout_s`` or when the node exited."""
        deadline = time.monotonic() + timeout_s
        while not client.service_is_ready():
            self._check_alive(what)
            if time.monotonic() > deadline:
                raise LifecycleError(
                    f"{self.target}: no {what} service within {timeout_s} s"
                    f" ({self._graph(client)})",
                    self.target,
                )
            self._executor.spin_once(timeout_sec=0.05)
        future = client.call_async(request)
        give_up = min(deadline, time.monotonic() + attempt_s)
        while not future.done():
            self._check_alive(what)
            if time.monotonic() > give_up:
                client.remove_pending_request(future)
                if give_up < deadline:
                    return None
                raise LifecycleError(
                    f"{self.target}: {what} did not answer within {timeout_s} s", self.target
                )
            self._executor.spin_once(timeout_sec=0.05)
        return future.result()

    def _graph(self, client: Any) -> str:
        """What this client's node sees of the service, for an error: a server seen but
        not matched (or one that left) reads differently from no such node at all."""
        try:
            name = client.srv_name
            nodes = sorted(n for n, _ns in self._node.get_node_names_and_namespaces())
            return (
                f"servers of {name}: {self._node.count_services(name)}, "
                f"nodes seen: {', '.join(nodes) or 'none'}"
            )
        except Exception as exc:  # the context may be gone: the error still names the node
            return f"graph not readable: {exc}"

    def get_state(self, timeout_s: float = 30.0) -> str:
        """The node's current state label (unconfigured, inactive, active, finalized)."""
        from lifecycle_msgs.srv import GetState

        deadline = time.monotonic() + timeout_s
        while True:  # a lost answer is asked again (get_state changes nothing)
            left = max(deadline - time.monotonic(), 0.1)
            resp = self._call(self._get, GetState.Request(), "get_state", left, ATTEMPT_S)
            if resp is not None:
                return resp.current_state.label

    def change_state(self, transition: str, timeout_s: float = 30.0) -> None:
        """Trigger a transition by label; LifecycleError when refused or failed."""
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState

        if transition not in TRANSITIONS:
            raise LifecycleError(f"transition must be one of {', '.join(TRANSITIONS)}")
        req = ChangeState.Request(transition=Transition(label=transition))
        deadline = time.monotonic() + timeout_s
        while True:
            left = max(deadline - time.monotonic(), 0.1)
            resp = self._call(self._change, req, transition, left, ATTEMPT_S)
            if resp is not None:
                if not resp.success:
                    raise LifecycleError(f"{self.target}: {transition} failed", self.target)
                return
            # No answer: did the request arrive (the state tells), or must it go again?
            if self.get_state(max(deadline - time.monotonic(), 0.1)) == GOAL_STATE[transition]:
                return
