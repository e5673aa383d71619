"""The STRIPS task: typed objects, literals, lifted action schemas, derived-predicate rules
(axioms), ground actions and the planning task that holds them, the type table, and the
front end from domains and problems parsed by the `pddl` package (`from_pddl`).

Atoms are tuples (predicate, arg, ...); terms starting with '?' are variables.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

Atom = tuple[str, ...]
ROOT_TYPE = "object"


def is_variable(term: str) -> bool:
    return term.startswith("?")


def format_atom(atom: Atom) -> str:
    return f"({' '.join(atom)})"


@dataclass(frozen=True)
class Literal:
    atom: Atom
    positive: bool = True

    def __str__(self) -> str:
        return format_atom(self.atom) if self.positive else f"(not {format_atom(self.atom)})"


def lit(*atom: str) -> Literal:
    return Literal(tuple(atom), True)


def neg(*atom: str) -> Literal:
    return Literal(tuple(atom), False)


@dataclass(frozen=True)
class ActionSchema:
    """A lifted STRIPS action. `parameters` are (?name, type) pairs; every variable of the
    precondition and effects must be a parameter."""

    name: str
    parameters: tuple[tuple[str, str], ...]
    precondition: tuple[Literal, ...] = ()
    add: tuple[Atom, ...] = ()
    delete: tuple[Atom, ...] = ()
    cost: float = 1.0

    def __post_init__(self) -> None:
        declared = {p for p, _ in self.parameters}
        if len(declared) != len(self.parameters):
            raise ValueError(f"action {self.name}: a parameter is declared twice")
        atoms = [lit_.atom for lit_ in self.precondition] + list(self.add) + list(self.delete)
        for atom in atoms:
            for term in atom[1:]:
                if is_variable(term) and term not in declared:
                    raise ValueError(
                        f"action {self.name}: {term} in {format_atom(atom)} is not a parameter"
                    )
        if self.cost < 0:
            raise ValueError(f"action {self.name}: negative cost {self.cost}")


@dataclass(frozen=True)
class Axiom:
    """A derived-predicate rule head :- body; variables of the body not in the head are
    existential. `parameters` types every variable."""

    head: Atom
    parameters: tuple[tuple[str, str], ...]
    body: tuple[Literal, ...]

    def __post_init__(self) -> None:
        declared = {p for p, _ in self.parameters}
        for atom in [self.head] + [b.atom for b in self.body]:
            for term in atom[1:]:
                if is_variable(term) and term not in declared:
                    raise ValueError(f"axiom {format_atom(self.head)}: {term} is not typed")


@dataclass(frozen=True)
class GroundAction:
    name: str
    args: tuple[str, ...]
    pre: frozenset[Atom]
    pre_neg: frozenset[Atom]
    add: frozenset[Atom]
    delete: frozenset[Atom]
    cost: float = 1.0

    def __str__(self) -> str:
        return format_atom((self.name, *self.args))


@dataclass(frozen=True)
class PlanningTask:
    """A problem over a domain: typed objects (name -> type), type parents, initial atoms, a
    conjunctive goal, action schemas and axioms."""

    init: frozenset[Atom]
    goal: tuple[Literal, ...]
    actions: tuple[ActionSchema, ...]
    objects: dict[str, str] | None = None
    types: dict[str, str | None] = field(default_factory=dict)
    axioms: tuple[Axiom, ...] = ()


# -- types ----------------------------------------------------------------------------------------
class TypeTable:
    def __init__(self, types: dict[str, str | None], objects: dict[str, str] | None) -> None:
        self.parents = dict(types)
        self.objects = objects
        for t, parent in self.parents.items():
            seen = {t}
            while parent is not None and parent != ROOT_TYPE:
                if parent in seen:
                    raise ValueError(f"type hierarchy has a cycle through '{t}'")
                seen.add(parent)
                parent = self.parents.get(parent)
        self._members: dict[str, tuple[str, ...]] = {}

    def is_a(self, t: str, wanted: str) -> bool:
        while t is not None:
            if t == wanted or wanted == ROOT_TYPE:
                return True
            t = self.parents.get(t)
        return False

    def fits(self, obj: str, wanted: str) -> bool:
        if self.objects is None or wanted == ROOT_TYPE:
            return True
        t = self.objects.get(obj)
        return t is not None and self.is_a(t, wanted)

    def members(self, wanted: str) -> tuple[str, ...]:
        if self.objects is None:
            raise ValueError(
                f"a parameter of type '{wanted}' is not bound by any positive "
                "precondition: objects with types are needed to enumerate it"
            )
        if wanted not in self._members:
            self._members[wanted] = tuple(
                sorted(o for o, t in self.objects.items() if self.is_a(t, wanted))
            )
        return self._members[wanted]


# -- from the `pddl` package ----------------------------------------------------------------------
def _terms(predicate: Any) -> Atom:
    from pddl.logic.terms import Variable

    return (
        str(predicate.name),
        *(f"?{t.name}" if isinstance(t, Variable) else str(t.name) for t in predicate.terms),
    )


def _literals(formula: Any, where: str) -> tuple[list[Literal], list[tuple[str, str]]]:
    """A conjunction of literals (with existential quantifiers) -> literals, extra variables."""
    from pddl.logic.base import And, ExistsCondition, Not
    from pddl.logic.predicates import Predicate

    if formula is None:
        return [], []
    if isinstance(formula, Predicate):
        return [Literal(_terms(formula))], []
    if isinstance(formula, Not) and isinstance(formula.argument, Predicate):
        return [Literal(_terms(formula.argument), False)], []
    if isinstance(formula, And):
        lits, extra = [], []
        for part in formula.operands:
            a, b = _literals(part, where)
            lits += a
            extra += b
        return lits, extra
    if isinstance(formula, ExistsCondition):
        lits, extra = _literals(formula.condition, where)
        return lits, [*_typed(formula.variables, where), *extra]
    raise ValueError(
        f"{where}: unsupported formula {formula} (only conjunctions of literals and 'exists')"
    )


def _typed(variables: Iterable[Any], where: str) -> list[tuple[str, str]]:
    out = []
    if isinstance(variables, (set, frozenset)):
        variables = sorted(variables, key=lambda v: str(v.name))
    for v in variables:
        tags = sorted(v.type_tags)
        if len(tags) > 1:
            raise ValueError(f"{where}: 'either' types are not supported (?{v.name})")
        out.append((f"?{v.name}", str(tags[0]) if tags else ROOT_TYPE))
    return out


def _effects(effect: Any, where: str) -> tuple[list[Atom], list[Atom]]:
    from pddl.logic.base import And, Not
    from pddl.logic.predicates import Predicate

    parts = effect.operands if isinstance(effect, And) else ([effect] if effect is not None else [])
    add, delete = [], []
    for p in parts:
        if isinstance(p, Predicate):
            add.append(_terms(p))
        elif isinstance(p, Not) and isinstance(p.argument, Predicate):
            delete.append(_terms(p.argument))
        else:
            raise ValueError(f"{where}: unsupported effect {p} (only literals)")
    return add, delete


def from_pddl(domain: Any, problem: Any) -> PlanningTask:
    """A PlanningTask from a domain and a problem parsed by the `pddl` package."""
    types = {str(k): (None if v is None else str(v)) for k, v in dict(domain.types).items()}
    objects = {str(c.name): _single_type(c) for c in domain.constants}
    objects.update({str(o.name): _single_type(o) for o in problem.objects})
    actions = []
    for a in sorted(domain.actions, key=lambda a: str(a.name)):
        where = f"action {a.name}"
        pre, extra = _literals(a.precondition, where)
        add, delete = _effects(a.effect, where)
        actions.append(
            ActionSchema(
                str(a.name),
                tuple(_typed(a.parameters, where) + extra),
                tuple(pre),
                tuple(add),
                tuple(delete),
            )
        )
    axioms = []
    for dp in domain.derived_predicates:
        where = f"derived {dp.predicate.name}"
        body, extra = _literals(dp.condition, where)
        head_vars = _typed(dp.predicate.terms, where)
        axioms.append(Axiom(_terms(dp.predicate), tuple(head_vars + extra), tuple(body)))
    goal, extra = _literals(problem.goal, "goal")
    if extra:
        raise ValueError("goal: existential goals are not supported")
    init = frozenset(_terms(p) for p in problem.init)
    return PlanningTask(init, tuple(goal), tuple(actions), objects, types, tuple(axioms))


def _single_type(term: Any) -> str:
    tags = sorted(term.type_tags)
    if len(tags) > 1:
        raise ValueError(f"object {term.name}: 'either' types are not supported")
    return str(tags[0]) if tags else ROOT_TYPE
