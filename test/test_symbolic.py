"""The symbolic search on small problems: plans, negative preconditions, derived predicates,
unsolvable problems, time limits, grounding, and the pddl-package front end."""

from __future__ import annotations

import time

import pytest
from pddl.parser.domain import DomainParser
from pddl.parser.problem import ProblemParser

from svip.strips.grounding import PlanningTimeout, ground
from svip.strips.relaxation import Compiled
from svip.strips.search import _astar, plan, solve, validate_plan
from svip.strips.task import ActionSchema, Axiom, PlanningTask, from_pddl, lit, neg

ROBOT = (
    ActionSchema(
        "move",
        (("?a", "room"), ("?b", "room")),
        (lit("at-robby", "?a"),),
        (("at-robby", "?b"),),
        (("at-robby", "?a"),),
    ),
    ActionSchema(
        "pick",
        (("?o", "ball"), ("?r", "room"), ("?g", "hand")),
        (lit("at", "?o", "?r"), lit("at-robby", "?r"), lit("free", "?g")),
        (("carry", "?o", "?g"),),
        (("at", "?o", "?r"), ("free", "?g")),
    ),
    ActionSchema(
        "drop",
        (("?o", "ball"), ("?r", "room"), ("?g", "hand")),
        (lit("carry", "?o", "?g"), lit("at-robby", "?r")),
        (("at", "?o", "?r"), ("free", "?g")),
        (("carry", "?o", "?g"),),
    ),
)


def robot_task(n_balls: int, goal_room: str = "rb") -> PlanningTask:
    objects = {"ra": "room", "rb": "room", "rc": "room", "l": "hand", "r": "hand"}
    objects |= {f"b{i}": "ball" for i in range(n_balls)}
    init = {("at-robby", "ra"), ("free", "l"), ("free", "r")}
    init |= {("at", f"b{i}", "ra") for i in range(n_balls)}
    goal = tuple(lit("at", f"b{i}", goal_room) for i in range(n_balls))
    return PlanningTask(frozenset(init), goal, ROBOT, objects)


@pytest.mark.parametrize(
    ("algorithm", "heuristic"),
    [("gbfs", "ff"), ("gbfs", "hadd"), ("astar", "hmax"), ("lazy-astar", "ff")],
)
def test_plans_are_found_and_valid(algorithm, heuristic):
    task = robot_task(4)
    result = solve(task, time_limit=20, algorithm=algorithm, heuristic=heuristic)
    assert result.solved and result.status == "solved"
    assert validate_plan(task, result.plan) == (True, "ok")
    if algorithm == "astar":
        assert len(result.plan) == 11  # optimal: 2 trips of pick, pick, move, drop, drop (+ back)


def test_a_small_problem_is_fast():
    task = robot_task(2)
    solve(task)  # warm up
    t0 = time.perf_counter()
    for _ in range(10):
        result = solve(task)
    per_problem = (time.perf_counter() - t0) / 10
    assert result.solved and len(result.plan) == 5  # pick, pick, move, drop, drop
    assert per_problem < 0.05, per_problem


def test_grounding_only_reachable_actions():
    # rc is connected to nothing: no move into it and no pick or drop there is ever grounded
    move = ActionSchema(
        "move",
        (("?a", "room"), ("?b", "room")),
        (lit("at-robby", "?a"), lit("adjacent", "?a", "?b")),
        (("at-robby", "?b"),),
        (("at-robby", "?a"),),
    )
    task = robot_task(3)
    linked = PlanningTask(
        task.init | {("adjacent", "ra", "rb"), ("adjacent", "rb", "ra")},
        task.goal,
        (move, *ROBOT[1:]),
        task.objects,
    )
    result = solve(linked)
    assert result.solved
    # 2 moves; pick and drop: 3 balls x 2 rooms x 2 hands each
    assert result.n_ground_actions == 2 + 2 * 12
    assert all("rc" not in a.args for a in result.plan)


def test_negative_preconditions_are_respected():
    acts = (
        ActionSchema("light", (("?x", "lamp"),), (neg("broken", "?x"),), (("lit", "?x"),)),
        ActionSchema(
            "fix",
            (("?x", "lamp"),),
            (
                lit("broken", "?x"),
                lit("has-tools"),
            ),
            (),
            (("broken", "?x"),),
        ),
        ActionSchema("fetch-tools", (), (), (("has-tools",),)),
    )
    result = plan({("broken", "a")}, [("lit", "a")], acts, objects={"a": "lamp"})
    assert [a.name for a in result.plan] == ["fetch-tools", "fix", "light"]


def test_derived_predicates_with_negation():
    # (blocked ?d) <- (box-at ?b ?d) ; (free-path ?d) <- (door ?d) (not (blocked ?d))
    axioms = (
        Axiom(("blocked", "?d"), (("?d", "door"), ("?b", "box")), (lit("box-at", "?b", "?d"),)),
        Axiom(("free-path", "?d"), (("?d", "door"),), (lit("door", "?d"), neg("blocked", "?d"))),
    )
    acts = (
        ActionSchema(
            "push",
            (("?b", "box"), ("?d", "door"), ("?e", "spot")),
            (lit("box-at", "?b", "?d"),),
            (("box-at", "?b", "?e"),),
            (("box-at", "?b", "?d"),),
        ),
        ActionSchema("go", (("?d", "door"),), (lit("free-path", "?d"),), (("through", "?d"),)),
    )
    objects = {"d1": "door", "b1": "box", "b2": "box", "s": "spot"}
    init = {("door", "d1"), ("box-at", "b1", "d1"), ("box-at", "b2", "d1")}
    result = plan(
        init, [("through", "d1")], acts, objects=objects, axioms=axioms, types={"spot": "door"}
    )
    assert result.solved
    names = [str(a) for a in result.plan]
    assert names[-1] == "(go d1)" and len(names) == 3  # both boxes pushed away first
    task = PlanningTask(
        frozenset(init), (lit("through", "d1"),), acts, objects, {"spot": "door"}, axioms
    )
    assert validate_plan(task, result.plan)[0]
    assert not validate_plan(task, result.plan[1:])[0]


def test_unstratified_axioms_are_an_error():
    axioms = (
        Axiom(("p", "?x"), (("?x", "thing"),), (lit("t", "?x"), neg("q", "?x"))),
        Axiom(("q", "?x"), (("?x", "thing"),), (lit("t", "?x"), neg("p", "?x"))),
    )
    with pytest.raises(ValueError, match="stratified"):
        plan({("t", "a")}, [("p", "a")], (), objects={"a": "thing"}, axioms=axioms)


def test_unreachable_goal_is_no_plan_at_once():
    task = robot_task(2)
    no_way = PlanningTask(
        task.init,
        (lit("at", "b0", "rb"), lit("carry", "b1", "x")),
        task.actions,
        {**task.objects, "x": "hand"},
    )
    result = solve(no_way, time_limit=5)
    assert not result.solved and result.status == "unsolvable"
    assert result.reason.startswith("no plan") and "(carry b1 x)" in result.reason


def test_exhausted_search_space_is_no_plan():
    # relaxed-reachable, but the one hand cannot hold two balls at once
    task = robot_task(2)
    one_hand = PlanningTask(
        frozenset(a for a in task.init if a != ("free", "r")) | {("broken", "r")},
        (lit("carry", "b0", "l"), lit("carry", "b1", "l")),
        task.actions,
        task.objects,
    )
    t0 = time.perf_counter()
    result = solve(one_hand, time_limit=5)
    assert result.status == "unsolvable" and result.reason == "no plan: search space exhausted"
    assert time.perf_counter() - t0 < 5


def test_time_limit():
    result = solve(robot_task(12), time_limit=0.01, algorithm="astar", heuristic="blind")
    assert result.status == "timeout" and result.plan is None
    assert result.reason.startswith("no plan: time limit")
    assert result.time_s < 0.5


def test_bad_input():
    with pytest.raises(ValueError, match="unknown object 'zz'"):
        plan({("at-robby", "zz")}, [("at-robby", "ra")], ROBOT, objects={"ra": "room"})
    with pytest.raises(ValueError, match="unknown heuristic"):
        solve(robot_task(1), heuristic="lama")
    with pytest.raises(ValueError, match="not a parameter"):
        ActionSchema("bad", (("?a", "room"),), (lit("at", "?b"),))


DOMAIN = """
(define (domain lamps)
  (:requirements :strips :typing :negative-preconditions :derived-predicates
                 :existential-preconditions)
  (:types lamp room)
  (:constants hall - room)
  (:predicates (in ?l - lamp ?r - room) (lit ?l - lamp) (broken ?l - lamp) (bright ?r - room))
  (:derived (bright ?r - room) (exists (?l - lamp) (and (in ?l ?r) (lit ?l))))
  (:action switch-on :parameters (?l - lamp)
    :precondition (and (not (broken ?l)) (not (lit ?l)))
    :effect (lit ?l))
  (:action repair :parameters (?l - lamp)
    :precondition (broken ?l)
    :effect (not (broken ?l))))
"""
PROBLEM = """
(define (problem dark-hall) (:domain lamps)
  (:objects a b - lamp)
  (:init (in a hall) (broken a) (in b hall) (broken b))
  (:goal (bright hall)))
"""


def test_from_pddl():
    task = from_pddl(DomainParser()(DOMAIN), ProblemParser()(PROBLEM))
    assert task.objects == {"hall": "room", "a": "lamp", "b": "lamp"}
    result = solve(task)
    assert [a.name for a in result.plan] == ["repair", "switch-on"]
    assert result.plan[0].args == result.plan[1].args


def test_the_heuristic_sees_what_a_negation_needs_undone():
    # 'pass' needs Safe, derived from the obstacle not standing in the door; many rooms to
    # wander in. A relaxation that dropped the negation would see the goal one step away from
    # every state and search the rooms; with it, the plan is found nearly without search.
    rooms = [f"r{i}" for i in range(30)]
    walk = ActionSchema(
        "walk",
        (("?a", "room"), ("?b", "room")),
        (lit("at", "?a"),),
        (("at", "?b"),),
        (("at", "?a"),),
    )
    clear = ActionSchema(
        "clear", (("?a", "room"),), (lit("at", "?a"), lit("blocked")), (), (("blocked",),)
    )
    go = ActionSchema("pass", (), (lit("safe"),), (("done",),), ())
    safe = Axiom(("safe",), (), (neg("blocked"),))
    task = PlanningTask(
        frozenset({("at", "r0"), ("blocked",)}),
        (lit("done"),),
        (walk, clear, go),
        {r: "room" for r in rooms},
        axioms=(safe,),
    )
    for algorithm in ("gbfs", "astar", "lazy-astar"):
        result = solve(task, algorithm=algorithm, weight=2.0)
        assert [a.name for a in result.plan] == ["clear", "pass"]
        assert result.expanded <= 3, (algorithm, result.expanded)
    # the search can also be bounded by expanded states
    far = PlanningTask(task.init, (lit("at", "r29"),), (walk,), task.objects)
    limited = solve(far, heuristic="blind", algorithm="astar", max_expanded=1)
    assert limited.status == "limit" and limited.plan is None
    assert limited.reason.startswith("no plan within 1 expanded")


def test_a_star_stops_at_the_first_evaluation_past_its_deadline():
    """The deadline passes during the first child's heuristic evaluation: no other child of
    that state may be evaluated after it (each pop of A* evaluates all its children)."""
    task = robot_task(4)
    deadline = time.perf_counter() + 0.02
    late = []

    class OutlastsTheDeadline(Compiled):
        def relaxed(self, full, heuristic):
            late.append(time.perf_counter() > deadline)
            if len(late) == 2:  # the root's, then its first child's: this one outlasts it
                while time.perf_counter() <= deadline:
                    pass
            return super().relaxed(full, heuristic)

    c = OutlastsTheDeadline(ground(task), task.init, task.goal)
    assert len(list(c.applicable(c.closure(c.init_basic)))) > 2
    stats = {"expanded": 0, "evaluated": 0, "max_expanded": float("inf")}
    with pytest.raises(PlanningTimeout):
        _astar(c, c.init_basic, "ff", 1.0, deadline, stats)
    assert late == [False, False]
