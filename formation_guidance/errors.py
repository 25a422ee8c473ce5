"""The package's exception hierarchy: one base class, specific errors below it."""


class FormationError(Exception):
    """Base class of every error this package raises on purpose."""


class ScenarioError(FormationError, ValueError):
    """A scenario (YAML or dict) is invalid; the message names the bad key."""


class PlanningError(FormationError):
    """A guidance method could not produce a plan (singular geometry, no feasible point)."""


class PropagationError(FormationError):
    """The propagator met a non-finite state or failed to integrate.

    ``spacecraft`` (name or index) and ``t_s`` (sim time) say where, when known.
    """

    def __init__(
        self, message: str, spacecraft: str | int | None = None, t_s: float | None = None
    ) -> None:
        super().__init__(message)
        self.spacecraft = spacecraft
        self.t_s = t_s


class ParameterError(FormationError, ValueError):
    """A node parameter is invalid; the message names the parameter."""


class MessageError(FormationError):
    """A message from outside (a topic) is refused at the boundary; the message says why.

    Deliberately not a ValueError: a bad message while running is counted and reported, never
    mistaken for a bad parameter (which ends a node with exit code 2). ``decoded`` is what the
    message said when it is still worth acting on (a non-finite state: the state gate holds on
    it), else None."""

    def __init__(self, message: str, decoded: object = None) -> None:
        super().__init__(message)
        self.decoded = decoded


class BagError(FormationError):
    """A bag cannot be written or read as asked (bad path, unknown topic, closed writer)."""
