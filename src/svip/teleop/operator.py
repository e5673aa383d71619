"""The teleoperation state and what a press asks of the cell: which arm is driven, each
gripper centre's Cartesian target, and a press turned into joint targets by the cell's IK.

Each arm keeps a target pose of its gripper-centre frame (svip.cell.kinematics), moved by a
press along a world axis or turned about a world axis through the gripper centre; the target
is exact (presses add up without drift), the arm follows it within IK's tolerance. A press is
carried out over a few ticks: the pose interpolated (straight line, slerp), each tick's IK
warm-started at the tick before. Nothing is applied here: a planned press is the 14-number
commands of its ticks, which the cell checks against its joint and velocity limits as it
checks every command (svip.teleop.session). A press IK cannot follow, or one that would swing
a joint further than `max_joint_jump_rad` (another posture of the wrist for a nearby pose), is
refused with the reason and changes nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from svip.action_layout import ARM_JOINTS, ARMS, GRIPPER
from svip.cell.cell_config import cell_config
from svip.cell.kinematics import Pose, arm_kinematics
from svip.teleop.keys import AXES, KeyAction
from svip.teleop.settings import TeleopSettings

GRIPPER_VALUES = {"open": 1.0, "close": 0.0}


@dataclass(frozen=True)
class PlannedPress:
    """A press: the commands of its ticks (empty for an arm selection), or why it was
    refused (`refused` non-empty: nothing to apply)."""

    key: str
    action: KeyAction
    commands: tuple[np.ndarray, ...] = ()
    refused: str = ""


def moved(pose: Pose, action: KeyAction, settings: TeleopSettings) -> Pose:
    """The pose a move or turn press asks for."""
    axis = np.zeros(3)
    axis[AXES.index(action.axis)] = action.sign
    if action.kind == "move":
        step = settings.fine_step_m if action.fine else settings.step_m
        return Pose(pose.position + step * axis, pose.rotation)
    step = settings.fine_step_rad if action.fine else settings.step_rad
    turn = Rotation.from_rotvec(step * axis).as_matrix()
    return Pose(pose.position, turn @ pose.rotation)


def _between(a: Pose, b: Pose, s: float) -> Pose:
    relative = Rotation.from_matrix(b.rotation @ a.rotation.T).as_rotvec()
    rotation = Rotation.from_rotvec(s * relative).as_matrix() @ a.rotation
    return Pose(a.position + s * (b.position - a.position), rotation)


class TeleopOperator:
    """The operator's side of teleoperation over one cell's command: the arm driven, the
    targets, and presses planned from the last applied command (`sync`)."""

    def __init__(self, command: np.ndarray, settings: TeleopSettings, arm: str = "right") -> None:
        if arm not in ARMS:
            raise ValueError(f"unknown arm {arm!r}; arms: {', '.join(ARMS)}")
        self.settings = settings
        self.arm = arm
        cfg = cell_config()
        self.step_limit = np.asarray(cfg.velocity_limits) * cfg.control_dt
        self.sync(command)

    def sync(self, command: np.ndarray) -> None:
        """Take the cell's applied command as where the arms are commanded to be; the targets
        become its gripper poses."""
        self.command = np.asarray(command, dtype=float).copy()
        self.targets = {arm: arm_kinematics(arm).fk(self.command[ARM_JOINTS[arm]]) for arm in ARMS}

    def plan(self, key: str) -> PlannedPress:
        """The press of `key` (a ValueError for a key the map lacks)."""
        action = self.settings.keys[key]
        if action.kind == "arm":
            return PlannedPress(key, action)
        if action.kind == "wait":
            return PlannedPress(key, action, (self.command.copy(),) * self.settings.wait_ticks)
        if action.kind == "gripper":
            return PlannedPress(key, action, self._gripper(GRIPPER_VALUES[action.value]))
        return self._motion(key, action)

    def applied(self, press: PlannedPress) -> None:
        """A planned press was carried out: the arm selection or the targets follow it."""
        if press.refused:
            return
        if press.action.kind == "arm":
            self.arm = press.action.value
        elif press.action.kind in ("move", "turn"):
            self.targets[self.arm] = moved(self.targets[self.arm], press.action, self.settings)
        if press.commands:
            self.command = press.commands[-1].copy()

    def _gripper(self, value: float) -> tuple[np.ndarray, ...]:
        index = GRIPPER[self.arm]
        start = float(self.command[index])
        n = self.settings.gripper_ticks
        out = []
        for tick in range(1, n + 1):
            command = self.command.copy()
            command[index] = start + (value - start) * tick / n
            out.append(command)
        return tuple(out)

    def _motion(self, key: str, action: KeyAction) -> PlannedPress:
        arm, s = self.arm, self.settings
        start, goal = self.targets[arm], moved(self.targets[arm], action, s)
        kin = arm_kinematics(arm)
        q0 = self.command[ARM_JOINTS[arm]]
        end = kin.ik(goal, q0, restarts=0)
        if not end.success:
            why = f"{arm} gripper cannot reach it ({end.position_error * 1000:.1f} mm off)"
            return PlannedPress(key, action, refused=why)
        jump = float(np.max(np.abs(end.q - q0)))
        if jump > s.max_joint_jump_rad:
            return PlannedPress(
                key, action, refused=f"{arm} arm would swing a joint {jump:.2f} rad for it"
            )
        # as many ticks as the fastest joint needs at its velocity limit (with a margin)
        ticks = max(s.ticks_per_press, math.ceil(1.25 * jump / float(np.min(self.step_limit))))
        if ticks > s.max_ticks:
            return PlannedPress(
                key, action, refused=f"{arm} arm would need {ticks} ticks (> {s.max_ticks})"
            )
        commands, q = [], q0
        for tick in range(1, ticks + 1):
            pose = _between(start, goal, tick / ticks)
            result = kin.ik(pose, q, restarts=0)
            if not result.success:
                return PlannedPress(key, action, refused=f"{arm} IK lost the path: {result.reason}")
            if np.any(np.abs(result.q - q) > self.step_limit):
                return PlannedPress(
                    key, action, refused=f"{arm} arm would pass a joint's velocity limit"
                )
            q = result.q
            command = self.command.copy()
            command[ARM_JOINTS[arm]] = q
            commands.append(command)
        return PlannedPress(key, action, tuple(commands))
