"""What the planner knows of the cell: the robot's joints and the objects as perceived (clouds,
centres, boxes). No simulator state: a PlanningScene is built from perception output only."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cache, cached_property

import numpy as np

from svip.action_layout import ACTION_SIZE, gripper_values
from svip.cell.kinematics import gripper_poses
from svip.collision import Shape, fit_box, fit_cylinder
from svip.scene_graph.builder import SceneGraphBuilder
from svip.scene_graph.graph import SceneGraph
from svip.scene_graph.observation import Observation

TABLE_Z = 0.0  # the table top (world = table frame)
# Perception stands a box on the table plane it measures, which the camera's calibration error
# puts a few millimetres off TABLE_Z (realistic: up to 3 mm and 0.3 deg, the plane measured
# 1-2 mm up); a box whose bottom lies this close to TABLE_Z was stood there.
STOOD_TOLERANCE_M = 0.01


@cache
def is_cylinder(name: str) -> bool:
    """Whether an object's collision shape is an upright cylinder (its declared shape in
    config/objects.yaml; an undeclared name is fitted with a box)."""
    from svip.cell.objects import CylinderShape, object_registry

    objects = object_registry()
    return name in objects and isinstance(objects[name].shape, CylinderShape)


@cache
def _support_snap() -> float:
    """An object whose lowest visible point is this close to the table rests on it (the
    perception setting of the same name)."""
    from svip.config import load_yaml

    return float(load_yaml("perception.yaml")["clouds"]["centre"]["support_snap_m"])


@cache
def _tilt_params():
    """How a resting object's lean is read (perception.yaml `clouds.tilt`)."""
    from svip.config import load_yaml
    from svip.perception.clouds import TiltParams

    return TiltParams.from_mapping(load_yaml("perception.yaml")["clouds"].get("tilt", {}) or {})


@cache
def _lean_readable(name: str) -> bool:
    """Whether an object's lean is read from its cloud: a graspable box of objects.yaml whose
    long half extent is clouds.tilt.min_elongation times the next or more (the peg, the
    socket; a cube has no axis to read)."""
    from svip.cell.objects import BoxShape, object_registry

    objects = object_registry()
    if name not in objects or not objects[name].graspable:
        return False
    shape = objects[name].shape
    if not isinstance(shape, BoxShape):
        return False
    h = shape.half_extents
    return h[0] >= _tilt_params().min_elongation * h[1]


def yaw_matrix(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def tilted_matrix(yaw: float, pitch: float, roll: float = 0.0) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll), as svip.cell.setups.ObjectPose turns a leaning object."""
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return yaw_matrix(yaw) @ ry @ rx


def pose_matrix(pose: np.ndarray) -> np.ndarray:
    """A 4x4 transform from an object pose value (x, y, z, yaw), or (x, y, z, yaw, pitch,
    roll) for a leaning object as perceived (PerceivedObject.pose; every placement the planner
    samples is upright, four numbers)."""
    T = np.eye(4)
    if len(pose) > 4:
        T[:3, :3] = tilted_matrix(float(pose[3]), float(pose[4]), float(pose[5]))
    else:
        T[:3, :3] = yaw_matrix(float(pose[3]))
    T[:3, 3] = pose[:3]
    return T


@dataclass(frozen=True)
class PerceivedObject:
    name: str
    cloud: np.ndarray  # (N, 3) world
    centre: np.ndarray  # (3,) p_O
    yaw: float
    half_extents: np.ndarray  # (3,)
    # The object's full height, measured while it rested on the table (None: never seen so).
    height: float | None = None
    # Perception gave no good measurement of it in this frame (svip.perception.clouds.
    # Perception.unmeasured: an earlier one stood in, or a fragment that cannot be of it)
    unmeasured: bool = False

    @property
    def resting(self) -> bool:
        """On the table: its lowest visible point is near the table plane."""
        return float(self.cloud[:, 2].min()) - TABLE_Z < _support_snap()

    @property
    def standing(self) -> bool:
        """Perception stood its box on the table: it judged that no gripper holds it (a tall
        pole, of which a camera above sees the top only)."""
        return abs(float(self.centre[2] - self.half_extents[2]) - TABLE_Z) < STOOD_TOLERANCE_M

    @property
    def top(self) -> float:
        return float(self.cloud[:, 2].max())

    def floor(self) -> float:
        """The bottom of the object, which a camera above cannot see: the table when it rests
        there; for a lifted object its top minus its known height; the table for one whose
        box perception stood there; else its lowest visible point less its narrowest
        horizontal extent."""
        if self.resting:
            return TABLE_Z
        if self.height is not None:
            return max(TABLE_Z, self.top - self.height)
        if self.standing:
            return TABLE_Z
        lowest = float(self.cloud[:, 2].min())
        return max(TABLE_Z, lowest - 2.0 * float(np.min(self.half_extents[:2])))

    @cached_property
    def pitch(self) -> float:
        """The lean of a resting elongated object (rad, about its frame's y: Ry(pitch) after
        Rz(yaw); negative: its x end raised), read from its cloud (clouds.lean_angle); 0 for one
        lying flat, held, or whose axis is not read (_lean_readable). A perceived frame kept
        upright around a leaning peg put the learned generator's grasps 15-50 deg off every
        demonstrated one in it, and no plan was found (tilted insertion, dev seeds 7000-7009)."""
        if not _lean_readable(self.name) or not self.resting:
            return 0.0
        from svip.perception.clouds import lean_angle

        return -lean_angle(self.cloud, self.yaw, _tilt_params())

    @property
    def pose(self) -> np.ndarray:
        """The object's frame as a pose value: (x, y, z, yaw), centre and principal-axis yaw;
        (x, y, z, yaw, pitch, 0) for one perceived leaning (`pitch`)."""
        if self.pitch:
            return np.array([*self.centre, self.yaw, self.pitch, 0.0])
        return np.array([*self.centre, self.yaw])

    def shape(self) -> Shape:
        """A collision shape fitted to the cloud (upright box, or cylinder for poles), down to
        the object's floor (a lifted object is not a column down to the table)."""
        floor = self.floor()
        if is_cylinder(self.name):
            return fit_cylinder(self.cloud, table_z=floor)
        return fit_box(self.cloud, table_z=floor)

    def local_shape(self) -> tuple[str, tuple[float, ...], np.ndarray, np.ndarray]:
        """The fitted shape in the object's own frame: (kind, size, position, rotation)."""
        shape = self.shape()
        T_inv = np.linalg.inv(pose_matrix(self.pose))
        position = T_inv[:3, :3] @ shape.position + T_inv[:3, 3]
        rotation = T_inv[:3, :3] @ shape.rotation
        return shape.kind, shape.size, position, rotation

    def shape_at(self, pose: np.ndarray) -> Shape:
        """The fitted shape moved with the object to another pose value."""
        kind, size, position, rotation = self.local_shape()
        T = pose_matrix(pose)
        return Shape(kind, size, T[:3, :3] @ position + T[:3, 3], T[:3, :3] @ rotation)

    def cloud_at(self, pose: np.ndarray) -> np.ndarray:
        """The cloud moved rigidly with the object from its perceived pose to `pose`."""
        T = pose_matrix(pose) @ np.linalg.inv(pose_matrix(self.pose))
        return self.cloud @ T[:3, :3].T + T[:3, 3]


@dataclass
class PlanningScene:
    """The robot's 14 joint positions and the perceived objects."""

    q: np.ndarray
    objects: dict[str, PerceivedObject]
    stamp: float = 0.0
    extra: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        q = np.asarray(self.q, dtype=np.float64)
        if q.shape != (ACTION_SIZE,) or not np.all(np.isfinite(q)):
            raise ValueError(
                f"scene: joint positions must be {ACTION_SIZE} finite numbers, got {q.shape}"
            )
        self.q = q

    @classmethod
    def from_perception(cls, perception, q: np.ndarray, min_points: int = 8) -> PlanningScene:
        """From svip.perception.clouds.Perception: every object seen with enough points."""
        objects = {}
        for name, centre in perception.object_centres.items():
            cloud = perception.object_clouds.get(name)
            if centre is None or cloud is None or len(cloud) < min_points:
                continue
            objects[name] = PerceivedObject(
                name,
                np.asarray(cloud, dtype=np.float64),
                np.asarray(centre, dtype=np.float64),
                float(perception.object_yaw.get(name) or 0.0),
                np.asarray(perception.object_half_extents[name], dtype=np.float64),
                unmeasured=name in getattr(perception, "unmeasured", ()),
            )
        return cls(q, objects, float(getattr(perception, "stamp", 0.0)))

    def heights(self) -> dict[str, float]:
        """The full height of every object standing on the table now: resting (its lowest
        visible point near the table), or in no gripper with its box standing on the table
        (perception's reading of a tall pole, of which a camera above sees the top only)."""
        held = {e.child for e in self.scene_graph().edges if e.predicate == "AtGrasp"}
        return {
            n: o.top - TABLE_Z
            for n, o in self.objects.items()
            if o.resting or (o.standing and n not in held)
        }

    def with_heights(self, known: dict[str, float]) -> PlanningScene:
        """This scene with objects' heights from earlier scenes (for lifted objects' shapes)."""
        objects = {n: replace(o, height=known.get(n, o.height)) for n, o in self.objects.items()}
        return replace(self, objects=objects)

    def observation(self, time: float | None = None) -> Observation:
        """The scene as one Observation for the scene graph builder (p_H by FK)."""
        poses = gripper_poses(self.q)
        return Observation(
            time=self.stamp if time is None else time,
            object_centres={n: o.centre for n, o in self.objects.items()},
            gripper_centres={a: p.position for a, p in poses.items()},
            gripper_openings=gripper_values(self.q),
            joint_positions=self.q,
            object_clouds={n: o.cloud for n, o in self.objects.items()},
            object_yaw={n: o.yaw for n, o in self.objects.items()},
            object_half_extents={n: o.half_extents for n, o in self.objects.items()},
            gripper_quats={a: p.quaternion for a, p in poses.items()},
        )

    def scene_graph(self, builder: SceneGraphBuilder | None = None) -> SceneGraph:
        """Gr(s) of this scene: a fresh builder sees the scene until its dwell has passed."""
        builder = builder or SceneGraphBuilder()
        graph = None
        for k in range(builder.config.dwell_frames + 1):
            graph = builder.update(self.observation(self.stamp + 0.02 * k))
        assert graph is not None
        return graph
