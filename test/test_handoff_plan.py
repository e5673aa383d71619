"""Planning the handoff with its shipped skill folder (config/skills/handoff, from svip demos
--task handoff, svip segment and svip train): in the transfer cube's cell, from what the camera
sees, the plan picks the cube with the right arm, carries it and hands it over, and the grasp
the left arm ends with is one the demonstrations ended with (sample-biop-grasp)."""

from __future__ import annotations

import numpy as np
import pytest

from svip.cell.bridge import CellBridge
from svip.config import config_dir
from svip.execution.cell import InProcessCell
from svip.planning.assembly import PlannerSources, build_planner
from svip.planning.skill_grasps import read_end_grasps
from svip.planning.tamp import LEARNED_SKILL

FOLDER = config_dir() / "skills" / "handoff"


@pytest.fixture(scope="module")
def planner():
    if not (FOLDER / "models" / "manifest.json").is_file():
        pytest.fail("config/skills/handoff/models is missing: run `svip train --skill handoff`")
    return build_planner(PlannerSources(skills=("handoff",)))


def perceived(setup: str, seed: int):
    bridge = CellBridge(setup, seed, on_limit="clip", task="handoff")
    try:
        return InProcessCell(bridge).observe()[0]
    finally:
        bridge.close()


def test_the_shipped_folder_has_the_grasps_the_handoff_ends_with() -> None:
    end = read_end_grasps([FOLDER / "skill_grasps.json"])
    assert set(end) == {("handoff", "left", "cube")}
    stack = end["handoff", "left", "cube"]
    assert stack.shape == (50, 4, 4)
    # the taker closes on the cube's free half: its centre within 3 cm of the cube's
    assert np.all(np.linalg.norm(stack[:, :3, 3], axis=1) < 0.03)


@pytest.mark.parametrize(("setup", "seed"), [("id", 11), ("ood", 12)])
def test_the_handoff_plans_from_the_perceived_cube(planner, setup: str, seed: int) -> None:
    result = planner.plan(perceived(setup, seed), "(DoneBiOp handoff)", time_limit=60, seed=seed)
    assert result.solved, result.reason
    skeleton = result.plan.skeleton()
    assert skeleton[-1] == "handoff" and "pick(right,cube)" in skeleton, skeleton
    (step,) = [s for s in result.plan.steps if s.kind == LEARNED_SKILL]
    taken = np.asarray(step.values["?g_left_cube_eff"])
    demonstrated = read_end_grasps([FOLDER / "skill_grasps.json"])["handoff", "left", "cube"]
    assert np.min(np.abs(demonstrated - taken).reshape(len(demonstrated), -1).max(axis=1)) < 1e-9
