"""One cell, several skills (tasks.yaml `combined`): the insertion's scene with the handoff's
cube and the bin. The planner of both learned skills sequences them with primitives toward the
Multiple Instructions goal, which no demonstration shows: the taker of the handoff carries the
cube on and drops it in the bin (the grasp the handoff ends with, its approach and GraspConf).
The referee judges each skill by the success rule of the task it was learned in."""

from __future__ import annotations

import numpy as np
import pytest

from svip.cell.bridge import CellBridge
from svip.cell.cell_config import cell_config
from svip.cell.setups import setup_goal
from svip.cell.tasks import task_spec
from svip.evaluation.referee import Referee, RefereeSettings
from svip.execution.cell import InProcessCell
from svip.planning.assembly import PlannerSources, build_planner
from svip.planning.tamp import focused_settings, stream_chain_depth
from svip.scene_graph.settings import fixture_regions

TASK = task_spec("combined")
GOAL = setup_goal("multiple-instructions", "combined")


@pytest.fixture(scope="module")
def planner():
    planner = build_planner(PlannerSources(skills=TASK.skills))
    planner.regions = fixture_regions(cell_config(), TASK.fixtures)
    return planner


def perceived(seed: int):
    bridge = CellBridge("multiple-instructions", seed, on_limit="clip", task="combined")
    try:
        return InProcessCell(bridge).observe()[0]
    finally:
        bridge.close()


def test_the_setup_brings_its_goal_and_the_bin_is_a_container(planner) -> None:
    assert GOAL == "(and (DoneBiOp handoff) (DoneBiOp insert) (In bin cube))"
    (bin_region,) = planner.all_regions()
    assert bin_region.name == "bin" and bin_region.container
    assert planner.containers() == frozenset({"bin"})


def test_multiple_instructions_are_planned_with_both_skills(planner) -> None:
    """Hand the cube over, drop it in the bin with the taker, insert: one plan of 14 or so steps
    from the perceived scene (development seed 7000)."""
    result = planner.plan(perceived(7000), GOAL, time_limit=60, seed=7000)
    assert result.solved, result.reason
    skeleton = result.plan.skeleton()
    assert skeleton.count("handoff") == 1 and skeleton[-1] == "insert", skeleton
    handoff = skeleton.index("handoff")
    assert skeleton.index("pick(right,cube)") < handoff
    # the cube goes into the bin after the handover (the taker carries it on; a plan may also
    # have it put down and picked again, but not dropped before the handoff)
    drops = [i for i, s in enumerate(result.plan.steps) if s.action == "drop"]
    assert len(drops) == 1 and drops[0] > handoff, skeleton
    drop = result.plan.steps[drops[0]]
    assert drop.arguments["?r"] == "bin"
    # it is let go of above the bin's walls, inside its footprint
    (region,) = planner.all_regions()
    pose = np.asarray(drop.values["?p"])
    assert region.contains_xy(pose[:3]) and pose[2] > 0.06


def test_the_search_depth_covers_the_domains_longest_chain_of_generators(planner) -> None:
    assert stream_chain_depth(planner.domain) == 3  # sample-grasp, ik, plan-holding-motion
    settings = focused_settings({**planner.config["search"], "max_depth": 1}, planner.domain)
    assert settings.max_depth == 3


def test_the_referee_judges_each_skill_by_its_own_rule() -> None:
    bridge = CellBridge("multiple-instructions", 0, on_limit="clip", task="combined")
    try:
        referee = Referee(
            bridge.cell, RefereeSettings.load(), fixture_regions(cell_config(), ("bin",))
        )
        assert not referee.goal_holds("(DoneBiOp handoff)")
        assert not referee.goal_holds("(DoneBiOp insert)")
        assert not referee.goal_holds("(In bin cube)")
        with pytest.raises(ValueError, match="it judges: insert, handoff"):
            referee.goal_holds("(DoneBiOp stack)")
        # the cube set into the bin by hand (the truth only the referee reads)
        adr = bridge.cell._object_qpos_adr("cube")
        bridge.cell.data.qpos[adr : adr + 3] = [0.0, 0.85, 0.03]
        for _ in range(50):
            bridge.cell.step(bridge.cell.command)
        assert referee.goal_holds("(In bin cube)")
        assert not referee.goal_holds(GOAL)
    finally:
        bridge.close()
