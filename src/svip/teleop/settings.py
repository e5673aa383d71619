"""Teleoperation settings (config/teleop.yaml), typed and checked once where teleoperation
starts."""

from __future__ import annotations

import math
from dataclasses import dataclass

from svip.config import ConfigError, checked_keys, load_yaml, require
from svip.teleop.keys import KeyMap

CONFIG_NAME = "teleop.yaml"
_NUMBERS = ("step_m", "fine_step_m", "step_deg", "fine_step_deg", "max_joint_jump_rad")
_TICKS = ("ticks_per_press", "max_ticks", "gripper_ticks", "wait_ticks")


@dataclass(frozen=True)
class TeleopSettings:
    """Step sizes (m, rad), ticks per press, the IK jump refused, and the key map."""

    step_m: float
    fine_step_m: float
    step_rad: float
    fine_step_rad: float
    ticks_per_press: int
    max_ticks: int
    max_joint_jump_rad: float
    gripper_ticks: int
    wait_ticks: int
    settle_ticks: int
    keys: KeyMap

    @classmethod
    def load(cls, name: str = CONFIG_NAME) -> TeleopSettings:
        raw = checked_keys(
            load_yaml(name), {*_NUMBERS, *_TICKS, "settle_ticks", "keys"}, name, "key"
        )
        numbers = {k: float(require(raw, k, name)) for k in _NUMBERS}
        ticks = {k: int(require(raw, k, name)) for k in _TICKS}
        for key, value in (*numbers.items(), *ticks.items()):
            if not value > 0:
                raise ConfigError(f"{name}: {key} must be > 0, got {value}")
        settle = int(require(raw, "settle_ticks", name))
        if settle < 0:
            raise ConfigError(f"{name}: settle_ticks must be >= 0, got {settle}")
        if ticks["max_ticks"] < ticks["ticks_per_press"]:
            raise ConfigError(f"{name}: max_ticks must be >= ticks_per_press")
        return cls(
            step_m=numbers["step_m"],
            fine_step_m=numbers["fine_step_m"],
            step_rad=math.radians(numbers["step_deg"]),
            fine_step_rad=math.radians(numbers["fine_step_deg"]),
            ticks_per_press=ticks["ticks_per_press"],
            max_ticks=ticks["max_ticks"],
            max_joint_jump_rad=numbers["max_joint_jump_rad"],
            gripper_ticks=ticks["gripper_ticks"],
            wait_ticks=ticks["wait_ticks"],
            settle_ticks=settle,
            keys=KeyMap(require(raw, "keys", name), f"{name} keys"),
        )
