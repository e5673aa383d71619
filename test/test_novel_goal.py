"""A goal no demonstration contains: clear the pole onto a pad, then insert. Planned from the
perceived unsafe scene; the goal check reads the atoms off the perceived scene graph."""

from __future__ import annotations

import pytest
from test_streams import models  # noqa: F401  (the session's recorded and segmented demos)

from svip.cell.bridge import CellBridge
from svip.execution.cell import InProcessCell
from svip.planning.tamp import SViPPlanner
from svip.scene_graph.settings import Region
from svip.skills.registry import find_skills

GOAL = "(and (On pole pad) (DoneBiOp insert))"


@pytest.fixture(scope="module")
def planner(models) -> SViPPlanner:  # noqa: F811
    planner = SViPPlanner.for_skills(find_skills().select(["insert"]), models)
    planner.regions = (Region("pad", 0.0, 0.31, 0.0, 0.05, 0.04),)
    return planner


def test_pole_onto_the_pad_then_insert(planner) -> None:
    bridge = CellBridge("unsafe", 0, on_limit="clip")
    try:
        scene, _ = InProcessCell(bridge).observe()
    finally:
        bridge.close()
    planner.check_goal(GOAL, scene)
    assert not planner.goal_holds(GOAL, scene, lambda _skill: True)  # the pole is not on it
    result = planner.plan(scene, GOAL, time_limit=60)
    assert result.solved, result.reason
    steps = result.plan.steps
    places = [s for s in steps if s.action == "place" and s.arguments["?o"] == "pole"]
    assert [s.arguments["?r"] for s in places] == ["pad"]
    assert steps[-1].action == "insert"
    assert steps.index(places[0]) < len(steps) - 1
    with pytest.raises(ValueError, match="nowhere"):
        planner.check_goal("(On pole nowhere)", scene)


def test_pole_onto_the_pad_then_insert_is_executed(planner) -> None:
    """Carried upright, set down and let go without being swept over: the pole stands on the
    pad (simulator ground truth) and then the insertion succeeds."""
    import mujoco
    import numpy as np

    from svip.execution.executive import Executive
    from svip.learning.skill_models import LearnedSkillModels

    policy = LearnedSkillModels.load(find_skills().get("insert").models_dir).policy("insert")
    from svip.evaluation.referee import Referee

    bridge = CellBridge("unsafe", 4, on_limit="clip")
    referee = Referee(bridge.cell, regions=planner.all_regions())
    try:
        cell = InProcessCell(bridge)
        events: list[str] = []
        executive = Executive(planner, cell, {"insert": policy}, on_event=events.append)
        result = executive.run(goal=GOAL, seed=4)
        scene, _ = cell.observe()
        assert result.success, (result.message, events)
        assert planner.goal_holds(GOAL, scene, lambda skill: skill in executive.done)
        verdict = referee.verdict(GOAL)  # the simulator agrees
        assert verdict.success and not verdict.obstacle_contacts, verdict.reason
        pole = bridge.cell.object_state("pole")
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, pole.quaternion)
        assert np.degrees(np.arccos(R[8])) < 5.0  # standing
        assert abs(pole.position[0] - 0.0) < 0.05 and abs(pole.position[1] - 0.31) < 0.04
    finally:
        referee.close()
        bridge.close()


def test_a_goal_about_an_object_not_seen_fails_cleanly(planner) -> None:
    """No pole in this scene (as after one was knocked off the table): the goal does not hold,
    and the executive reports why it cannot plan instead of raising."""
    from svip.execution.executive import Executive

    bridge = CellBridge("id", 0, on_limit="clip")
    try:
        cell = InProcessCell(bridge)
        scene, _ = cell.observe()
        assert "pole" not in scene.objects
        assert not planner.goal_holds(GOAL, scene, lambda _skill: True)
        result = Executive(planner, cell, {}).run(goal=GOAL, seed=0)
    finally:
        bridge.close()
    assert not result.success and "unknown object 'pole'" in result.message
