"""Goal text checked as the operator types it, the way the planner will check it.

The planner refuses a goal with a syntax error, an unknown predicate or an unknown object
(svip.skills.pddl.parse_goal stops at the first); the console names every unknown predicate
and every unknown object at once, so that one look tells what to fix, then runs the planner's
own check for what is left (argument counts and types)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from svip.skills.operators import DomainModel
from svip.skills.pddl import conjunction, parse_goal, parse_sexpr
from svip.strips.task import is_variable


@dataclass(frozen=True)
class GoalCheck:
    """The verdict on a goal text: `ok`, a one-line `message` for the operator, and the
    unknown predicates and objects it names (empty when none)."""

    ok: bool
    message: str
    unknown_predicates: tuple[str, ...] = ()
    unknown_objects: tuple[str, ...] = ()


class GoalChecker:
    """Checks goal formulas against a planner domain, its named regions and the objects seen
    now. An empty goal is the planner's default goal (`default_goal`)."""

    def __init__(self, domain: DomainModel, regions: Iterable[str], default_goal: str) -> None:
        self.domain = domain
        self.regions = tuple(regions)
        self.default_goal = default_goal

    def known_objects(self, seen: Iterable[str]) -> dict[str, str]:
        """Name -> PDDL type of everything a goal may name: the domain's constants, the seen
        objects and the regions."""
        known = dict(self.domain.constants)
        known |= {name: "obj" for name in seen}
        known |= {name: "region" for name in self.regions}
        return known

    def check(self, text: str, seen: Iterable[str]) -> GoalCheck:
        text = text.strip()
        if not text:
            return GoalCheck(True, f"empty: the planner's default goal {self.default_goal}")
        try:
            literals = conjunction(parse_sexpr(text), "goal")
        except ValueError as exc:
            return GoalCheck(False, str(exc))
        if not literals:
            return GoalCheck(False, "goal: empty conjunction")
        known = self.known_objects(seen)
        predicates: list[str] = []
        objects: list[str] = []
        for literal in literals:
            name, *terms = literal.atom
            if name not in self.domain.predicates and name not in predicates:
                predicates.append(name)
            for term in terms:
                if not is_variable(term) and term not in known and term not in objects:
                    objects.append(term)
        if predicates or objects:
            parts = []
            if predicates:
                parts.append(f"unknown {_plural('predicate', predicates)} {_quoted(predicates)}")
            if objects:
                parts.append(
                    f"unknown {_plural('object', objects)} {_quoted(objects)} "
                    f"(known: {', '.join(sorted(known))})"
                )
            return GoalCheck(False, "goal: " + "; ".join(parts), tuple(predicates), tuple(objects))
        try:
            parse_goal(text, self.domain, known)
        except ValueError as exc:
            return GoalCheck(False, str(exc))
        count = len(literals)
        return GoalCheck(True, f"ok: {count} literal{'s' if count != 1 else ''}")


def _plural(word: str, items: list[str]) -> str:
    return word if len(items) == 1 else f"{word}s"


def _quoted(items: list[str]) -> str:
    return ", ".join(f"'{item}'" for item in items)
