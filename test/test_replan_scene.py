"""Planning from a scene mid-task (what a replan sees): objects already in the grippers. The
arms holding them may carry them from where they are, and the plan picks neither again."""

from __future__ import annotations

import pytest
from test_streams import models  # noqa: F401  (the session's recorded and segmented demos)

from svip.cell.bridge import CellBridge
from svip.demos.scripted import scripted_actions
from svip.execution.cell import InProcessCell
from svip.planning.tamp import SViPPlanner
from svip.skills.registry import find_skills


@pytest.fixture(scope="module")
def planner(models) -> SViPPlanner:  # noqa: F811
    return SViPPlanner.for_skills(find_skills().select(["insert"]), models)


def held_scene(setup: str, seed: int, extra_steps: int = 10):
    """The scripted insertion run until both objects are grasped and off the table."""
    bridge = CellBridge(setup, seed, on_limit="clip")
    try:
        for action in scripted_actions(bridge.setup, bridge.cell.start_command):
            bridge.submit_action(action)
            bridge.step()
            if bridge.cell.reward() >= 2:
                extra_steps -= 1
                if extra_steps == 0:
                    break
        else:
            raise AssertionError("the script never lifted both objects")
        scene, _ = InProcessCell(bridge).observe()
    finally:
        bridge.close()
    return scene


def test_plan_from_objects_in_the_grippers(planner) -> None:
    scene = held_scene("id", 0)
    held = {(e.parent, e.child) for e in scene.scene_graph().edges if e.predicate == "AtGrasp"}
    assert held == {("left", "socket"), ("right", "peg")}
    result = planner.plan(scene, "(DoneBiOp insert)", time_limit=60)
    assert result.solved, result.reason
    names = [s.action for s in result.plan.steps]
    assert names[-1] == "insert"
    assert "pick" not in names and "transit" not in names  # carried from where they are held
