"""The SViP planner on the simulated cell, from what the camera sees: the domain and the
switching-condition data come from freshly recorded and segmented demonstrations."""

from __future__ import annotations

import pytest
from recorded_demos import segmented_skills

from svip.cell.bridge import CellBridge
from svip.execution.cell import InProcessCell
from svip.planning.demonstration_models import DemonstrationModels
from svip.planning.tamp import SViPPlanner, load_domain


@pytest.fixture(scope="module")
def planner(tmp_path_factory) -> SViPPlanner:
    skills = segmented_skills(tmp_path_factory.getbasetemp(), 2)
    return SViPPlanner(load_domain(skills), DemonstrationModels.load(skills))


def scene_of(setup: str, seed: int):
    cell = InProcessCell(CellBridge(setup, seed, on_limit="clip"))
    scene, _ = cell.observe()
    return scene


@pytest.mark.parametrize(("setup", "seed"), [("id", 3), ("xyh-ood", 3)])
def test_demonstrated_insertion_is_planned_in_seven_steps(planner, setup, seed) -> None:
    result = planner.plan(scene_of(setup, seed), "(DoneBiOp insert)", time_limit=30)
    assert result.solved, result.reason
    names = [s.action for s in result.plan.steps]
    assert len(names) == 7 and names[-1] == "insert"
    assert sorted(names[:-1]) == ["pick", "pick", "transfer", "transfer", "transit", "transit"]
    assert result.planning_time < 30


def test_unreachable_socket_is_handed_over_through_the_table(planner) -> None:
    result = planner.plan(scene_of("unreachable", 1), "(DoneBiOp insert)", time_limit=30)
    assert result.solved, result.reason
    names = [s.action for s in result.plan.steps]
    assert "place" in names and names[-1] == "insert"
    assert len(names) > 7  # the constraint made the plan longer than the demonstrations


def test_bad_goals_are_rejected_with_a_clear_error(planner) -> None:
    scene = scene_of("id", 0)
    for goal, message in (
        ("(DoneBiOp fly)", "fly"),
        ("(Levitate peg)", "Levitate"),
        ("(DoneBiOp insert", "unbalanced"),
    ):
        with pytest.raises(ValueError, match=message):
            planner.check_goal(goal, scene)
