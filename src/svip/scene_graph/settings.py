"""config/scene_graph.yaml as typed, frozen dataclasses."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from svip.config import ConfigError, config_loader, load_yaml, require

CONFIG_NAME = "scene_graph.yaml"


@dataclass(frozen=True)
class Region:
    """A named support region: an axis-aligned rectangle at height z (its surface), or a bin."""

    name: str
    x: float
    y: float
    z: float
    half_x: float
    half_y: float
    container: bool = False

    def __post_init__(self) -> None:
        values = (self.x, self.y, self.z, self.half_x, self.half_y)
        if not all(np.isfinite(v) for v in values):
            raise ValueError(f"region '{self.name}': coordinates must be finite, got {values}")
        if self.half_x <= 0 or self.half_y <= 0:
            raise ValueError(f"region '{self.name}': half extents must be positive")

    @property
    def centre(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z])

    def contains_xy(self, point: np.ndarray, margin: float = 0.0) -> bool:
        """Whether a point's (x, y) lies inside the rectangle grown by `margin`."""
        return bool(
            abs(point[0] - self.x) <= self.half_x + margin
            and abs(point[1] - self.y) <= self.half_y + margin
        )

    @classmethod
    def parse(cls, text: str) -> Region:
        """NAME:X,Y,HALF_X,HALF_Y (metres, world frame) -> a region on the table surface."""
        name, _, numbers = text.partition(":")
        try:
            x, y, hx, hy = (float(v) for v in numbers.split(","))
        except ValueError:
            raise ValueError(f"region {text!r}: expected NAME:X,Y,HALF_X,HALF_Y") from None
        if not name:
            raise ValueError(f"region {text!r}: the region needs a name")
        return cls(name, x, y, 0.0, hx, hy)


@dataclass(frozen=True)
class GraspThresholds:
    close_on: float
    open_off: float
    distance_on_m: float
    distance_off_m: float
    # fingers closed below this opening hold nothing (closed past every object's width); 0: off
    empty_below: float = 0.0


@dataclass(frozen=True)
class RestThresholds:
    height_on_m: float
    height_off_m: float
    region_margin_m: float


@dataclass(frozen=True)
class ContactThresholds:
    distance_on_m: float
    distance_off_m: float
    box_points_per_m2: float


@dataclass(frozen=True)
class CoordinationParams:
    velocity_window_frames: int
    min_closing_speed_mps: float
    min_speed_mps: float
    min_cosine: float
    max_gap_frames: int
    min_frames: int


@dataclass(frozen=True)
class SegmentationParams:
    approach_radius_m: float
    coordination: CoordinationParams
    bimanual_names: tuple[str, ...]


@dataclass(frozen=True)
class DecisionVariableParams:
    trajectory_length: int
    frames_after_grasp: int
    cloud_points: int
    seed: int
    end_grasp_frames: int = 10


@dataclass(frozen=True)
class OperatorParams:
    same_position_m: float
    same_configuration_rad: float


@dataclass(frozen=True)
class SceneGraphConfig:
    arms: tuple[str, ...]
    arm_joints: int
    table_name: str
    table_height: float
    regions: tuple[Region, ...]
    dwell_frames: int
    grasp: GraspThresholds
    rest: RestThresholds
    contact: ContactThresholds
    segmentation: SegmentationParams
    decision_variables: DecisionVariableParams
    operators: OperatorParams

    @property
    def joints_per_arm(self) -> int:
        """Entries of Observation.joint_positions per arm: its joints and its gripper."""
        return self.arm_joints + 1

    def with_regions(self, regions: tuple[Region, ...]) -> SceneGraphConfig:
        """The same configuration with other named regions (the table is always there)."""
        from dataclasses import replace

        return replace(self, regions=tuple(regions))


def _section(raw: dict[str, Any], key: str) -> dict[str, Any]:
    value = require(raw, key, CONFIG_NAME)
    if not isinstance(value, dict):
        raise ConfigError(f"{CONFIG_NAME}: '{key}' must be a mapping")
    return value


def _floats(section: dict[str, Any], where: str, *keys: str) -> dict[str, float]:
    return {k: float(require(section, k, f"{CONFIG_NAME}: {where}")) for k in keys}


def _check_band(where: str, on: float, off: float, on_below: bool) -> None:
    """A hysteresis band must be a band: on strictly inside off."""
    if (on >= off) if on_below else (on <= off):
        raise ConfigError(f"{CONFIG_NAME}: {where}: the on threshold must lie inside the off one")


def _region(raw: dict[str, Any]) -> Region:
    where = f"{CONFIG_NAME}: regions"
    try:
        return Region(
            name=str(require(raw, "name", where)),
            x=float(require(raw, "x", where)),
            y=float(require(raw, "y", where)),
            z=float(raw.get("z", 0.0)),
            half_x=float(require(raw, "half_x", where)),
            half_y=float(require(raw, "half_y", where)),
            container=bool(raw.get("container", False)),
        )
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from exc


def parse_scene_graph_config(raw: dict[str, Any]) -> SceneGraphConfig:
    """Typed configuration from the YAML mapping; a ConfigError names what is wrong."""
    section = _section(raw, "grasp")
    try:
        empty = float(section.get("empty_below", 0.0))
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{CONFIG_NAME}: grasp: empty_below must be a number ({exc})") from exc
    grasp = GraspThresholds(
        **_floats(section, "grasp", "close_on", "open_off", "distance_on_m", "distance_off_m"),
        empty_below=empty,
    )
    if not 0.0 <= grasp.empty_below < grasp.close_on:
        raise ConfigError(
            f"{CONFIG_NAME}: grasp: empty_below must lie in [0, close_on), got {grasp.empty_below}"
        )
    _check_band("grasp opening", grasp.close_on, grasp.open_off, on_below=True)
    _check_band("grasp distance", grasp.distance_on_m, grasp.distance_off_m, on_below=True)
    rest = RestThresholds(
        **_floats(_section(raw, "rest"), "rest", "height_on_m", "height_off_m", "region_margin_m")
    )
    _check_band("rest height", rest.height_on_m, rest.height_off_m, on_below=True)
    contact = ContactThresholds(
        **_floats(
            _section(raw, "contact"),
            "contact",
            "distance_on_m",
            "distance_off_m",
            "box_points_per_m2",
        )
    )
    _check_band("contact distance", contact.distance_on_m, contact.distance_off_m, True)
    seg = _section(raw, "segmentation")
    coord = _section(seg, "coordination")
    coordination = CoordinationParams(
        velocity_window_frames=int(require(coord, "velocity_window_frames", "coordination")),
        max_gap_frames=int(require(coord, "max_gap_frames", "coordination")),
        min_frames=int(require(coord, "min_frames", "coordination")),
        **_floats(coord, "coordination", "min_closing_speed_mps", "min_speed_mps", "min_cosine"),
    )
    segmentation = SegmentationParams(
        approach_radius_m=float(require(seg, "approach_radius_m", "segmentation")),
        coordination=coordination,
        bimanual_names=tuple(str(n) for n in seg.get("bimanual_names", [])),
    )
    dv = _section(raw, "decision_variables")
    decision = DecisionVariableParams(
        **{
            k: int(require(dv, k, "decision_variables"))
            for k in ("trajectory_length", "frames_after_grasp", "cloud_points", "seed")
        },
        end_grasp_frames=int(dv.get("end_grasp_frames", 10)),
    )
    if decision.trajectory_length < 2 or decision.cloud_points < 1 or decision.end_grasp_frames < 1:
        raise ConfigError(
            f"{CONFIG_NAME}: trajectory_length >= 2, cloud_points >= 1 and end_grasp_frames >= 1 "
            "needed"
        )
    ops = OperatorParams(
        **_floats(
            _section(raw, "operators"), "operators", "same_position_m", "same_configuration_rad"
        )
    )
    arms = tuple(str(a) for a in require(raw, "arms", CONFIG_NAME))
    if len(arms) != 2 or len(set(arms)) != 2:
        raise ConfigError(f"{CONFIG_NAME}: 'arms' must name two different arms, got {arms}")
    dwell = int(require(raw, "dwell_frames", CONFIG_NAME))
    if dwell < 1:
        raise ConfigError(f"{CONFIG_NAME}: dwell_frames must be >= 1, got {dwell}")
    table = _section(raw, "table")
    return SceneGraphConfig(
        arms=arms,
        arm_joints=int(require(raw, "arm_joints", CONFIG_NAME)),
        table_name=str(require(table, "name", "table")),
        table_height=float(require(table, "height", "table")),
        regions=tuple(_region(r) for r in raw.get("regions") or []),
        dwell_frames=dwell,
        grasp=grasp,
        rest=rest,
        contact=contact,
        segmentation=segmentation,
        decision_variables=decision,
        operators=ops,
    )


@config_loader
def load_scene_graph_config(name: str = CONFIG_NAME) -> SceneGraphConfig:
    """config/scene_graph.yaml (or another file of the same layout)."""
    return parse_scene_graph_config(load_yaml(name))


def regions_from_cell(cell_cfg: Any, include_bin: bool = True) -> tuple[Region, ...]:
    """The cell's pads (and, when the scene has it, its bin) as regions.

    `cell_cfg` is a svip.cell.cell_config.CellConfig; only its `pads`, `pad_thickness` and
    `objects` (the bin's declaration: an open box the scene builder adds) are read, so this
    module does not import the simulator.
    """
    regions = [
        Region(p.name, p.x, p.y, cell_cfg.pad_thickness, p.half_x, p.half_y) for p in cell_cfg.pads
    ]
    return (*regions, *(fixture_regions(cell_cfg, ("bin",)) if include_bin else ()))


def fixture_regions(cell_cfg: Any, fixtures: tuple[str, ...]) -> tuple[Region, ...]:
    """The container regions of a task's fixtures (tasks.yaml `fixtures`): each an open box
    the scene builder adds where objects.yaml puts it, its inside (walls off) the region an
    object dropped in lies In. A fixture's pose is the cell's layout, known as a real cell's
    fixtures are, not perceived."""
    regions = []
    for name in fixtures:
        b = cell_cfg.objects[name]
        if b.added is None or b.added.wall is None:
            raise ValueError(
                f"objects.yaml {name}: a fixture's region needs the open box's added.wall"
            )
        (x, y), wall = b.added.position, b.added.wall
        half_x, half_y = b.shape.footprint_half
        regions.append(Region(name, x, y, wall, half_x - wall, half_y - wall, container=True))
    return tuple(regions)
