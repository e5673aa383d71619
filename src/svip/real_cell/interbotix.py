"""One puppet arm as the Interbotix X-Series driver sees it, and as the graph does.

The driver publishes each arm's joint states by the driver's names (config/real_cell.yaml
`driver`): the six arm joints in rad, the gripper motor in rad and the two fingers in m. It
takes the six arm joints as one group command (rad) and the gripper motor as a single command
(rad). The graph's arm block (svip.action_layout) is the six joints in rad and the gripper 0
(closed) .. 1 (open): the opening is read from the finger's position and commanded through the
motor, each linear between the calibrated ends (`gripper`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from svip.action_layout import ARM_BLOCK_SIZE, ARM_DOF
from svip.real_cell.settings import GripperCalibration, RealCellConfig

MIRROR_FINGER = "right_finger"  # the driver's other finger, at minus the first's position


@dataclass(frozen=True)
class ArmState:
    """One arm's measured block: positions and velocities (ARM_BLOCK_SIZE numbers each)."""

    position: np.ndarray
    velocity: np.ndarray


def opening_from_finger(finger_m: float, g: GripperCalibration) -> float:
    """The gripper's opening (0 closed .. 1 open) from the finger's position (m)."""
    return (finger_m - g.finger_closed) / (g.finger_open - g.finger_closed)


def finger_from_opening(opening: float, g: GripperCalibration) -> float:
    return g.finger_closed + opening * (g.finger_open - g.finger_closed)


def motor_from_opening(opening: float, g: GripperCalibration) -> float:
    """The gripper motor's command (rad) for an opening (0 closed .. 1 open)."""
    return g.motor_closed + opening * (g.motor_open - g.motor_closed)


def opening_from_motor(motor_rad: float, g: GripperCalibration) -> float:
    return (motor_rad - g.motor_closed) / (g.motor_open - g.motor_closed)


def arm_state(
    names: Sequence[str],
    positions: Sequence[float],
    velocities: Sequence[float],
    cfg: RealCellConfig,
) -> ArmState:
    """The arm's block from one driver joint state (ValueError naming what is missing or bad:
    a joint not among the names, names and positions of other lengths, non-finite values)."""
    names = list(names)
    if len(positions) != len(names):
        raise ValueError(f"{len(names)} joint names but {len(positions)} positions")
    if velocities and len(velocities) != len(names):
        raise ValueError(f"{len(names)} joint names but {len(velocities)} velocities")
    wanted = [*cfg.joints, cfg.finger_joint]
    missing = [n for n in wanted if n not in names]
    if missing:
        raise ValueError(f"joint state lacks {missing} (has {names})")
    index = [names.index(n) for n in wanted]
    q = np.asarray(positions, dtype=np.float64)[index]
    v = np.asarray(velocities, dtype=np.float64)[index] if velocities else np.zeros(len(index))
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
        bad = [wanted[i] for i in np.flatnonzero(~(np.isfinite(q) & np.isfinite(v)))]
        raise ValueError(f"joint state has non-finite values for {bad}")
    g = cfg.gripper
    span = g.finger_open - g.finger_closed
    q[ARM_DOF] = opening_from_finger(q[ARM_DOF], g)
    v[ARM_DOF] = v[ARM_DOF] / span
    return ArmState(q, v)


def driver_joint_state(
    state: ArmState, motor_rad: float, cfg: RealCellConfig
) -> tuple[list[str], list[float], list[float]]:
    """The driver's joint state (names, positions, velocities) of an arm block: the stand-in
    driver's side of arm_state (the right finger mirrors the left, the motor as commanded)."""
    g = cfg.gripper
    finger = finger_from_opening(float(state.position[ARM_DOF]), g)
    finger_v = float(state.velocity[ARM_DOF]) * (g.finger_open - g.finger_closed)
    names = [*cfg.joints, cfg.gripper_joint, cfg.finger_joint, MIRROR_FINGER]
    positions = [*map(float, state.position[:ARM_DOF]), float(motor_rad), finger, -finger]
    velocities = [*map(float, state.velocity[:ARM_DOF]), 0.0, finger_v, -finger_v]
    return names, positions, velocities


def driver_command(block: np.ndarray, cfg: RealCellConfig) -> tuple[list[float], float]:
    """An arm block's command as the driver takes it: the group's six joints (rad) and the
    gripper motor (rad)."""
    block = np.asarray(block, dtype=np.float64)
    if block.shape != (ARM_BLOCK_SIZE,):
        raise ValueError(f"arm command: expected {ARM_BLOCK_SIZE} numbers, got {block.shape}")
    return block[:ARM_DOF].tolist(), motor_from_opening(float(block[ARM_DOF]), cfg.gripper)


__all__ = [
    "ArmState",
    "arm_state",
    "driver_command",
    "driver_joint_state",
    "finger_from_opening",
    "motor_from_opening",
    "opening_from_finger",
    "opening_from_motor",
]
