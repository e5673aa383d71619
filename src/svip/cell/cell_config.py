"""The cell's configuration (config/cell.yaml) as typed, frozen dataclasses."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Any

from svip.action_layout import ARMS
from svip.config import ConfigError, load_yaml, require


@dataclass(frozen=True)
class ObjectSpec:
    """A free object of the scene: its MJCF body, joint, geoms and resting height."""

    name: str
    body: str
    joint: str
    geoms: tuple[str, ...]
    rest_z: float
    footprint_half: tuple[float, float]


@dataclass(frozen=True)
class PoleSpec:
    body: str
    joint: str
    geom: str
    radius: float
    half_height: float
    mass: float
    com_z: float
    friction: tuple[float, float, float]
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class PadSpec:
    name: str
    x: float
    y: float
    half_x: float
    half_y: float
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class BinSpec:
    x: float
    y: float
    half_x: float
    half_y: float
    height: float
    wall: float
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class ContactNames:
    table: str
    peg: str
    pin: str
    socket: tuple[str, ...]
    left_finger: str
    right_finger: str


@dataclass(frozen=True)
class CellConfig:
    mjcf: str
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
    objects: dict[str, ObjectSpec]
    contacts: ContactNames
    pole: PoleSpec
    pad_thickness: float
    pads: tuple[PadSpec, ...]
    bin: BinSpec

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


def _object(name: str, raw: dict[str, Any]) -> ObjectSpec:
    where = f"cell.yaml objects.{name}"
    return ObjectSpec(
        name=name,
        body=str(require(raw, "body", where)),
        joint=str(require(raw, "joint", where)),
        geoms=tuple(str(g) for g in require(raw, "geoms", where)),
        rest_z=float(require(raw, "rest_z", where)),
        footprint_half=_floats(require(raw, "footprint_half", where), 2, where),
    )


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


def parse_cell_config(raw: dict[str, Any]) -> CellConfig:
    """Build a CellConfig from the mapping of cell.yaml; missing keys give a ConfigError."""
    w = "cell.yaml"
    control = require(raw, "control", w)
    arms = require(raw, "arms", w)
    start = require(raw, "start_pose", w)
    limits = require(raw, "limits", w)
    gripper = require(raw, "gripper", w)
    contacts = require(raw, "contacts", w)
    pole = require(raw, "pole", w)
    pads = require(raw, "pads", w)
    bin_ = require(raw, "bin", w)
    arm_joints = tuple(str(j) for j in require(raw, "arm_joints", w))
    return CellConfig(
        mjcf=str(require(raw, "mjcf", w)),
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
        objects={n: _object(n, o) for n, o in require(raw, "objects", w).items()},
        contacts=ContactNames(
            table=str(contacts["table"]),
            peg=str(contacts["peg"]),
            pin=str(contacts["pin"]),
            socket=tuple(str(g) for g in contacts["socket"]),
            left_finger=str(contacts["left_finger"]),
            right_finger=str(contacts["right_finger"]),
        ),
        pole=PoleSpec(
            body=str(pole["body"]),
            joint=str(pole["joint"]),
            geom=str(pole["geom"]),
            radius=float(pole["radius"]),
            half_height=float(pole["half_height"]),
            mass=float(pole["mass"]),
            com_z=float(pole["com_z"]),
            friction=_floats(pole["friction"], 3, f"{w} pole.friction"),  # type: ignore[arg-type]
            rgba=_floats(pole["rgba"], 4, f"{w} pole.rgba"),  # type: ignore[arg-type]
        ),
        pad_thickness=float(require(pads, "thickness", f"{w} pads")),
        pads=tuple(_pad(p) for p in (pads.get("regions") or [])),
        bin=BinSpec(
            x=float(bin_["x"]),
            y=float(bin_["y"]),
            half_x=float(bin_["half_x"]),
            half_y=float(bin_["half_y"]),
            height=float(bin_["height"]),
            wall=float(bin_["wall"]),
            rgba=_floats(bin_["rgba"], 4, f"{w} bin.rgba"),  # type: ignore[arg-type]
        ),
    )


@cache
def cell_config(name: str = "cell.yaml") -> CellConfig:
    """The cell configuration, loaded once per file name."""
    return parse_cell_config(load_yaml(name))
