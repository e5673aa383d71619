"""Planning: the symbolic skeleton search (the TAMP planner builds on it)."""

from svip.planning.symbolic import (
    ActionSchema,
    Atom,
    Axiom,
    GroundAction,
    Literal,
    PlanningTask,
    SearchResult,
    format_atom,
    from_pddl,
    lit,
    neg,
    plan,
    solve,
    validate_plan,
)

__all__ = [
    "ActionSchema",
    "Atom",
    "Axiom",
    "GroundAction",
    "Literal",
    "PlanningTask",
    "SearchResult",
    "format_atom",
    "from_pddl",
    "lit",
    "neg",
    "plan",
    "solve",
    "validate_plan",
]
