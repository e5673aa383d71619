"""Symbolic planning over STRIPS with typed objects, negative preconditions and derived
predicates (axioms, stratified negation): the skeleton search of the TAMP planner.

- Grounding by relaxed reachability (semi-naive joins over the atoms reachable from the initial
  state), so actions are only instantiated with arguments that can matter; static predicates are
  checked while grounding and left out of the ground actions.
- Search: lazy greedy best-first with preferred operators (helpful actions of the relaxed plan),
  or A* / weighted A*; heuristics h_FF (relaxed plan on h_add supporters), h_add, h_max, blind.
  Negative preconditions and negative goals are ignored by the relaxations, never by the search.
- A plan is a list of GroundAction; no plan gives `plan = None` and a reason starting with
  "no plan" (unreachable goal atoms, an exhausted search space, or the time limit).

Atoms are tuples (predicate, arg, ...); terms starting with '?' are variables.
"""

from __future__ import annotations

import heapq
import itertools
import time
from collections import defaultdict
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

Atom = tuple[str, ...]
Binding = dict[str, str]
ROOT_TYPE = "object"

HEURISTICS = ("ff", "hadd", "hmax", "blind")
ALGORITHMS = ("gbfs", "astar", "lazy-astar")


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


@dataclass(frozen=True)
class SearchResult:
    plan: list[GroundAction] | None
    status: str  # 'solved' | 'unsolvable' | 'timeout' | 'limit' (max_expanded reached)
    reason: str
    expanded: int = 0
    evaluated: int = 0
    n_ground_actions: int = 0
    ground_time_s: float = 0.0
    search_time_s: float = 0.0

    @property
    def solved(self) -> bool:
        return self.plan is not None

    @property
    def cost(self) -> float:
        return sum(a.cost for a in self.plan) if self.plan is not None else float("inf")

    @property
    def time_s(self) -> float:
        return self.ground_time_s + self.search_time_s


class PlanningTimeout(Exception):
    pass


class ExpansionLimit(Exception):
    pass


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


# -- grounding ------------------------------------------------------------------------------------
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
class _Grounded:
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


def ground(task: PlanningTask, deadline: float = float("inf")) -> _Grounded:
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

    first = True
    while index.next_round():
        if time.perf_counter() > deadline:
            raise PlanningTimeout
        for r in rules:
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
    return _Grounded(
        list(actions.values()),
        list(axioms.values()),
        index.members,
        derived,
        _stratify(task.axioms),
    )


# -- search ---------------------------------------------------------------------------------------
class _Compiled:
    """Ground actions and axioms over integer fact ids, with the relaxed-planning tables."""

    def __init__(self, g: _Grounded, init: frozenset[Atom], goal: Sequence[Literal]) -> None:
        fluent_atoms = {a for ga in g.actions for a in (*ga.pre, *ga.pre_neg, *ga.add, *ga.delete)}
        fluent_atoms |= {x for h, p, n in g.axioms for x in (h, *p, *n)}
        fluent_atoms |= {x.atom for x in goal}
        fluent_atoms |= {a for a in init if a in fluent_atoms or a[0] in g.derived_preds}
        self.atoms = sorted(fluent_atoms)
        self.ids = {a: i for i, a in enumerate(self.atoms)}
        ids = self.ids
        self.actions = g.actions
        self.pre = [frozenset(ids[a] for a in ga.pre) for ga in g.actions]
        self.pre_neg = [frozenset(ids[a] for a in ga.pre_neg) for ga in g.actions]
        self.add = [frozenset(ids[a] for a in ga.add) for ga in g.actions]
        self.delete = [frozenset(ids[a] for a in ga.delete) for ga in g.actions]
        self.derived_ids = frozenset(ids[a] for a in fluent_atoms if a[0] in g.derived_preds)
        by_stratum: dict[int, list[tuple[int, frozenset[int], frozenset[int]]]] = defaultdict(list)
        for head, pos, negs in g.axioms:
            by_stratum[g.strata[head[0]]].append(
                (ids[head], frozenset(ids[a] for a in pos), frozenset(ids[a] for a in negs))
            )
        self.axiom_strata = [by_stratum[k] for k in sorted(by_stratum)]
        self.init_basic = frozenset(
            ids[a] for a in init if a in ids and a[0] not in g.derived_preds
        )
        self.goal_pos = [ids[x.atom] for x in goal if x.positive]
        self.goal_neg = frozenset(ids[x.atom] for x in goal if not x.positive)
        # successor index: each action under one of its preconditions
        self.by_fact: dict[int, list[int]] = defaultdict(list)
        self.always: list[int] = []
        for i, pre in enumerate(self.pre):
            if pre:
                self.by_fact[min(pre)].append(i)
            else:
                self.always.append(i)
        # relaxed operators: actions then axioms (cost 0), then the rules of negated atoms
        self.r_pre = [list(p) for p in self.pre]
        self.r_add = [list(a) for a in self.add]
        self.r_cost = [ga.cost for ga in g.actions]
        self.n_real = len(g.actions)
        ground_axioms = [ax for axs in self.axiom_strata for ax in axs]
        for head, pos, _ in ground_axioms:
            self.r_pre.append(list(pos))
            self.r_add.append([head])
            self.r_cost.append(0.0)
        self._negations(ground_axioms)
        self.pre_of: list[list[int]] = [[] for _ in range(self.n_relaxed_atoms)]
        for op, pre in enumerate(self.r_pre):
            for f in pre:
                self.pre_of[f].append(op)
        self.no_pre = [op for op, pre in enumerate(self.r_pre) if not pre]
        self.relaxed_goal = [*self.goal_pos, *(self.not_id[f] for f in self.goal_neg)]
        self.n_pre = [len(p) for p in self.r_pre]  # preconditions per relaxed operator

    def _negations(self, ground_axioms) -> None:
        """Relaxed atoms "f is false" for the facts used negatively (negative preconditions,
        negative goals, negated derived predicates in axiom bodies), so that the heuristic sees
        what must be undone: a basic fact's negation holds in a state without it and is added
        by the actions that delete it; a derived fact's negation needs every one of its ground
        rules blocked (a positive condition false, or a negative one true)."""
        rules: dict[int, list[tuple[frozenset[int], frozenset[int]]]] = defaultdict(list)
        for head, pos, negs in ground_axioms:
            rules[head].append((pos, negs))
        self.not_id: dict[int, int] = {}
        self.basic_negated: list[tuple[int, int]] = []  # (fact, its negation) of basic facts
        n_atoms = len(self.atoms)
        deleters: dict[int, list[int]] = defaultdict(list)
        for op in range(self.n_real):
            for f in self.delete[op]:
                deleters[f].append(op)

        def new_atom() -> int:
            nonlocal n_atoms
            n_atoms += 1
            return n_atoms - 1

        def negation(f: int, visiting: frozenset[int]) -> int:
            if f in self.not_id:
                return self.not_id[f]
            nf = new_atom()
            self.not_id[f] = nf
            if f not in self.derived_ids:
                self.basic_negated.append((f, nf))
                for op in deleters.get(f, ()):
                    self.r_add[op].append(nf)
                return nf
            if f in visiting:  # positive recursion: assume it can be made false
                self._relaxed_op([], nf)
                return nf
            blocked = []
            for pos, negs in rules.get(f, ()):
                b = new_atom()
                blocked.append(b)
                for p in pos:
                    self._relaxed_op([negation(p, visiting | {f})], b)
                for x in negs:
                    self._relaxed_op([x], b)
            self._relaxed_op(blocked, nf)
            return nf

        for op in range(self.n_real):
            self.r_pre[op] += [negation(f, frozenset()) for f in self.pre_neg[op]]
        for k, (_, _, negs) in enumerate(ground_axioms):
            self.r_pre[self.n_real + k] += [negation(f, frozenset()) for f in negs]
        for f in self.goal_neg:
            negation(f, frozenset())
        self.n_relaxed_atoms = n_atoms

    def _relaxed_op(self, pre: list[int], add: int) -> None:
        self.r_pre.append(pre)
        self.r_add.append([add])
        self.r_cost.append(0.0)

    def closure(self, basic: frozenset[int]) -> frozenset[int]:
        """basic facts plus everything the axioms derive from them, stratum by stratum."""
        if not self.axiom_strata:
            return basic
        state = set(basic)
        for axs in self.axiom_strata:
            changed = True
            while changed:
                changed = False
                for head, pos, negs in axs:
                    if head not in state and pos <= state and not (negs & state):
                        state.add(head)
                        changed = True
        return frozenset(state)

    def is_goal(self, state: frozenset[int]) -> bool:
        return all(g in state for g in self.goal_pos) and not (self.goal_neg & state)

    def applicable(self, state: frozenset[int]) -> Iterator[int]:
        seen = self.always
        for i in seen:
            if not (self.pre_neg[i] & state):
                yield i
        for f in state:
            for i in self.by_fact.get(f, ()):
                if self.pre[i] <= state and not (self.pre_neg[i] & state):
                    yield i

    def relaxed(self, state: frozenset[int], kind: str) -> tuple[float, list[int]]:
        """(h, helpful actions) of a state; h = inf when the goal is relaxed-unreachable."""
        if kind == "blind":
            return (0.0 if self.is_goal(state) else 1.0), []
        inf = float("inf")
        cost = [inf] * self.n_relaxed_atoms
        supporter = [-1] * self.n_relaxed_atoms
        remaining = self.n_pre.copy()
        acc = [0.0] * len(self.r_pre)
        start = set(state)
        start.update(nf for f, nf in self.basic_negated if f not in state)
        for f in start:
            cost[f] = 0.0
        heap: list[tuple[float, int]] = [(0.0, f) for f in start]
        heapq.heapify(heap)
        use_max = kind == "hmax"
        r_add, r_cost, pre_of = self.r_add, self.r_cost, self.pre_of
        push, pop = heapq.heappush, heapq.heappop

        def fire(op: int, c: float) -> None:
            for a in r_add[op]:
                if c < cost[a]:
                    cost[a] = c
                    supporter[a] = op
                    push(heap, (c, a))

        for op in self.no_pre:
            fire(op, r_cost[op])
        goals = set(self.relaxed_goal)
        pending = goals - start
        while heap and pending:
            c, f = pop(heap)
            if c > cost[f]:
                continue
            pending.discard(f)
            for op in pre_of[f]:
                left = remaining[op] - 1
                remaining[op] = left
                if use_max:
                    if c > acc[op]:
                        acc[op] = c
                else:
                    acc[op] += c
                if left == 0:
                    # inlined fire(op, acc[op] + cost of op)
                    c2 = acc[op] + r_cost[op]
                    for a in r_add[op]:
                        if c2 < cost[a]:
                            cost[a] = c2
                            supporter[a] = op
                            push(heap, (c2, a))
        if any(cost[g] == inf for g in goals):
            return inf, []
        if kind == "hadd":
            return sum(cost[g] for g in goals), []
        if kind == "hmax":
            return max((cost[g] for g in goals), default=0.0), []
        return self._relaxed_plan(start, goals, supporter, state)

    def _relaxed_plan(self, start, goals, supporter, state) -> tuple[float, list[int]]:
        marked: set[int] = set()
        stack = [g for g in goals if g not in start]
        done: set[int] = set()
        while stack:
            f = stack.pop()
            if f in done or f in start:
                continue
            done.add(f)
            op = supporter[f]
            if op in marked:
                continue
            marked.add(op)
            stack.extend(self.r_pre[op])
        h = sum(self.r_cost[op] for op in marked)
        if h == 0 and marked:  # only axioms missing: still not a goal state
            h = 0.5
        helpful = [op for op in marked if op < self.n_real and self.pre[op] <= state]
        return h, helpful


def _extract(
    parents: dict, node: frozenset[int], actions: list[GroundAction]
) -> list[GroundAction]:
    plan = []
    while parents[node] is not None:
        prev, op = parents[node]
        plan.append(actions[op])
        node = prev
    return plan[::-1]


def _check_budget(pops: int, deadline: float, stats: dict[str, int]) -> None:
    """PlanningTimeout past the deadline (checked every 32 pops), ExpansionLimit at the cap."""
    if pops % 32 == 0 and time.perf_counter() > deadline:
        raise PlanningTimeout
    if stats["expanded"] >= stats["max_expanded"]:
        raise ExpansionLimit


def _evaluate(
    c: _Compiled, full: frozenset[int], heuristic: str, stats: dict[str, int]
) -> tuple[float, set[int]] | None:
    """A state about to be expanded: its heuristic value and preferred (helpful) actions, or
    None for a dead end (counted as evaluated, and as expanded unless dead)."""
    h, helpful = c.relaxed(full, heuristic)
    stats["evaluated"] += 1
    if h == float("inf"):
        return None
    stats["expanded"] += 1
    return h, set(helpful)


def _gbfs(
    c: _Compiled, start: frozenset[int], heuristic: str, deadline: float, stats: dict[str, int]
) -> list[GroundAction] | None:
    """Lazy greedy best-first search; successors of preferred (helpful) actions first."""
    counter = itertools.count()
    closed: set[frozenset[int]] = set()
    parents: dict[frozenset[int], Any] = {start: None}
    open_: list = [(0.0, 0, next(counter), start, None, -1)]
    for pops in itertools.count():
        if not open_:
            break
        _check_budget(pops, deadline, stats)
        _, _, _, parent, _, op = heapq.heappop(open_)
        basic = parent if op < 0 else (parent - c.delete[op]) | c.add[op]
        if basic in closed:
            continue
        closed.add(basic)
        if op >= 0:
            parents[basic] = (parent, op)
        full = c.closure(basic)
        if c.is_goal(full):
            return _extract(parents, basic, c.actions)
        evaluated = _evaluate(c, full, heuristic, stats)
        if evaluated is None:
            continue
        h, preferred = evaluated
        for i in c.applicable(full):
            child = (basic - c.delete[i]) | c.add[i]
            if child not in closed:
                heapq.heappush(
                    open_, (h, 0 if i in preferred else 1, next(counter), basic, None, i)
                )
    return None


def _astar(
    c: _Compiled,
    start: frozenset[int],
    heuristic: str,
    weight: float,
    deadline: float,
    stats: dict[str, int],
) -> list[GroundAction] | None:
    counter = itertools.count()
    g_best = {start: 0.0}
    parents: dict[frozenset[int], Any] = {start: None}
    h0, _ = c.relaxed(c.closure(start), heuristic)
    open_: list = [(weight * h0, h0, next(counter), start)]
    closed: set[frozenset[int]] = set()
    for pops in itertools.count():
        if not open_:
            break
        _check_budget(pops, deadline, stats)
        _, _, _, basic = heapq.heappop(open_)
        if basic in closed:
            continue
        closed.add(basic)
        full = c.closure(basic)
        if c.is_goal(full):
            return _extract(parents, basic, c.actions)
        stats["expanded"] += 1
        g = g_best[basic]
        for i in c.applicable(full):
            child = (basic - c.delete[i]) | c.add[i]
            g2 = g + c.actions[i].cost
            if child in closed or g2 >= g_best.get(child, float("inf")):
                continue
            h, _ = c.relaxed(c.closure(child), heuristic)
            stats["evaluated"] += 1
            if h == float("inf"):
                continue
            g_best[child] = g2
            parents[child] = (basic, i)
            heapq.heappush(open_, (g2 + weight * h, h, next(counter), child))
    return None


def _lazy_astar(
    c: _Compiled,
    start: frozenset[int],
    heuristic: str,
    weight: float,
    deadline: float,
    stats: dict[str, int],
) -> list[GroundAction] | None:
    """Weighted A* with deferred evaluation: a state is queued with its parent's heuristic
    (helpful actions' successors first among equals) and evaluated only when it is expanded,
    so one heuristic call per expanded state instead of one per generated state."""
    counter = itertools.count()
    g_best = {start: 0.0}
    parents: dict[frozenset[int], Any] = {}
    open_: list = [(0.0, 0, next(counter), 0.0, start, None, -1)]
    closed: set[frozenset[int]] = set()
    for pops in itertools.count():
        if not open_:
            break
        _check_budget(pops, deadline, stats)
        _, _, _, g, basic, parent, op = heapq.heappop(open_)
        if basic in closed or g > g_best.get(basic, float("inf")):
            continue
        closed.add(basic)
        parents[basic] = None if parent is None else (parent, op)
        full = c.closure(basic)
        if c.is_goal(full):
            return _extract(parents, basic, c.actions)
        evaluated = _evaluate(c, full, heuristic, stats)
        if evaluated is None:
            continue
        h, preferred = evaluated
        for i in c.applicable(full):
            child = (basic - c.delete[i]) | c.add[i]
            g2 = g + c.actions[i].cost
            if child in closed or g2 >= g_best.get(child, float("inf")):
                continue
            g_best[child] = g2
            rank = 0 if i in preferred else 1
            heapq.heappush(open_, (g2 + weight * h, rank, next(counter), g2, child, basic, i))
    return None


def _check_task(task: PlanningTask) -> None:
    if task.objects is None:
        return
    for atom in [*task.init, *(x.atom for x in task.goal)]:
        for term in atom[1:]:
            if is_variable(term):
                raise ValueError(
                    f"variable {term} in the initial state or goal: {format_atom(atom)}"
                )
            if term not in task.objects:
                raise ValueError(f"unknown object '{term}' in {format_atom(atom)}")


def solve(
    task: PlanningTask,
    time_limit: float = 10.0,
    algorithm: str = "gbfs",
    heuristic: str = "ff",
    weight: float = 1.0,
    max_expanded: int | None = None,
) -> SearchResult:
    """Ground the task and search for a plan within `time_limit` seconds (grounding included)
    and, when given, `max_expanded` expanded states (status 'limit' past it)."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"unknown search algorithm '{algorithm}' ({ALGORITHMS})")
    if heuristic not in HEURISTICS:
        raise ValueError(f"unknown heuristic '{heuristic}' ({HEURISTICS})")
    _check_task(task)
    t0 = time.perf_counter()
    deadline = t0 + time_limit
    try:
        grounded = ground(task, deadline)
    except PlanningTimeout:
        return SearchResult(
            None,
            "timeout",
            f"no plan: time limit of {time_limit} s reached while grounding",
            ground_time_s=time.perf_counter() - t0,
        )
    t1 = time.perf_counter()
    missing = [x for x in task.goal if x.positive and x.atom not in grounded.reachable]
    static_goal_false = [
        x
        for x in task.goal
        if not x.positive
        and x.atom in task.init
        and x.atom[0] not in grounded.derived_preds
        and all(x.atom not in ga.delete for ga in grounded.actions)
    ]
    if missing or static_goal_false:
        bad = ", ".join(str(x) for x in missing + static_goal_false)
        return SearchResult(
            None,
            "unsolvable",
            f"no plan: goal unreachable ({bad} can never hold)",
            n_ground_actions=len(grounded.actions),
            ground_time_s=t1 - t0,
        )
    compiled = _Compiled(grounded, task.init, task.goal)
    limit = float("inf") if max_expanded is None else max_expanded
    stats = {"expanded": 0, "evaluated": 0, "max_expanded": limit}
    try:
        if algorithm == "gbfs":
            plan = _gbfs(compiled, compiled.init_basic, heuristic, deadline, stats)
        elif algorithm == "lazy-astar":
            plan = _lazy_astar(compiled, compiled.init_basic, heuristic, weight, deadline, stats)
        else:
            plan = _astar(compiled, compiled.init_basic, heuristic, weight, deadline, stats)
    except ExpansionLimit:
        return SearchResult(
            None,
            "limit",
            f"no plan within {max_expanded} expanded states",
            stats["expanded"],
            stats["evaluated"],
            len(grounded.actions),
            t1 - t0,
            time.perf_counter() - t1,
        )
    except PlanningTimeout:
        return SearchResult(
            None,
            "timeout",
            f"no plan: time limit of {time_limit} s reached",
            stats["expanded"],
            stats["evaluated"],
            len(grounded.actions),
            t1 - t0,
            time.perf_counter() - t1,
        )
    t2 = time.perf_counter()
    if plan is None:
        return SearchResult(
            None,
            "unsolvable",
            "no plan: search space exhausted",
            stats["expanded"],
            stats["evaluated"],
            len(grounded.actions),
            t1 - t0,
            t2 - t1,
        )
    return SearchResult(
        plan,
        "solved",
        f"plan of {len(plan)} actions",
        stats["expanded"],
        stats["evaluated"],
        len(grounded.actions),
        t1 - t0,
        t2 - t1,
    )


def plan(
    init: Iterable[Atom],
    goal: Iterable[Literal | Atom],
    actions: Iterable[ActionSchema],
    *,
    objects: dict[str, str] | None = None,
    types: dict[str, str | None] | None = None,
    axioms: Iterable[Axiom] = (),
    time_limit: float = 10.0,
    algorithm: str = "gbfs",
    heuristic: str = "ff",
    weight: float = 1.0,
) -> SearchResult:
    """Search a plan from a set of initial atoms to a conjunctive goal (atoms are positive
    literals) with the given operators. See `solve`."""
    goal_lits = tuple(g if isinstance(g, Literal) else Literal(tuple(g)) for g in goal)
    task = PlanningTask(
        frozenset(tuple(a) for a in init),
        goal_lits,
        tuple(actions),
        objects,
        dict(types or {}),
        tuple(axioms),
    )
    return solve(task, time_limit, algorithm, heuristic, weight)


def validate_plan(task: PlanningTask, steps: Sequence[GroundAction]) -> tuple[bool, str]:
    """Replay a plan from the initial state (axioms included): (ok, why not)."""
    grounded = ground(task)
    c = _Compiled(grounded, task.init, task.goal)
    state = set(task.init)
    derived = grounded.derived_preds
    for k, step in enumerate(steps):
        basic = frozenset(c.ids[a] for a in state if a in c.ids and a[0] not in derived)
        full = {c.atoms[i] for i in c.closure(basic)} | {a for a in state if a not in c.ids}
        missing = [a for a in step.pre if a not in full]
        present = [a for a in step.pre_neg if a in full]
        if missing or present:
            why = ", ".join(
                [format_atom(a) for a in missing] + [f"(not {format_atom(a)})" for a in present]
            )
            return False, f"step {k} {step}: precondition fails: {why}"
        state = (state - step.delete) | step.add
        state = {a for a in state if a[0] not in derived}
    basic = frozenset(c.ids[a] for a in state if a in c.ids)
    if not c.is_goal(c.closure(basic)):
        return False, "the goal does not hold at the end"
    return True, "ok"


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
