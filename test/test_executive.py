"""The executive on the simulated cell: plan from the perceived scene, run the steps (motion
primitives and the shipped insertion policy), notice a failed step and replan from the scene
as it then is."""

from __future__ import annotations

import numpy as np
import pytest
from recorded_demos import segmented_skills

from svip.cell.bridge import CellBridge
from svip.cell.setups import ObjectPose
from svip.config import load_yaml
from svip.execution.cell import InProcessCell
from svip.execution.executive import Executive
from svip.learning.skill_models import LearnedSkillModels
from svip.planning.demonstration_models import DemonstrationModels
from svip.planning.tamp import SViPPlanner, load_domain


class SlippingCell(InProcessCell):
    """The simulated cell, where `obj` slips out of the gripper once, right after it was
    first lifted: it lands back on the table, 3 cm aside (an injected grasp failure)."""

    def __init__(self, bridge: CellBridge, obj: str) -> None:
        super().__init__(bridge)
        self.obj = obj
        self.slipped_at: np.ndarray | None = None

    def run_trajectory(self, arm, trajectory) -> None:
        super().run_trajectory(arm, trajectory)
        cell = self.bridge.cell
        lifted = cell.data.body(self.obj).xpos[2] > 0.04
        if self.slipped_at is None and lifted:
            x, y = cell.data.body(self.obj).xpos[:2]
            cell._place_object(self.obj, ObjectPose(float(x), float(y) + 0.03))
            cell.data.qvel[:] = 0.0
            for _ in range(25):  # let it settle on the table
                self.bridge.step()
            self.slipped_at = cell.data.body(self.obj).xpos.copy()


@pytest.fixture(scope="module")
def executive_parts(tmp_path_factory):
    skills = segmented_skills(tmp_path_factory.getbasetemp(), 2)
    planner = SViPPlanner(load_domain(skills), DemonstrationModels.load(skills))
    models = LearnedSkillModels.load(load_yaml("train.yaml")["models_dir"])
    return planner, {"insert": models.policy("insert")}


def test_a_slipped_grasp_is_noticed_and_the_object_picked_again(executive_parts) -> None:
    planner, policies = executive_parts
    bridge = CellBridge("id", 0, on_limit="clip")
    try:
        cell = SlippingCell(bridge, "peg")
        events: list[str] = []
        result = Executive(planner, cell, policies, on_event=events.append).run(seed=0)
    finally:
        bridge.close()
    assert cell.slipped_at is not None and cell.slipped_at[2] < 0.03  # it did slip
    failed = [e for e in events if e.startswith("step failed")]
    assert failed and "peg" in failed[0], events
    assert result.replans >= 1 and len(result.plans) >= 2
    assert "pick(right,peg)" in result.plans[1].skeleton()  # the peg is picked again
    assert result.success, result.message
