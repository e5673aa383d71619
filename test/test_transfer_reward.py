"""The handoff's transfer reward (ACT's Transfer Cube rules) and the referee's success rule, on
states of the real MuJoCo model: those a scripted handoff passes through, step by step."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from svip.cell.env import Cell
from svip.cell.reward import TransferReward, contact_pairs
from svip.demos.handoff import HandoffConfig
from svip.demos.scripted import run_episode


@dataclass
class Trace:
    rewards: list[int]
    right_touches: list[bool]
    success: list[bool]
    cube_z: list[float]


@pytest.fixture(scope="module")
def cell() -> Cell:
    return Cell(task="handoff")


@pytest.fixture(scope="module")
def trace(cell: Cell) -> Trace:
    """What the cell says after every step of the scripted handoff of id seed 0."""
    out = Trace([], [], [], [])
    reward = cell.task_reward
    assert isinstance(reward, TransferReward)

    def on_step(_step: int, _action: np.ndarray, r: int) -> None:
        out.rewards.append(r)
        out.right_touches.append(reward.right_touches(contact_pairs(cell.data)))
        out.success.append(cell.success)
        out.cube_z.append(float(cell.object_state("cube").position[2]))

    result = run_episode(cell, "id", 0, on_step=on_step)
    assert result.failure == ""
    return out


def at(trace: Trace, step: int) -> tuple[int, bool, bool, float]:
    k = step - 1
    return trace.rewards[k], trace.right_touches[k], trace.success[k], trace.cube_z[k]


def test_the_cube_on_the_table_untouched_is_zero(cell: Cell) -> None:
    cell.reset("id", 0, stream="demonstrations")
    assert cell.reward() == 0 and not cell.success


def test_the_rewards_of_the_handoff_phases(trace: Trace) -> None:
    phases = HandoffConfig.load()
    give = phases.give_phases
    # descending, open: nothing touches the cube yet
    assert at(trace, give["descend"] - 20)[:3] == (0, False, False)
    # lifted by the right gripper: 2
    reward, right, success, z = at(trace, give["lift"])
    assert (reward, right, success) == (2, True, False) and z > 0.08
    # held by both in the air: ACT's 4 already, not yet a success (the right still holds it)
    # (the taker has closed, the giver not yet opened: phases.give.hold ends after take.close)
    reward, right, success, z = at(trace, give["hold"])
    assert (reward, right, success) == (4, True, False) and z > 0.2
    # held by the left only, off the table: 4 and success, which stays
    reward, right, success, z = at(trace, give["withdraw"])
    assert (reward, right, success) == (4, False, True) and z > 0.2
    assert trace.rewards[-1] == 4 and trace.success[-1]
    first = trace.success.index(True)
    assert give["hold"] < first + 1 <= give["withdraw"]
    assert all(trace.success[first:])
    # it counts once the rule held for the task's success_hold_s (0.5 s, 25 steps): the steps
    # before it all had reward 4 with the right off the cube, and the one before those did not
    held = range(first - 24, first + 1)
    assert all(trace.rewards[k] == 4 and not trace.right_touches[k] for k in held)
    k = first - 25
    assert trace.rewards[k] < 4 or trace.right_touches[k]


def test_the_rewards_follow_acts_rules_on_the_models_geoms(cell: Cell) -> None:
    """Every combination ACT distinguishes, with the geom ids of the handoff model: 1 right
    touches; 2 and off the table; 3 left touches (here while on the table); 4 left touches
    off the table."""
    cell.reset("id", 0)
    reward = cell.task_reward
    assert isinstance(reward, TransferReward)
    model = cell.model
    assert reward.cube == model.geom("red_box").id and reward.table == model.geom("table").id

    def pairs(*names: str) -> set[frozenset[int]]:
        touch = {
            "left": reward.left_finger,
            "right": reward.right_finger,
            "table": reward.table,
        }
        return {frozenset((reward.cube, touch[n])) for n in names}

    assert reward.reward(pairs("table")) == 0
    assert reward.reward(pairs("right", "table")) == 1
    assert reward.reward(pairs("right")) == 2
    assert reward.reward(pairs("left", "right", "table")) == 3
    assert reward.reward(pairs("left", "right")) == 4
    assert not reward.succeeded(pairs("left", "right"), 4)
    assert reward.reward(pairs("left")) == 4 and reward.succeeded(pairs("left"), 4)
    # any geom of the right arm counts as still holding, not only ACT's finger
    other = model.geom("vx300s_right/10_left_gripper_finger").id
    assert other in reward.right_arm
    assert not reward.succeeded(pairs("left") | {frozenset((reward.cube, other))}, 4)


def test_the_referee_judges_the_handoff_by_its_success_rule(cell: Cell) -> None:
    """DoneBiOp handoff holds after a scripted handoff, not before; the insertion's skill is
    not this task's."""
    from svip.evaluation.referee import Referee

    cell.reset("id", 1, stream="demonstrations")
    referee = Referee(cell)
    try:
        assert cell.task.skill == "handoff"
        assert not referee.goal_holds("(DoneBiOp handoff)")
        with pytest.raises(ValueError, match="it judges: handoff"):
            referee.goal_holds("(DoneBiOp insert)")
        assert run_episode(cell, "id", 1).success
        assert referee.verdict("(DoneBiOp handoff)").success
    finally:
        referee.close()
