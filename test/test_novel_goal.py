"""A goal no demonstration contains: clear the pole onto a pad, then insert. Planned from the
perceived unsafe scene; the goal check reads the atoms off the perceived scene graph."""

from __future__ import annotations

import pytest
from test_streams import models  # noqa: F401  (the session's recorded and segmented demos)

from svip.cell.bridge import CellBridge
from svip.execution.cell import InProcessCell
from svip.planning.tamp import SViPPlanner, load_domain
from svip.scene_graph.settings import Region

GOAL = "(and (On pole pad) (DoneBiOp insert))"


@pytest.fixture(scope="module")
def planner(models) -> SViPPlanner:  # noqa: F811
    planner = SViPPlanner(load_domain("skills/insertion"), models)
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
