"""The focused loop after a generator gave nothing: the generators it called are disabled for
the next search, which may find a longer plan around the failed value; planner.yaml's
search.max_detours passes such a plan over and lets the generators sample again."""

from __future__ import annotations

import pytest
from test_focused import SAMPLE_POSE

from svip.planning.focused import FocusedPlanner, FocusedSettings, Problem
from svip.skills.operators import DomainModel, StreamDecl
from svip.strips.task import ActionSchema, Literal

L = Literal
B, P, G, Q, R = ("?b", "block"), ("?p", "pose"), ("?g", "grasp"), ("?q", "conf"), ("?r", "region")


def domain() -> DomainModel:
    """move: a block from its pose into a region, with a grasp that has IK where it lies;
    slide: the block to another pose on the table (a detour when the move could go at once)."""
    move = ActionSchema(
        "move",
        (B, ("?p1", "pose"), ("?p2", "pose"), R, G, Q),
        (
            L(("AtPose", "?b", "?p1")),
            L(("Kin", "?b", "?p1", "?g", "?q")),
            L(("Contained", "?b", "?p2", "?r")),
        ),
        (("AtPose", "?b", "?p2"), ("In", "?b", "?r")),
        (("AtPose", "?b", "?p1"),),
    )
    slide = ActionSchema(
        "slide",
        (B, ("?p1", "pose"), ("?p2", "pose")),
        (L(("AtPose", "?b", "?p1")), L(("Slide", "?b", "?p1", "?p2"))),
        (("AtPose", "?b", "?p2"),),
        (("AtPose", "?b", "?p1"),),
    )
    streams = (
        StreamDecl("sample-grasp", ("?b",), (("Block", "?b"),), ("?g",), (("Grasp", "?b", "?g"),)),
        StreamDecl(
            "ik",
            ("?b", "?p", "?g"),
            (("Pose", "?b", "?p"), ("Grasp", "?b", "?g")),
            ("?q",),
            (("Kin", "?b", "?p", "?g", "?q"),),
        ),
        StreamDecl(
            "sample-slide",
            ("?b", "?p1"),
            (("Pose", "?b", "?p1"),),
            ("?p2",),
            (("Pose", "?b", "?p2"), ("Slide", "?b", "?p1", "?p2")),
        ),
        SAMPLE_POSE,
    )
    predicates = {
        "AtPose": (B, P),
        "Pose": (B, P),
        "Grasp": (B, G),
        "Kin": (B, P, G, Q),
        "Slide": (B, ("?p1", "pose"), ("?p2", "pose")),
        "Contained": (B, P, R),
        "In": (B, R),
        "Block": (B,),
        "Region": (R,),
    }
    types = {"block": None, "pose": None, "grasp": None, "conf": None, "region": None}
    return DomainModel("detours", types, {}, predicates, (move, slide), (), streams)


def streams() -> dict:
    """The first grasp has no IK where the block lies (anywhere else it has); the second has."""

    def sample_grasp(_b):
        yield from (("g-first",), ("g-second",))

    def ik(_b, pose, grasp):
        return [] if (pose == 0.0 and grasp == "g-first") else [(f"q({pose},{grasp})",)]

    def sample_slide(_b, pose):
        yield (pose + 0.5,)

    def sample_pose(_b, _r):
        yield (10.0,)

    return {"sample-grasp": sample_grasp, "ik": ik, "sample-slide": sample_slide,
            "sample-pose": sample_pose}  # fmt: skip


def problem() -> Problem:
    return Problem(
        init={("Block", "b"), ("AtPose", "b", "p0"), ("Pose", "b", "p0"), ("Region", "goal")},
        objects={"b": "block", "p0": "pose", "goal": "region"},
        values={"p0": 0.0},
        goal=(L(("In", "b", "goal")),),
    )


@pytest.mark.parametrize("max_detours", [0, 2])
def test_a_failed_ik_is_resampled_rather_than_gone_around(max_detours) -> None:
    planner = FocusedPlanner(domain(), streams(), FocusedSettings(max_detours=max_detours))
    result = planner.solve(problem(), time_limit=20.0)
    assert result.solved, result.reason
    names = [a.name for a in result.plan]
    grasps = [result.values.get(a.args[4]) for a in result.plan if a.name == "move"]
    if max_detours:  # a new grasp, moved at once
        assert names == ["move"] and grasps == ["g-second"]
    else:  # the first grasp, after sliding the block to where it has IK
        assert names == ["slide", "move"] and grasps == ["g-first"]
