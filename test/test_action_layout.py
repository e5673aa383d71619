"""The cell's 14-number joint / action layout (svip.action_layout), and modules agreeing with it."""

from __future__ import annotations

import numpy as np

from svip import action_layout as layout
from svip.action_layout import (
    ACTION_SIZE,
    ARM_BLOCK,
    ARM_DOF,
    ARM_JOINT_INDICES,
    ARM_JOINTS,
    ARMS,
    GRIPPER,
    GRIPPERS,
)
from svip.control import CommandMux, JointTrajectory


def indices(part: slice | int) -> list[int]:
    return list(range(ACTION_SIZE)[part]) if isinstance(part, slice) else [part]


def test_the_layout_is_left_then_right_each_six_joints_then_the_gripper() -> None:
    assert ARMS == ("left", "right") and ACTION_SIZE == 14
    assert indices(ARM_JOINTS["left"]) == list(range(0, 6)) and GRIPPER["left"] == 6
    assert indices(ARM_JOINTS["right"]) == list(range(7, 13)) and GRIPPER["right"] == 13
    covered = sorted(i for arm in ARMS for i in [*indices(ARM_JOINTS[arm]), GRIPPER[arm]])
    assert covered == list(range(ACTION_SIZE))  # every number exactly once
    blocks = sorted(i for arm in ARMS for i in indices(ARM_BLOCK[arm]))
    assert blocks == list(range(ACTION_SIZE))
    for arm in ARMS:  # a block: the arm's joints, then its gripper at the block's end
        assert indices(ARM_BLOCK[arm]) == [*indices(ARM_JOINTS[arm]), GRIPPER[arm]]
        assert len(indices(ARM_JOINTS[arm])) == ARM_DOF
    assert ARM_JOINT_INDICES.tolist() == [i for arm in ARMS for i in indices(ARM_JOINTS[arm])]
    assert GRIPPERS.tolist() == [6, 13]


def test_helpers_put_arm_joints_and_grippers_in_place() -> None:
    q12 = np.arange(12.0) + 1.0
    q = layout.with_grippers(q12, [0.25, 0.75])
    assert q.tolist() == [*range(1, 7), 0.25, *range(7, 13), 0.75]
    np.testing.assert_array_equal(q[ARM_JOINT_INDICES], q12)
    assert layout.gripper_values(q) == {"left": 0.25, "right": 0.75}
    batch = layout.with_grippers(np.stack([q12, -q12]), 0.5)
    assert batch.shape == (2, 14) and np.all(batch[:, GRIPPERS] == 0.5)


def test_the_cell_configuration_and_the_ros_joint_names_follow_the_layout() -> None:
    from svip.cell.cell_config import cell_config
    from svip_ros import conversions as conv

    assert len(cell_config().arm_joints) == ARM_DOF
    assert len(conv.JOINT_NAMES) == ACTION_SIZE
    for arm in ARMS:
        assert conv.JOINT_NAMES[GRIPPER[arm]] == f"{arm}_gripper"
        joints = conv.JOINT_NAMES[ARM_JOINTS[arm]]
        assert joints == [f"{arm}_{j}" for j in conv.ARM_JOINT_NAMES]
        assert conv.JOINT_NAMES[ARM_BLOCK[arm]] == conv.arm_joint_names(arm)


def test_the_mux_writes_an_arm_trajectory_into_that_arm_block_only() -> None:
    for arm in ARMS:
        mux = CommandMux(np.zeros(ACTION_SIZE))
        mux.set_trajectory(arm, JointTrajectory([0.0, 1.0], [[1.0] * 7, [1.0] * 7]), 0.0)
        assert np.flatnonzero(mux.target(2.0)).tolist() == indices(ARM_BLOCK[arm])
        mux = CommandMux(np.zeros(ACTION_SIZE))  # six joints: the gripper is kept
        mux.set_trajectory(arm, JointTrajectory([0.0, 1.0], [[1.0] * 6, [1.0] * 6]), 0.0)
        assert np.flatnonzero(mux.target(2.0)).tolist() == indices(ARM_JOINTS[arm])
