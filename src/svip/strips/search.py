"""Search for a plan of a STRIPS task: lazy greedy best-first with preferred operators
(helpful actions of the relaxed plan), A* / weighted A*, and A* with deferred evaluation, over
the compiled task; `solve` (ground, check and search within a time limit and an expansion cap),
`plan` (the same from atoms and schemas), SearchResult, and `validate_plan` (replay a plan).

A plan is a list of GroundAction; no plan gives `plan = None` and a reason starting with "no
plan" (unreachable goal atoms, an exhausted search space, or the time limit).
"""

from __future__ import annotations

import heapq
import itertools
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from svip.strips.grounding import PlanningTimeout, ground
from svip.strips.relaxation import HEURISTICS, Compiled
from svip.strips.task import (
    ActionSchema,
    Atom,
    Axiom,
    GroundAction,
    Literal,
    PlanningTask,
    format_atom,
    is_variable,
)

ALGORITHMS = ("gbfs", "astar", "lazy-astar")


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


class ExpansionLimit(Exception):
    pass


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
    """PlanningTimeout past the deadline, ExpansionLimit at the cap. The clock is read before
    every expansion (and by A* before every heuristic evaluation, _past): one pop of a task
    compiled with a planner's optimistic streams evaluates hundreds of children, so a look
    every few pops lets a search run far past its limit."""
    if time.perf_counter() > deadline:
        raise PlanningTimeout
    if stats["expanded"] >= stats["max_expanded"]:
        raise ExpansionLimit


def _past(deadline: float) -> None:
    if time.perf_counter() > deadline:
        raise PlanningTimeout


def _evaluate(
    c: Compiled, full: frozenset[int], heuristic: str, stats: dict[str, int]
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
    c: Compiled, start: frozenset[int], heuristic: str, deadline: float, stats: dict[str, int]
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
    c: Compiled,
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
            _past(deadline)
            h, _ = c.relaxed(c.closure(child), heuristic)
            stats["evaluated"] += 1
            if h == float("inf"):
                continue
            g_best[child] = g2
            parents[child] = (basic, i)
            heapq.heappush(open_, (g2 + weight * h, h, next(counter), child))
    return None


def _lazy_astar(
    c: Compiled,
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
    compiled = Compiled(grounded, task.init, task.goal)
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
    c = Compiled(grounded, task.init, task.goal)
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
