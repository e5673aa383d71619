"""What the 3D view draws, from plain data: the cloud coloured by label, the perceived objects'
boxes and frames, the gripper centres, and the planned paths of the gripper centres."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from svip.bags.episode import ObjectSample
from svip.cell.kinematics import arm_kinematics
from svip.cell.objects import ObjectRegistry
from svip.control.trajectory import JointTrajectory
from svip.perception.labels import label_names

# A box whose extents perception did not give is drawn as a cube of this half size (m).
UNKNOWN_HALF_EXTENT = 0.01


class LabelPalette:
    """Offers the colour of each point label: the configured colour of its name (the cell parts
    and the declared objects), else `other`."""

    def __init__(
        self,
        colours: dict[str, tuple[int, int, int]],
        other: tuple[int, int, int],
        objects: ObjectRegistry,
    ) -> None:
        self.names = label_names(objects)
        unknown = sorted(set(colours) - set(self.names.values()))
        if unknown:
            raise ValueError(
                f"label colours for unknown labels {unknown} "
                f"(labels: {', '.join(self.names.values())})"
            )
        size = max(self.names) + 1
        self.table = np.tile(np.array(other, dtype=np.uint8), (size, 1))
        for label, name in self.names.items():
            if name in colours:
                self.table[label] = colours[name]
        self.other = np.array(other, dtype=np.uint8)

    def colour(self, name: str) -> tuple[int, int, int]:
        """The colour of a label by its name (an object's, a cell part's)."""
        for label, known in self.names.items():
            if known == name:
                return tuple(int(c) for c in self.table[label])  # type: ignore[return-value]
        return tuple(int(c) for c in self.other)  # type: ignore[return-value]

    def colours(self, labels: np.ndarray) -> np.ndarray:
        """(N, 3) uint8 colours of (N,) integer labels."""
        labels = np.asarray(labels).astype(np.int64).reshape(-1)
        out = np.empty((len(labels), 3), dtype=np.uint8)
        known = (labels >= 0) & (labels < len(self.table))
        out[known] = self.table[labels[known]]
        out[~known] = self.other
        return out


def thinned_cloud(
    points: np.ndarray, labels: np.ndarray, max_points: int
) -> tuple[np.ndarray, np.ndarray]:
    """At most `max_points` of a labelled cloud, every k-th point (the same points each time
    for the same cloud, so the view does not flicker): (points float32, labels)."""
    points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    labels = np.asarray(labels).reshape(-1)
    if len(points) != len(labels):
        raise ValueError(f"cloud: {len(points)} points but {len(labels)} labels")
    keep = np.isfinite(points).all(axis=1)
    points, labels = points[keep], labels[keep]
    if len(points) > max_points:
        step = math.ceil(len(points) / max_points)
        points, labels = points[::step], labels[::step]
    return points, labels


@dataclass(frozen=True)
class BoxView:
    """A perceived object's box: centre (m), full dimensions (m) along its principal axis,
    across it and up, and its yaw as a quaternion (w, x, y, z)."""

    name: str
    centre: np.ndarray
    dimensions: np.ndarray
    quaternion: np.ndarray

    @classmethod
    def of(cls, name: str, sample: ObjectSample) -> BoxView:
        half = sample.half_extents
        if half is None:
            half = np.full(3, UNKNOWN_HALF_EXTENT)
        yaw = 0.0 if sample.yaw is None else float(sample.yaw)
        quat = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
        return cls(name, np.asarray(sample.position, float), 2.0 * np.asarray(half, float), quat)

    def same_pose(self, other: BoxView, tolerance: float) -> bool:
        """Whether `other` lies where this box does: centres within `tolerance` (m) in each
        axis, quaternions within it in each component (about 0.1 deg for 1 mm)."""
        return bool(
            np.abs(self.centre - other.centre).max() <= tolerance
            and np.abs(self.quaternion - other.quaternion).max() <= tolerance
        )


def gripper_path(arm: str, trajectory: JointTrajectory) -> np.ndarray:
    """(K, 3) world positions of the gripper centre along a trajectory's waypoints (its first
    six numbers are the arm's joints), by forward kinematics."""
    kin = arm_kinematics(arm)
    return np.array([kin.fk(q[:6]).position for q in trajectory.positions])


def path_segments(path: np.ndarray) -> np.ndarray:
    """(K-1, 2, 3) line segments between consecutive points of a (K, 3) path."""
    path = np.asarray(path, dtype=np.float32).reshape(-1, 3)
    if len(path) < 2:
        return np.zeros((0, 2, 3), dtype=np.float32)
    return np.stack([path[:-1], path[1:]], axis=1)


@dataclass(frozen=True)
class PlannedStep:
    """A plan step as the view draws it: its label, whether a learned policy runs it, and the
    planned gripper-centre path of each arm it moves ((arm, (K, 3)) pairs)."""

    label: str
    learned: bool
    paths: tuple[tuple[str, np.ndarray], ...] = ()


def skill_starts(steps: list[PlannedStep]) -> list[tuple[str, np.ndarray]]:
    """(name, gripper centre) where each arm is to be when a learned skill starts: the end of
    that arm's last planned path before the skill, i.e. the switching condition q_pre the
    planner sampled for it."""
    out = []
    ends: dict[str, np.ndarray] = {}
    for step in steps:
        if step.learned:
            out += [(f"{step.label} start ({arm})", end) for arm, end in sorted(ends.items())]
            ends = {}
            continue
        for arm, path in step.paths:
            if len(path):
                ends[arm] = np.asarray(path[-1], dtype=float)
    return out
