"""A one-object skill's observable effect (svip.skills.grasp_effect): who holds the object, on
scene graphs the builder makes from perceived frames, and its effect file round trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from svip.scene_graph.graph import AT_GRASP, Edge, GraphNode, SceneGraph
from svip.skills.effects import EffectWatch, read_effects, save_effects
from svip.skills.grasp_effect import (
    GraspChangeEffect,
    GraspChangeSample,
    grasp_change_from_samples,
)

HANDOFF = GraspChangeEffect("handoff", "cube", added=("left",), removed=("right",))


def graph(*holders: str) -> SceneGraph:
    """A scene graph with the cube held by `holders`."""
    nodes = [GraphNode("left", "gripper"), GraphNode("right", "gripper")]
    nodes.append(GraphNode("cube", "object", np.array([0.0, 0.5, 0.25])))
    edges = [
        Edge(h, "cube", AT_GRASP, pose=np.r_[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]) for h in holders
    ]
    return SceneGraph(tuple(nodes), tuple(edges))


def test_the_handoff_is_done_once_the_left_holds_the_cube_and_the_right_let_go() -> None:
    assert HANDOFF.check(graph("left")) == (True, "cube held by left")
    assert HANDOFF.check(graph("right")) == (False, "no AtGrasp(left, cube)")
    assert HANDOFF.check(graph("left", "right")) == (False, "AtGrasp(right, cube) still there")
    assert not HANDOFF.holds(graph())
    watch = EffectWatch(HANDOFF, frames=2)  # debounced like a relative-pose effect
    assert not watch.update(graph("left", "right"))
    assert not watch.update(graph("left"))
    assert watch.update(graph("left"))


def test_a_file_round_trip_keeps_the_change_beside_relative_pose_effects(tmp_path: Path) -> None:
    path = save_effects(tmp_path / "effect.json", [HANDOFF])
    (effect,) = read_effects(path).values()
    assert effect == HANDOFF and effect.objects == ("cube",)
    (tmp_path / "bad.json").write_text(
        '{"format": "svip-skill-effect/1", "effects": [{"kind": "grasp_change", '
        '"skill": "handoff", "object": "cube"}]}'
    )
    with pytest.raises(ValueError, match="missing key 'grasp'"):
        read_effects(tmp_path / "bad.json")


def test_bad_changes_are_refused() -> None:
    with pytest.raises(ValueError, match="no grasp changes"):
        GraspChangeEffect("handoff", "cube", added=())
    with pytest.raises(ValueError, match="both takes and lets go"):
        GraspChangeEffect("handoff", "cube", added=("left",), removed=("left",))


def test_the_demonstrations_must_agree() -> None:
    one = GraspChangeSample("d0", "handoff", "cube", frozenset({"right"}), frozenset({"left"}))
    same = GraspChangeSample("d1", "handoff", "cube", frozenset({"right"}), frozenset({"left"}))
    both = GraspChangeSample(
        "d2", "handoff", "cube", frozenset({"right"}), frozenset({"left", "right"})
    )
    effect = grasp_change_from_samples([one, same])
    assert effect == GraspChangeEffect("handoff", "cube", ("left",), ("right",), 2)
    with pytest.raises(ValueError, match="disagree on the grasp change"):
        grasp_change_from_samples([one, both])
