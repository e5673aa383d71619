"""The command multiplexer of the bridge: a 50 Hz action stream from a learned policy, or one
timed trajectory per arm from a motion primitive, turned into the 14-number target of each step.

Layout of the 14 numbers (svip.action_layout): [left 6 joints, left gripper 0..1, right 6 joints,
right gripper 0..1].
The newest command wins for the part it covers: an action covers both arms and cancels running
trajectories; a trajectory covers its own arm (7 numbers, or 6 to keep the gripper as it is).
"""

from __future__ import annotations

import numpy as np

from svip.action_layout import ACTION_SIZE, ARM_BLOCK, ARM_BLOCK_SIZE, ARM_DOF
from svip.control.trajectory import JointTrajectory


def check_arm_dof(arm: str, trajectory: JointTrajectory) -> None:
    """A ValueError unless `trajectory` covers the arm's joints, or its joints and gripper."""
    if trajectory.dof not in (ARM_DOF, ARM_BLOCK_SIZE):
        raise ValueError(
            f"trajectory for {arm}: expected {ARM_DOF} or {ARM_BLOCK_SIZE} joints, "
            f"got {trajectory.dof}"
        )


class CommandMux:
    def __init__(self, initial_target: np.ndarray) -> None:
        target = np.asarray(initial_target, dtype=np.float64)
        if target.shape != (ACTION_SIZE,):
            raise ValueError(f"target: expected {ACTION_SIZE} numbers, got shape {target.shape}")
        self._target = target.copy()
        self._trajectories: dict[str, tuple[JointTrajectory, float]] = {}

    def set_action(self, action: np.ndarray) -> None:
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (ACTION_SIZE,) or not np.all(np.isfinite(action)):
            raise ValueError(f"action: expected {ACTION_SIZE} finite numbers")
        self._trajectories.clear()
        self._target = action.copy()

    def set_trajectory(self, arm: str, trajectory: JointTrajectory, start_time: float) -> None:
        if arm not in ARM_BLOCK:
            raise ValueError(f"arm must be one of {sorted(ARM_BLOCK)}, got {arm!r}")
        check_arm_dof(arm, trajectory)
        self._trajectories[arm] = (trajectory, start_time)

    def busy(self, t: float) -> list[str]:
        """Arms whose trajectory is still running at time t."""
        return [a for a, (traj, t0) in self._trajectories.items() if t - t0 < traj.duration]

    def target(self, t: float) -> np.ndarray:
        """The 14-number target for time t; finished trajectories leave their last point."""
        for arm, (traj, t0) in list(self._trajectories.items()):
            part = ARM_BLOCK[arm]
            value = traj.sample(t - t0)
            self._target[part.start : part.start + traj.dof] = value
            if t - t0 >= traj.duration:
                del self._trajectories[arm]
        return self._target.copy()
