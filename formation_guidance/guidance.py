"""Old import path of the impulsive executive, kept for the golden-bag replay scripts
(test/test_replay.py, bags/): new code imports ``impulsive_executive``.

Here ``GuidanceExecutive`` keeps its old signature ``(scenario, deputy, method, ...)`` and
translates the scenario at this edge (``Scenario.guidance_spec``) into the executive's spec.
"""

from __future__ import annotations

from typing import Any

from formation_guidance import impulsive_executive
from formation_guidance.impulsive_executive import plan_epoch_states

__all__ = ["GuidanceExecutive", "plan_epoch_states"]


def GuidanceExecutive(
    scenario: Any, deputy: str, method: str | None = None, *args: Any, **kwargs: Any
) -> impulsive_executive.GuidanceExecutive:
    """The impulsive executive of ``scenario``'s ``deputy`` flying ``method``."""
    spec = scenario.guidance_spec(deputy, method)
    return impulsive_executive.GuidanceExecutive(spec, *args, **kwargs)
