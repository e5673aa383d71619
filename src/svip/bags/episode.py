"""One demonstration episode as arrays: what a bag holds, independent of the simulator."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _check_shape(name: str, array: np.ndarray, shape: tuple[int | None, ...]) -> None:
    """A ValueError naming `name` unless `array` has `shape` (None matches any size)."""
    ok = array.ndim == len(shape) and all(
        want is None or have == want for have, want in zip(array.shape, shape, strict=True)
    )
    if not ok:
        wanted = tuple("any" if s is None else s for s in shape)
        raise ValueError(f"{name}: expected shape {wanted}, got {array.shape}")


@dataclass(frozen=True)
class GripperSample:
    """A gripper as perception sees it at one step: its centre p_H and its opening (0..1)."""

    position: np.ndarray
    opening: float


@dataclass(frozen=True)
class ObjectSample:
    """An object as perception sees it at one step: its centre p_O and, if known, its box
    (half-extents along its principal axis, its normal in xy and z; yaw of the principal axis)."""

    position: np.ndarray
    half_extents: np.ndarray | None = None
    yaw: float | None = None
    num_points: int = 0


@dataclass(frozen=True)
class EpisodeMeta:
    """What identifies an episode and how it ended."""

    setup: str
    seed: int
    success: bool
    extra: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class EpisodeStep:
    """One control step of an episode."""

    t: float
    qpos: np.ndarray
    command: np.ndarray
    objects: dict[str, np.ndarray]
    grippers: dict[str, GripperSample]
    reward: float


@dataclass(frozen=True)
class CameraFrames:
    """The top camera's recorded frames: 16-bit depth and segmentation labels, one pose.

    `depth` holds depth units (metres = units * depth_scale, 0 = missing); `K` is the
    intrinsic matrix at the recorded resolution; `T_world_cam` maps camera-frame points to
    the world frame.
    """

    times: np.ndarray
    depth: np.ndarray
    labels: np.ndarray
    K: np.ndarray
    T_world_cam: np.ndarray
    depth_scale: float
    label_names: dict[int, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.times)
        _check_shape("camera times", self.times, (n,))
        _check_shape("depth frames", self.depth, (n, None, None))
        _check_shape("label frames", self.labels, self.depth.shape)
        _check_shape("camera K", self.K, (3, 3))
        _check_shape("T_world_cam", self.T_world_cam, (4, 4))
        if self.depth.dtype != np.uint16:
            raise ValueError(f"depth frames: expected uint16, got {self.depth.dtype}")

    @property
    def num_frames(self) -> int:
        return len(self.times)

    def depth_m(self, index: int) -> np.ndarray:
        """Frame `index` in metres (float32), NaN where the depth is missing."""
        frame = self.depth[index].astype(np.float32) * np.float32(self.depth_scale)
        frame[self.depth[index] == 0] = np.nan
        return frame

    def index_at(self, t: float) -> int:
        """Index of the latest frame taken at or before time t."""
        index = int(np.searchsorted(self.times, t + 1e-9, side="right")) - 1
        if index < 0:
            raise ValueError(f"no camera frame at or before t={t} (first at {self.times[0]})")
        return index


@dataclass(frozen=True)
class CloudFrames:
    """Segmented point clouds (world frame) with one integer label per point."""

    times: np.ndarray
    points: tuple[np.ndarray, ...]
    labels: tuple[np.ndarray, ...]

    def __post_init__(self) -> None:
        if not len(self.times) == len(self.points) == len(self.labels):
            raise ValueError(
                f"clouds: {len(self.times)} times, {len(self.points)} point sets and "
                f"{len(self.labels)} label sets"
            )
        for i, (points, labels) in enumerate(zip(self.points, self.labels, strict=True)):
            _check_shape(f"cloud {i} points", points, (None, 3))
            _check_shape(f"cloud {i} labels", labels, (len(points),))

    @property
    def num_frames(self) -> int:
        return len(self.times)


@dataclass(frozen=True)
class Episode:
    """A recorded episode: per-step arrays of T steps, plus camera frames and clouds.

    Objects and grippers are keyed by name; a position (and a gripper's opening) is NaN at
    steps where perception did not see it. Object boxes (half-extents, yaw) are NaN where
    not seen or not given.
    """

    meta: EpisodeMeta
    joint_names: tuple[str, ...]
    times: np.ndarray
    qpos: np.ndarray
    commands: np.ndarray
    reward: np.ndarray
    objects: dict[str, np.ndarray]
    grippers: dict[str, np.ndarray]
    gripper_openings: dict[str, np.ndarray]
    object_half_extents: dict[str, np.ndarray] = field(default_factory=dict)
    object_yaw: dict[str, np.ndarray] = field(default_factory=dict)
    qvel: np.ndarray | None = None
    camera: CameraFrames | None = None
    clouds: CloudFrames | None = None

    def __post_init__(self) -> None:
        n, j = len(self.times), len(self.joint_names)
        _check_shape("times", self.times, (n,))
        _check_shape("qpos", self.qpos, (n, j))
        _check_shape("commands", self.commands, (n, j))
        _check_shape("reward", self.reward, (n,))
        if self.qvel is not None:
            _check_shape("qvel", self.qvel, (n, j))
        for name, positions in self.objects.items():
            _check_shape(f"object {name!r}", positions, (n, 3))
        if extra := (set(self.object_half_extents) | set(self.object_yaw)) - set(self.objects):
            raise ValueError(f"object boxes for objects without positions: {sorted(extra)}")
        for name, extents in self.object_half_extents.items():
            _check_shape(f"object {name!r} half-extents", extents, (n, 3))
        for name, yaw in self.object_yaw.items():
            _check_shape(f"object {name!r} yaw", yaw, (n,))
        if set(self.grippers) != set(self.gripper_openings):
            raise ValueError(
                f"gripper names differ: {sorted(self.grippers)} vs {sorted(self.gripper_openings)}"
            )
        for name, positions in self.grippers.items():
            _check_shape(f"gripper {name!r}", positions, (n, 3))
            _check_shape(f"gripper {name!r} opening", self.gripper_openings[name], (n,))

    @property
    def num_steps(self) -> int:
        return len(self.times)

    def step(self, index: int) -> EpisodeStep:
        """The data of step `index`; objects and grippers not seen at that step are left out."""
        objects = {
            name: positions[index]
            for name, positions in self.objects.items()
            if np.all(np.isfinite(positions[index]))
        }
        grippers = {
            name: GripperSample(positions[index], float(self.gripper_openings[name][index]))
            for name, positions in self.grippers.items()
            if np.all(np.isfinite(positions[index]))
        }
        return EpisodeStep(
            t=float(self.times[index]),
            qpos=self.qpos[index],
            command=self.commands[index],
            objects=objects,
            grippers=grippers,
            reward=float(self.reward[index]),
        )
