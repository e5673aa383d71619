"""A grounded task compiled over integer fact ids: successor generation, the axioms' closure
of a state stratum by stratum, the goal test, and the relaxed-planning heuristics (h_FF on h_add
supporters with helpful actions, h_add, h_max, blind). Negative preconditions and negative
goals are relaxed into atoms "f is false", never dropped.
"""

from __future__ import annotations

import heapq
from collections import defaultdict
from collections.abc import Iterator, Sequence

from svip.strips.grounding import Grounded
from svip.strips.task import Atom, Literal

HEURISTICS = ("ff", "hadd", "hmax", "blind")


class Compiled:
    """Ground actions and axioms over integer fact ids, with the relaxed-planning tables."""

    def __init__(self, g: Grounded, init: frozenset[Atom], goal: Sequence[Literal]) -> None:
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
