"""The package's exception hierarchy: one base class, specific errors below it."""


class FormationError(Exception):
    """Base class of every error this package raises on purpose."""


class ScenarioError(FormationError, ValueError):
    """A scenario (YAML or dict) is invalid; the message names the bad key."""


class PlanningError(FormationError):
    """A guidance method could not produce a plan (singular geometry, no feasible point)."""


class PropagationError(FormationError):
    """The propagator met a non-finite state or failed to integrate."""
