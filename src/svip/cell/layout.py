"""Index bookkeeping of the cell model: where each arm's joints, fingers and actuators live
(in the compiled MuJoCo model; the 14-number action layout is svip.action_layout)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from svip.cell.cell_config import ARMS, CellConfig
from svip.control.limits import CommandLimits


@dataclass(frozen=True)
class ArmLayout:
    """Addresses of one arm in a compiled model."""

    name: str
    joint_ids: np.ndarray  # the 6 arm joints
    qpos_adr: np.ndarray  # their qpos addresses
    dof_adr: np.ndarray  # their dof addresses
    finger_qpos_adr: np.ndarray  # the 2 finger joints
    finger_dof_adr: np.ndarray
    actuator_ids: np.ndarray  # actuators of the 6 joints
    finger_actuator_ids: np.ndarray  # actuators of the 2 fingers
    lower: np.ndarray  # joint position limits
    upper: np.ndarray
    site_id: int  # gripper-centre site
    base_body_id: int


def _actuator_of_joint(model: mujoco.MjModel, joint_id: int) -> int:
    for a in range(model.nu):
        if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and (
            model.actuator_trnid[a, 0] == joint_id
        ):
            return a
    raise ValueError(f"no actuator drives joint {model.joint(joint_id).name!r}")


def arm_layout(model: mujoco.MjModel, cfg: CellConfig, arm: str) -> ArmLayout:
    """The addresses of `arm` ('left' or 'right') in `model`."""
    if arm not in ARMS:
        raise ValueError(f"unknown arm {arm!r}; arms: {', '.join(ARMS)}")
    joints = np.array([model.joint(cfg.joint_name(arm, j)).id for j in cfg.arm_joints])
    fingers = np.array([model.joint(cfg.joint_name(arm, j)).id for j in cfg.finger_joints])
    return ArmLayout(
        name=arm,
        joint_ids=joints,
        qpos_adr=model.jnt_qposadr[joints].copy(),
        dof_adr=model.jnt_dofadr[joints].copy(),
        finger_qpos_adr=model.jnt_qposadr[fingers].copy(),
        finger_dof_adr=model.jnt_dofadr[fingers].copy(),
        actuator_ids=np.array([_actuator_of_joint(model, j) for j in joints]),
        finger_actuator_ids=np.array([_actuator_of_joint(model, j) for j in fingers]),
        lower=model.jnt_range[joints, 0].copy(),
        upper=model.jnt_range[joints, 1].copy(),
        site_id=model.site(cfg.site_name(arm)).id,
        base_body_id=model.body(cfg.base_body(arm)).id,
    )


def command_limits(arms: dict[str, ArmLayout], cfg: CellConfig, on_limit: str) -> CommandLimits:
    """The limits every command of the cell is checked against: the model's joint ranges,
    cell.yaml's velocity limits and tolerance at the control period."""
    return CommandLimits(
        joint_names=tuple(cfg.arm_joints),
        lower={a: layout.lower for a, layout in arms.items()},
        upper={a: layout.upper for a, layout in arms.items()},
        velocity=np.asarray(cfg.velocity_limits, dtype=np.float64),
        dt=cfg.control_dt,
        tolerance=cfg.limit_tolerance,
        on_limit=on_limit,
    )


def object_geom_ids(model: mujoco.MjModel, cfg: CellConfig, name: str) -> tuple[int, ...]:
    """Geom ids of a declared object in `model` (a ValueError if this variant lacks it)."""
    if name not in cfg.objects:
        raise ValueError(
            f"unknown object {name!r}; objects.yaml declares: {', '.join(cfg.objects)}"
        )
    obj = cfg.objects[name]
    if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, obj.body) < 0:
        raise ValueError(f"this scene variant has no {name}")
    return tuple(model.geom(g).id for g in obj.geoms)


def object_names(model: mujoco.MjModel, cfg: CellConfig) -> tuple[str, ...]:
    """The free objects (with a joint) of this model, in declaration order: the peg, the
    socket, and the pole where the variant has it."""
    return tuple(
        name
        for name, obj in cfg.objects.items()
        if obj.free and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, obj.body) >= 0
    )
