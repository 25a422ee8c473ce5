"""The one status both guidance executives report (published on /diagnostics by the node)."""

from __future__ import annotations

from dataclasses import dataclass, field

LEVELS = ("ok", "warn", "error", "stale")


@dataclass(frozen=True)
class GuidanceStatus:
    """Level (ok, warn, error, stale), message, key values, the executive's stage, and
    whether thrust is held at zero because the states cannot be used (``holding``).

    ``values`` carries ``stage`` too when the executive reports one (diagnostics key).
    """

    level: str
    message: str
    values: dict[str, object] = field(default_factory=dict)
    stage: str = ""
    holding: bool = False
