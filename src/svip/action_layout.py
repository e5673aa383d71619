"""The cell's joint / action layout, defined once: 14 numbers, one block per arm in ARMS order,
each block the arm's 6 joints then its gripper (0 closed .. 1 open):

    [left 6 joints, left gripper, right 6 joints, right gripper]

Joint positions, commands, actions and velocities of the whole cell all use it; the 12 "arm
joints" (left 6, right 6) are the same numbers without the grippers (ARM_JOINT_INDICES).
Numpy only (no MuJoCo): cheap to import from the ROS adapters and the scene graph.
"""

from __future__ import annotations

import numpy as np

ARMS = ("left", "right")
ARM_DOF = 6  # joints of one arm, its gripper not counted
ARM_BLOCK_SIZE = ARM_DOF + 1  # one arm's block: its joints, then its gripper
ACTION_SIZE = len(ARMS) * ARM_BLOCK_SIZE

_START = {arm: i * ARM_BLOCK_SIZE for i, arm in enumerate(ARMS)}
ARM_BLOCK = {arm: slice(s, s + ARM_BLOCK_SIZE) for arm, s in _START.items()}  # joints + gripper
ARM_JOINTS = {arm: slice(s, s + ARM_DOF) for arm, s in _START.items()}  # the arm's 6 joints
GRIPPER = {arm: s + ARM_DOF for arm, s in _START.items()}  # the arm's gripper
GRIPPERS = np.array([GRIPPER[arm] for arm in ARMS])  # both grippers, in ARMS order
ARM_JOINT_INDICES = np.concatenate([np.arange(ACTION_SIZE)[ARM_JOINTS[arm]] for arm in ARMS])
ARM_JOINT_COUNT = len(ARM_JOINT_INDICES)  # 12: left 6, right 6


def gripper_values(q: np.ndarray) -> dict[str, float]:
    """Each arm's gripper value in a 14-number configuration q."""
    return {arm: float(q[GRIPPER[arm]]) for arm in ARMS}


def with_grippers(arm_joints: np.ndarray, grippers: float | np.ndarray) -> np.ndarray:
    """(..., 12) arm joints (left 6, right 6) with gripper values (one number, one per arm in
    ARMS order, or (..., 2)) -> (..., 14) in the action layout."""
    joints = np.asarray(arm_joints, dtype=np.float64)
    if joints.shape[-1:] != (ARM_JOINT_COUNT,):
        raise ValueError(f"arm joints must end in {ARM_JOINT_COUNT} numbers, got {joints.shape}")
    q = np.empty((*joints.shape[:-1], ACTION_SIZE))
    q[..., ARM_JOINT_INDICES] = joints
    q[..., GRIPPERS] = grippers
    return q


__all__ = [
    "ACTION_SIZE",
    "ARMS",
    "ARM_BLOCK",
    "ARM_BLOCK_SIZE",
    "ARM_DOF",
    "ARM_JOINTS",
    "ARM_JOINT_COUNT",
    "ARM_JOINT_INDICES",
    "GRIPPER",
    "GRIPPERS",
    "gripper_values",
    "with_grippers",
]
