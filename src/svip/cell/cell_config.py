"""The cell's configuration (config/cell.yaml) as typed, frozen dataclasses, with the objects
declared in config/objects.yaml (svip.cell.objects)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Any

from svip.action_layout import ARMS
from svip.cell.objects import ObjectRegistry, object_registry
from svip.config import ConfigError, config_loader, load_yaml, require


@dataclass(frozen=True)
class PadSpec:
    name: str
    x: float
    y: float
    half_x: float
    half_y: float
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class ContactNames:
    """The geoms the insertion reward looks at: the cell parts' from cell.yaml `contacts`, the
    peg's and the socket's (its `walls` and `pin` parts) from their declarations."""

    table: str
    peg: str
    pin: str
    socket: tuple[str, ...]
    left_finger: str
    right_finger: str


@dataclass(frozen=True)
class CellConfig:
    rate_hz: float
    physics_substeps: int
    timestep: float
    arm_prefix: dict[str, str]
    arm_joints: tuple[str, ...]
    finger_joints: tuple[str, str]
    start_arm: tuple[float, ...]
    start_fingers: tuple[float, float]
    velocity_limits: tuple[float, ...]
    limit_tolerance: float
    gripper_closed: float
    gripper_open: float
    centre_site: str
    centre_offset: tuple[float, float, float]
    objects: ObjectRegistry
    contacts: ContactNames
    pad_thickness: float
    pads: tuple[PadSpec, ...]

    @property
    def control_dt(self) -> float:
        return 1.0 / self.rate_hz

    def joint_name(self, arm: str, joint: str) -> str:
        return f"{self.arm_prefix[arm]}/{joint}"

    def site_name(self, arm: str) -> str:
        """The gripper-centre site of an arm."""
        return f"{self.arm_prefix[arm]}/{self.centre_site}"

    def gripper_body(self, arm: str) -> str:
        return f"{self.arm_prefix[arm]}/gripper_link"

    def base_body(self, arm: str) -> str:
        return self.arm_prefix[arm]


def _floats(values: Any, n: int, where: str) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if len(out) != n:
        raise ConfigError(f"{where}: expected {n} numbers, got {len(out)}")
    return out


def _pad(raw: dict[str, Any]) -> PadSpec:
    where = "cell.yaml pads.regions"
    return PadSpec(
        name=str(require(raw, "name", where)),
        x=float(require(raw, "x", where)),
        y=float(require(raw, "y", where)),
        half_x=float(require(raw, "half_x", where)),
        half_y=float(require(raw, "half_y", where)),
        rgba=_floats(raw.get("rgba", [0.2, 0.6, 0.2, 1.0]), 4, where),
    )


def parse_cell_config(raw: dict[str, Any], objects: ObjectRegistry) -> CellConfig:
    """Build a CellConfig from the mapping of cell.yaml and the declared objects; missing keys
    give a ConfigError."""
    w = "cell.yaml"
    control = require(raw, "control", w)
    arms = require(raw, "arms", w)
    start = require(raw, "start_pose", w)
    limits = require(raw, "limits", w)
    gripper = require(raw, "gripper", w)
    contacts = require(raw, "contacts", w)
    pads = require(raw, "pads", w)
    arm_joints = tuple(str(j) for j in require(raw, "arm_joints", w))
    return CellConfig(
        rate_hz=float(require(control, "rate_hz", f"{w} control")),
        physics_substeps=int(require(control, "physics_substeps", f"{w} control")),
        timestep=float(require(control, "timestep", f"{w} control")),
        arm_prefix={arm: str(require(arms, arm, f"{w} arms")) for arm in ARMS},
        arm_joints=arm_joints,
        finger_joints=tuple(str(j) for j in require(raw, "finger_joints", w)),  # type: ignore[arg-type]
        start_arm=_floats(require(start, "arm", w), len(arm_joints), f"{w} start_pose.arm"),
        start_fingers=_floats(require(start, "fingers", w), 2, f"{w} start_pose.fingers"),  # type: ignore[arg-type]
        velocity_limits=_floats(
            require(limits, "velocity", w), len(arm_joints), f"{w} limits.velocity"
        ),
        limit_tolerance=float(require(limits, "tolerance", f"{w} limits")),
        gripper_closed=float(require(gripper, "closed", f"{w} gripper")),
        gripper_open=float(require(gripper, "open", f"{w} gripper")),
        centre_site=str(require(gripper, "centre_site", f"{w} gripper")),
        centre_offset=_floats(require(gripper, "centre_offset", w), 3, f"{w} gripper"),  # type: ignore[arg-type]
        objects=objects,
        contacts=ContactNames(
            table=str(require(contacts, "table", f"{w} contacts")),
            peg=objects["peg"].only_geom(),
            pin=objects["socket"].only_geom("pin"),
            socket=objects["socket"].part("walls"),
            left_finger=str(require(contacts, "left_finger", f"{w} contacts")),
            right_finger=str(require(contacts, "right_finger", f"{w} contacts")),
        ),
        pad_thickness=float(require(pads, "thickness", f"{w} pads")),
        pads=tuple(_pad(p) for p in (pads.get("regions") or [])),
    )


@cache
@config_loader
def cell_config(name: str = "cell.yaml") -> CellConfig:
    """The cell configuration with the project's objects, loaded once per file name."""
    return parse_cell_config(load_yaml(name), object_registry())
