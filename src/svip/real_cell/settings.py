"""The real cell's driver conventions (config/real_cell.yaml) as typed, frozen dataclasses: the
Interbotix arm drivers' namespaces, joint names and gripper calibration, the RealSense topics,
the segmentation model's labels topic."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from svip.action_layout import ARM_DOF, ARMS
from svip.config import ConfigError, checked_keys, load_yaml, require


@dataclass(frozen=True)
class GripperCalibration:
    """The puppet gripper's ends: the finger's position (m) in joint_states, the gripper motor's
    command (rad); the graph's 0 (closed) .. 1 (open) lies linearly between them."""

    finger_closed: float
    finger_open: float
    motor_closed: float
    motor_open: float

    def __post_init__(self) -> None:
        values = (self.finger_closed, self.finger_open, self.motor_closed, self.motor_open)
        if not all(math.isfinite(v) for v in values):
            raise ConfigError(f"gripper: the calibration must be finite numbers, got {values}")
        if self.finger_open == self.finger_closed or self.motor_open == self.motor_closed:
            raise ConfigError("gripper: open and closed must differ (finger and motor)")


@dataclass(frozen=True)
class CameraTopics:
    depth: str
    depth_info: str
    color: str
    color_info: str
    depth_scale: float  # metres per depth unit of the camera's 16UC1 images
    frame_rate_hz: float  # frames forwarded at most this often (0: every one)

    def __post_init__(self) -> None:
        if not self.depth_scale > 0:
            raise ConfigError(f"camera: depth_scale must be > 0, got {self.depth_scale}")
        if not self.frame_rate_hz >= 0:
            raise ConfigError(f"camera: frame_rate_hz must be >= 0, got {self.frame_rate_hz}")


@dataclass(frozen=True)
class RealCellConfig:
    namespaces: dict[str, str]  # arm -> the driver's namespace (e.g. puppet_left)
    arm_group: str
    gripper_joint: str
    joints: tuple[str, ...]  # the driver's names of the six arm joints, in the cell's order
    finger_joint: str
    gripper: GripperCalibration
    camera: CameraTopics
    labels_topic: str
    pair_tolerance_s: float

    def topic(self, arm: str, name: str) -> str:
        """An arm driver's topic, e.g. topic('left', 'commands/joint_group')."""
        return f"/{self.namespaces[arm].strip('/')}/{name}"


def _number(section: dict[str, Any], key: str, where: str) -> float:
    value = require(section, key, where)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{where}: '{key}' must be a number, got {value!r}")
    return float(value)


def _name(section: dict[str, Any], key: str, where: str) -> str:
    value = require(section, key, where)
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{where}: '{key}' must be a non-empty string, got {value!r}")
    return value


def load_real_cell_config(name: str = "real_cell.yaml") -> RealCellConfig:
    """The real cell's conventions from a YAML under config/ (ConfigError naming what is wrong)."""
    raw = checked_keys(
        load_yaml(name), {"arms", "driver", "gripper", "camera", "segmentation"}, name, "sections"
    )
    arms = checked_keys(require(raw, "arms", name), set(ARMS), f"{name}: arms", "arms")
    namespaces = {arm: _name(arms, arm, f"{name}: arms") for arm in ARMS}
    where = f"{name}: driver"
    driver = checked_keys(
        require(raw, "driver", name),
        {"arm_group", "gripper_joint", "joints", "finger_joint"},
        where,
        "driver names",
    )
    joints = require(driver, "joints", where)
    if (
        not isinstance(joints, list)
        or len(joints) != ARM_DOF
        or not all(isinstance(j, str) and j for j in joints)
    ):
        raise ConfigError(f"{where}: 'joints' must be {ARM_DOF} joint names, got {joints!r}")
    where_g = f"{name}: gripper"
    gripper_keys = ("finger_closed", "finger_open", "motor_closed", "motor_open")
    gripper = checked_keys(require(raw, "gripper", name), set(gripper_keys), where_g, "ends")
    where_c = f"{name}: camera"
    topics = ("depth", "depth_info", "color", "color_info")
    camera = checked_keys(
        require(raw, "camera", name),
        {*topics, "depth_scale", "frame_rate_hz"},
        where_c,
        "camera topics",
    )
    where_s = f"{name}: segmentation"
    segmentation = checked_keys(
        require(raw, "segmentation", name), {"labels", "pair_tolerance_s"}, where_s, "settings"
    )
    tolerance = _number(segmentation, "pair_tolerance_s", where_s)
    if not tolerance >= 0:
        raise ConfigError(f"{where_s}: pair_tolerance_s must be >= 0, got {tolerance}")
    return RealCellConfig(
        namespaces=namespaces,
        arm_group=_name(driver, "arm_group", where),
        gripper_joint=_name(driver, "gripper_joint", where),
        joints=tuple(joints),
        finger_joint=_name(driver, "finger_joint", where),
        gripper=GripperCalibration(**{k: _number(gripper, k, where_g) for k in gripper_keys}),
        camera=CameraTopics(
            **{k: _name(camera, k, where_c) for k in topics},
            depth_scale=_number(camera, "depth_scale", where_c),
            frame_rate_hz=_number(camera, "frame_rate_hz", where_c),
        ),
        labels_topic=_name(segmentation, "labels", where_s),
        pair_tolerance_s=tolerance,
    )


__all__ = ["CameraTopics", "GripperCalibration", "RealCellConfig", "load_real_cell_config"]
