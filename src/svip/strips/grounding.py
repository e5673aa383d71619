"""Grounding of a STRIPS task by relaxed reachability: semi-naive joins over the atoms
reachable from the initial state (an index of them by predicate and argument), so that actions
and axioms are only instantiated with arguments that can matter; static predicates are checked
while grounding and left out of the ground actions. Also the stratification of the derived
predicates, and PlanningTimeout (the deadline passed).
"""

from __future__ import annotations

import itertools
import time
from collections import defaultdict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from svip.strips.task import (
    Atom,
    Axiom,
    GroundAction,
    Literal,
    PlanningTask,
    TypeTable,
    is_variable,
)

Binding = dict[str, str]


class PlanningTimeout(Exception):
    pass


class _Pat:
    """A lifted atom compiled for grounding: which arguments are variables."""

    __slots__ = ("arity", "pred", "terms", "var")

    def __init__(self, atom: Atom) -> None:
        self.pred, self.terms = atom[0], atom[1:]
        self.var = tuple(is_variable(t) for t in self.terms)
        self.arity = len(atom)

    def subst(self, b: Binding) -> Atom:
        return (self.pred, *[b[t] if v else t for t, v in zip(self.terms, self.var, strict=True)])


def _match(
    atom: Atom, pattern: _Pat, binding: Binding, types: dict[str, str], table: TypeTable
) -> Binding | None:
    if len(atom) != pattern.arity:
        return None
    out = binding
    for term, var, value in zip(pattern.terms, pattern.var, atom[1:], strict=True):
        if var:
            bound = out.get(term)
            if bound is None:
                if not table.fits(value, types[term]):
                    return None
                if out is binding:
                    out = dict(binding)
                out[term] = value
            elif bound != value:
                return None
        elif term != value:
            return None
    return out


class _AtomIndex:
    """Reachable atoms by predicate and by (predicate, position, value), with the ones added in
    the last round apart (semi-naive evaluation)."""

    def __init__(self) -> None:
        self.all: dict[str, list[Atom]] = defaultdict(list)
        self.by_arg: dict[tuple[str, int, str], list[Atom]] = defaultdict(list)
        self.members: set[Atom] = set()
        self.delta: dict[str, list[Atom]] = defaultdict(list)
        self.delta_set: set[Atom] = set()
        self.pending: list[Atom] = []

    def add(self, atom: Atom) -> None:
        if atom not in self.members:
            self.members.add(atom)
            self.pending.append(atom)

    def next_round(self) -> bool:
        """Move the atoms added since the last round into `delta`; False when there are none."""
        self.delta, self.delta_set = defaultdict(list), set(self.pending)
        for atom in self.pending:
            self.all[atom[0]].append(atom)
            self.delta[atom[0]].append(atom)
            for i, value in enumerate(atom[1:]):
                self.by_arg[(atom[0], i, value)].append(atom)
        self.pending = []
        return bool(self.delta_set)

    def candidates(self, pattern: _Pat, binding: Binding, delta: bool) -> Sequence[Atom]:
        """Atoms that may match `pattern` under `binding`: the smallest bucket of a bound
        argument (all of the predicate's atoms when none is bound)."""
        if delta:
            return self.delta.get(pattern.pred, ())
        best: Sequence[Atom] = self.all.get(pattern.pred, ())
        for i, (term, var) in enumerate(zip(pattern.terms, pattern.var, strict=True)):
            value = binding.get(term) if var else term
            if value is not None:
                bucket = self.by_arg.get((pattern.pred, i, value), ())
                if len(bucket) < len(best):
                    best = bucket
                    if not best:
                        break
        return best


def _joins(
    positives: Sequence[_Pat],
    types: dict[str, str],
    table: TypeTable,
    index: _AtomIndex,
    first_round: bool,
) -> Iterator[Binding]:
    """Bindings of `positives` over reachable atoms that use at least one atom of the last
    round (all bindings in the first round)."""
    if not positives:
        if first_round:
            yield {}
        return
    pivots = [None] if first_round else range(len(positives))
    for pivot in pivots:
        if pivot is not None and not index.delta.get(positives[pivot].pred):
            continue
        rest = [i for i in range(len(positives)) if i != pivot]
        first = [pivot] if pivot is not None else []
        yield from _extend(positives, first, rest, {}, pivot, types, table, index)


def _extend(positives, forced, rest, binding, pivot, types, table, index) -> Iterator[Binding]:
    """Depth-first join; the next literal is the forced one (the pivot), else the one with the
    fewest candidates under the current binding."""
    if forced:
        i, rest_after = forced[0], rest
        candidates = index.candidates(positives[i], binding, delta=True)
    elif rest:
        scored = [(len(index.candidates(positives[j], binding, False)), j) for j in rest]
        _, i = min(scored)
        rest_after = [j for j in rest if j != i]
        candidates = index.candidates(positives[i], binding, delta=False)
    else:
        yield binding
        return
    pattern = positives[i]
    for atom in candidates:
        # literals before the pivot (in the original order) may not use this round's atoms,
        # so that every binding is produced once
        if pivot is not None and i < pivot and atom in index.delta_set:
            continue
        b = _match(atom, pattern, binding, types, table)
        if b is not None:
            yield from _extend(positives, [], rest_after, b, pivot, types, table, index)


def _complete(
    binding: Binding, params: Sequence[tuple[str, str]], table: TypeTable
) -> Iterator[Binding]:
    """Bind the parameters no positive precondition binds, from the objects of their type."""
    free = [(p, t) for p, t in params if p not in binding]
    if not free:
        yield binding
        return
    for values in itertools.product(*(table.members(t) for _, t in free)):
        b = dict(binding)
        b.update({p: v for (p, _), v in zip(free, values, strict=True)})
        yield b


@dataclass
class Grounded:
    actions: list[GroundAction]
    axioms: list[tuple[Atom, frozenset[Atom], frozenset[Atom]]]  # head, body+, body-
    reachable: set[Atom]
    derived_preds: set[str]
    strata: dict[str, int]


def _stratify(axioms: Sequence[Axiom]) -> dict[str, int]:
    derived = {ax.head[0] for ax in axioms}
    strata = dict.fromkeys(derived, 0)
    for _ in range(len(derived) + 1):
        changed = False
        for ax in axioms:
            for b in ax.body:
                p = b.atom[0]
                if p in derived:
                    need = strata[p] + (0 if b.positive else 1)
                    if strata[ax.head[0]] < need:
                        strata[ax.head[0]] = need
                        changed = True
        if not changed:
            return strata
    raise ValueError("derived predicates are not stratified (negation through a cycle)")


@dataclass
class _Rule:
    """An action schema or an axiom compiled for grounding."""

    name: str
    params: tuple[tuple[str, str], ...]
    types: dict[str, str]
    positives: list[_Pat]  # every positive condition (the join)
    static_neg: list[_Pat]  # negative conditions on static predicates (checked once)
    pre: list[_Pat]  # positive conditions on fluents (kept)
    pre_neg: list[_Pat]  # negative conditions on fluents (kept)
    add: list[_Pat]
    delete: list[_Pat]
    cost: float = 0.0


def _rule(
    name: str,
    params,
    conditions: Sequence[Literal],
    add: Sequence[Atom],
    delete: Sequence[Atom],
    fluents: set[str],
    cost: float = 0.0,
) -> _Rule:
    return _Rule(
        name,
        tuple(params),
        dict(params),
        [_Pat(x.atom) for x in conditions if x.positive],
        [_Pat(x.atom) for x in conditions if not x.positive and x.atom[0] not in fluents],
        [_Pat(x.atom) for x in conditions if x.positive and x.atom[0] in fluents],
        [_Pat(x.atom) for x in conditions if not x.positive and x.atom[0] in fluents],
        [_Pat(a) for a in add],
        [_Pat(a) for a in delete],
        cost,
    )


def ground(task: PlanningTask, deadline: float = float("inf")) -> Grounded:
    table = TypeTable(task.types, task.objects)
    derived = {ax.head[0] for ax in task.axioms}
    fluents = derived | {a[0] for s in task.actions for a in (*s.add, *s.delete)}
    init = set(task.init)
    index = _AtomIndex()
    for atom in init:
        index.add(atom)
    schemas = [
        _rule(s.name, s.parameters, s.precondition, s.add, s.delete, fluents, s.cost)
        for s in task.actions
    ]
    rules = [
        _rule(ax.head[0], ax.parameters, ax.body, (ax.head,), (), fluents) for ax in task.axioms
    ]
    actions: dict[tuple[str, tuple[str, ...]], GroundAction] = {}
    axioms: dict[tuple, tuple[Atom, frozenset[Atom], frozenset[Atom]]] = {}

    def bindings(r: _Rule, first: bool) -> Iterator[Binding]:
        for partial in _joins(r.positives, r.types, table, index, first):
            for b in _complete(partial, r.params, table):
                if not any(p.subst(b) in init for p in r.static_neg):
                    yield b

    def check() -> None:
        # before each rule, not each round: a round over a planner's optimistic streams
        # grounds thousands of actions
        if time.perf_counter() > deadline:
            raise PlanningTimeout

    first = True
    while index.next_round():
        for r in rules:
            check()
            for b in bindings(r, first):
                head = r.add[0].subst(b)
                key = (
                    head,
                    frozenset(p.subst(b) for p in r.pre),
                    frozenset(p.subst(b) for p in r.pre_neg),
                )
                axioms.setdefault(key, key)
                index.add(head)
        for r in schemas:
            check()
            for b in bindings(r, first):
                args = tuple(b[p] for p, _ in r.params)
                if (r.name, args) in actions:
                    continue
                ga = GroundAction(
                    r.name,
                    args,
                    frozenset(p.subst(b) for p in r.pre),
                    frozenset(p.subst(b) for p in r.pre_neg),
                    frozenset(p.subst(b) for p in r.add),
                    frozenset(p.subst(b) for p in r.delete),
                    r.cost,
                )
                actions[(r.name, args)] = ga
                for a in ga.add:
                    index.add(a)
        first = False
    return Grounded(
        list(actions.values()),
        list(axioms.values()),
        index.members,
        derived,
        _stratify(task.axioms),
    )
