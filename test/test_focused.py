"""The focused TAMP loop on small problems with real streams (Python generators and tests)."""

from __future__ import annotations

import time

import pytest

from svip.planning.deadline import Deadline
from svip.planning.focused import FocusedPlanner, FocusedSettings, Problem
from svip.skills.operators import DomainModel, StreamDecl
from svip.strips.task import ActionSchema, Literal

L = Literal


# a pose of block b in region r (shared with test_focused_detours)
SAMPLE_POSE = StreamDecl(
    "sample-pose",
    ("?b", "?r"),
    (("Block", "?b"), ("Region", "?r")),
    ("?p",),
    (("Pose", "?b", "?p"), ("Contained", "?b", "?p", "?r")),
)


def toy_domain() -> DomainModel:
    move = ActionSchema(
        "move",
        (("?b", "block"), ("?p1", "pose"), ("?p2", "pose"), ("?r", "region")),
        (
            L(("AtPose", "?b", "?p1")),
            L(("Contained", "?b", "?p2", "?r")),
            L(("Clear", "?b", "?p2")),
        ),
        (("AtPose", "?b", "?p2"), ("In", "?b", "?r")),
        (("AtPose", "?b", "?p1"),),
    )
    streams = (
        SAMPLE_POSE,
        StreamDecl(
            "test-clear", ("?b", "?p"), (("Pose", "?b", "?p"),), (), (("Clear", "?b", "?p"),)
        ),
    )
    predicates = {
        "AtPose": (("?b", "block"), ("?p", "pose")),
        "Pose": (("?b", "block"), ("?p", "pose")),
        "Contained": (("?b", "block"), ("?p", "pose"), ("?r", "region")),
        "Clear": (("?b", "block"), ("?p", "pose")),
        "In": (("?b", "block"), ("?r", "region")),
        "Block": (("?b", "block"),),
        "Region": (("?r", "region"),),
    }
    types = {"block": None, "pose": None, "region": None}
    return DomainModel("toy", types, {}, predicates, (move,), (), streams)


def problem(goal_region: str) -> Problem:
    return Problem(
        init={("Block", "b1"), ("AtPose", "b1", "p0"), ("Pose", "b1", "p0"), ("Region", "goal")},
        objects={"b1": "block", "p0": "pose", "goal": "region", "nowhere": "region"},
        values={"p0": -1.0, "goal": (0.0, 1.0)},
        goal=(L(("In", "b1", goal_region)),),
    )


def test_failed_test_is_fed_back_and_the_next_sample_binds_the_plan() -> None:
    calls = {"sample": 0, "clear": []}

    def sample_pose(_b, region):
        lo, hi = region
        for x in (0.1, 0.2, 0.6, 0.9):
            calls["sample"] += 1
            yield (lo + (hi - lo) * x,)

    def clear(_b, x):
        calls["clear"].append(x)
        return x > 0.5

    planner = FocusedPlanner(toy_domain(), {"sample-pose": sample_pose, "test-clear": clear})
    result = planner.solve(problem("goal"), time_limit=10.0)
    assert result.solved, result.reason
    (step,) = result.plan
    assert step.name == "move"
    final_pose = result.values[step.args[2]]
    assert final_pose > 0.5  # the bound value passed the test
    assert calls["clear"][:2] == [0.1, 0.2]  # the first two samples failed the test
    assert result.stream_failures["test-clear"] == 2


def test_unsolvable_problem_ends_with_no_plan_within_its_time_limit() -> None:
    planner = FocusedPlanner(
        toy_domain(), {"sample-pose": lambda b, r: iter([(0.5,)]), "test-clear": lambda b, p: True}
    )
    t0 = time.perf_counter()
    result = planner.solve(problem("nowhere"), time_limit=5.0)  # 'nowhere' is no Region
    assert not result.solved and result.reason.startswith("no plan")
    assert time.perf_counter() - t0 < 5.5


def test_exhausted_generator_gives_no_plan() -> None:
    planner = FocusedPlanner(
        toy_domain(),
        {"sample-pose": lambda b, r: iter([(0.1,), (0.2,)]), "test-clear": lambda b, p: p > 0.5},
    )
    result = planner.solve(problem("goal"), time_limit=5.0)
    assert not result.solved and result.reason.startswith("no plan")
    # the message names the stream that kept failing, not only the goal it left unreachable
    assert "failed most: (sample-pose b1 goal) 1 of 3, (test-clear b1 " in result.reason
    clean = FocusedPlanner(
        toy_domain(), {"sample-pose": lambda b, r: iter([(0.5,)]), "test-clear": lambda b, p: True}
    )
    assert "failed most" not in clean.solve(problem("nowhere"), time_limit=5.0).reason


def test_eager_tests_answer_every_combination_of_real_values() -> None:
    tested = []

    def clear(_b, x):
        tested.append(x)
        return x > 0.5

    streams = {"sample-pose": lambda b, r: iter([(0.1,), (0.9,)]), "test-clear": clear}
    planner = FocusedPlanner(toy_domain(), streams, FocusedSettings(eager_tests=("test-clear",)))
    result = planner.solve(problem("goal"), time_limit=10.0)
    assert result.solved, result.reason
    # the initial pose, which no skeleton needs, was tested as soon as the loop began
    assert tested[0] == -1.0 and sorted(tested) == [-1.0, 0.1, 0.9]
    assert len(tested) == len(set(tested))  # each answered once
    with pytest.raises(ValueError, match="sample-pose"):
        FocusedPlanner(toy_domain(), streams, FocusedSettings(eager_tests=("sample-pose",)))


def test_a_batched_generator_gives_known_values_for_the_next_skeletons() -> None:
    sampled, tested = [], []

    def sample_pose(_b, _region):
        for x in (0.1, 0.2, 0.9, 0.95):
            sampled.append(x)
            yield (x,)

    def clear(_b, x):
        tested.append(x)
        return x > 0.5

    planner = FocusedPlanner(
        toy_domain(),
        {"sample-pose": sample_pose, "test-clear": clear},
        FocusedSettings(eager_tests=("test-clear",), batch={"sample-pose": 3}),
    )
    result = planner.solve(problem("goal"), time_limit=10.0)
    assert result.solved, result.reason
    assert result.values[result.plan[0].args[2]] == 0.9
    assert sampled == [0.1, 0.2, 0.9]  # one binding took three samples; none more was needed
    assert sorted(tested) == [-1.0, 0.1, 0.2, 0.9]


def test_a_spent_deadline_evaluates_no_stream() -> None:
    calls = []

    def sample_pose(_b, _region):
        calls.append("sample-pose")
        yield (0.9,)

    def clear(_b, _x):
        calls.append("test-clear")
        return True

    now = [100.0]
    planner = FocusedPlanner(
        toy_domain(),
        {"sample-pose": sample_pose, "test-clear": clear},
        FocusedSettings(eager_tests=("test-clear",)),
    )
    result = planner.solve(problem("goal"), deadline=Deadline(100.0, lambda: now[0]))
    assert not result.solved and "time limit" in result.reason
    assert calls == [] and result.iterations == 0


def test_the_deadline_passing_in_a_stream_call_stops_the_search_there() -> None:
    """The clock moves only in the generator: the deadline passes during its first sample,
    and neither the rest of its batch nor a test nor another search may follow."""
    calls = []
    now = [0.0]

    def sample_pose(_b, _region):
        for x in (0.9, 0.95, 0.97):
            calls.append(("sample-pose", x))
            now[0] += 6.0  # a learned sampler's batch on a loaded machine
            yield (x,)

    def clear(_b, x):
        calls.append(("test-clear", x))
        return True

    planner = FocusedPlanner(
        toy_domain(),
        {"sample-pose": sample_pose, "test-clear": clear},
        FocusedSettings(batch={"sample-pose": 3}),
    )
    result = planner.solve(problem("goal"), deadline=Deadline(5.0, lambda: now[0]))
    assert not result.solved and "time limit" in result.reason
    assert calls == [("sample-pose", 0.9)]


def test_a_failure_generalizes_only_over_values_of_the_named_origin() -> None:
    tested = []

    def clear(_b, x):
        tested.append(x)
        return x > 0.5

    streams = {"sample-pose": lambda b, r: iter([(0.1,), (0.9,)]), "test-clear": clear}
    planner = FocusedPlanner(
        toy_domain(),
        streams,
        FocusedSettings(
            generalize={"test-clear": ("?b", "?p:sample-pose")},
            generalize_after_of={"test-clear": 1},
        ),
    )
    result = planner.solve(problem("goal"), time_limit=5.0)
    # one sampled pose failed: every sampled pose of b1 is assumed to fail, 0.9 is never tried
    assert not result.solved and tested == [0.1]


def test_two_solves_with_one_planner_share_no_state() -> None:
    """Each solve keeps its state in a FocusedRun of its own: a second solve with the same
    planner answers as a fresh planner does (failures, generalized ones included, and disabled
    generators do not carry over), and the planner itself is left as it was."""

    def sample_pose(_b, region):
        lo, hi = region
        for x in (0.1, 0.2, 0.6, 0.9):
            yield (lo + (hi - lo) * x,)

    def streams():
        return {"sample-pose": sample_pose, "test-clear": lambda _b, x: x > 0.5}

    settings = FocusedSettings(
        eager_tests=("test-clear",), generalize={"test-clear": ("?b",)}, generalize_after=4
    )

    def outcome(result):
        return (
            result.plan,
            result.values,
            result.iterations,
            result.stream_calls,
            result.stream_failures,
        )

    planner = FocusedPlanner(toy_domain(), streams(), settings)
    before = {k: (id(v), repr(v)) for k, v in vars(planner).items()}
    first = planner.solve(problem("goal"), time_limit=10.0)
    second = planner.solve(problem("goal"), time_limit=10.0)
    fresh = FocusedPlanner(toy_domain(), streams(), settings).solve(problem("goal"), 10.0)
    assert first.solved and first.stream_failures["test-clear"] == 3  # -1.0, 0.1, 0.2
    assert outcome(second) == outcome(first) == outcome(fresh)
    assert {k: (id(v), repr(v)) for k, v in vars(planner).items()} == before


def test_a_failure_generalizes_over_the_samples_of_the_same_stream_inputs() -> None:
    """'?p@S': every value stream S gave for the same inputs (a placement's object and region)
    stands for the others; values it gave for other inputs are not touched, and with
    unless_passed one binding of the key that passed keeps it open."""
    from svip.planning.focused import FocusedRun

    tested = []
    order = [0.1, 0.2, 0.3, 0.9]

    def sample_pose(_b, region):
        lo, hi = region
        for x in order:
            yield (lo + (hi - lo) * x,)

    def clear(_b, x):
        tested.append(x)
        return 0.5 < x <= 1.0  # 'nowhere' made a region at (10, 11) never is

    def planner(unless_passed: frozenset[str] = frozenset()) -> FocusedPlanner:
        settings = FocusedSettings(
            generalize={"test-clear": ("?p@sample-pose",)},
            generalize_after_of={"test-clear": 2},
            generalize_unless_passed=unless_passed,
        )
        return FocusedPlanner(
            toy_domain(), {"sample-pose": sample_pose, "test-clear": clear}, settings
        )

    far = problem("nowhere")
    far.values["nowhere"] = (10.0, 11.0)
    far.init.add(("Region", "nowhere"))
    result = planner().solve(far, time_limit=5.0)
    assert not result.solved and tested == pytest.approx([10.1, 10.2])  # two failed: no more
    tested.clear()
    order[1] = 0.8  # in 'goal' one failure, then a pass: under the two its key needs
    assert planner().solve(problem("goal"), time_limit=5.0).solved
    assert tested == pytest.approx([0.1, 0.8])

    p = planner(frozenset({"test-clear"}))
    run = FocusedRun(deadline=Deadline(0.0), facts=set(), objects={}, values={})
    run.origin.update(pa="sample-pose", pb="sample-pose", pc="sample-pose")
    run.source.update(pa=("b1", "far"), pb=("b1", "far"), pc=("b1", "goal"))
    decl = p.decls["test-clear"]
    key = p._generalization_key(run, decl, {"?b": "b1", "?p": "pa"})
    assert key == p._generalization_key(run, decl, {"?b": "b1", "?p": "pb"})
    assert key != p._generalization_key(run, decl, {"?b": "b1", "?p": "pc"})
    run.failed_on[key] = 2
    assert p._generalized_failure(run, decl, {"?b": "b1", "?p": "pb"})
    run.passed_on.add(key)
    assert not p._generalized_failure(run, decl, {"?b": "b1", "?p": "pb"})
