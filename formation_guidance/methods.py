"""The method registry: every guidance method by name, what kind it is and where it comes from.

Scenario validation, the planners, the guidance node, the demo and the CLI all consult this
table; a method is added here once. ``kind``: ``impulsive`` methods plan burns offline (a
plan JSON) and the impulsive executive flies them; ``continuous`` methods are feedback laws
run every control period by the continuous executive; ``coast`` flies no thrust;
``formation`` methods plan every deputy together offline (one plan per deputy, many short
burns approximating a continuous control).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from formation_guidance.errors import ScenarioError

MethodKind = Literal["impulsive", "continuous", "coast", "formation"]


@dataclass(frozen=True)
class Method:
    name: str
    kind: MethodKind
    source: str  # paper and section
    summary: str
    node: bool = True  # the guidance node can fly it


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method(
            "stm",
            "impulsive",
            "Eyer & Damaren 2009 Secs 4-5",
            "HCW two-impulse (Eq. 14), (t1, t2) optimised by SQP on the J2-J6 finite-burn model",
        ),
        Method(
            "stm_corrected",
            "impulsive",
            "beyond Eyer & Damaren 2009",
            "stm with the impulses corrected against the nonlinear finite-burn model",
        ),
        Method(
            "baseline",
            "impulsive",
            "Eyer & Damaren 2009 Table 1",
            "the paper's baseline manoeuvres",
            node=False,
        ),
        Method(
            "lyapunov",
            "continuous",
            "Sengupta 2003 Eqs 5.11-5.31",
            "Lyapunov continuous control on the unit-sphere relative motion",
        ),
        Method(
            "mean_oe_feedback",
            "continuous",
            "Vadali 1999 / Gauss equations",
            "mean orbital element feedback control",
        ),
        Method(
            "collocation",
            "formation",
            "Lim & Bang 2008",
            "Hermite-Simpson collocation NLP on Hill's equations for all deputies at once, "
            "collision avoidance, polygon PCO final configuration",
        ),
        Method("none", "coast", "-", "no guidance: every spacecraft coasts", node=False),
    )
}


def names(kind: MethodKind | None = None, *, node: bool | None = None) -> tuple[str, ...]:
    """Registered method names, optionally of one kind or only those the node can fly."""
    return tuple(
        m.name
        for m in METHODS.values()
        if (kind is None or m.kind == kind) and (node is None or m.node == node)
    )


def method(name: object, key: str = "maneuver.method", *, node: bool = False) -> Method:
    """The registered method called ``name``; ScenarioError naming ``key`` otherwise (with
    ``node``, only methods the guidance node can fly)."""
    known = names(node=True) if node else names()
    if not isinstance(name, str) or name not in known:
        raise ScenarioError(f"{key}: must be one of {', '.join(known)}, got {name!r}")
    return METHODS[name]


def is_continuous(name: str) -> bool:
    return name in METHODS and METHODS[name].kind == "continuous"
