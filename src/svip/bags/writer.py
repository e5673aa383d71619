"""EpisodeWriter: records one episode as a rosbag2 bag (mcap storage), crash-safe.

The bag is written inside `<name>.part/` next to its final path and moved to the final path
only when it is complete, so an interrupted or crashed recording never leaves a folder that
looks like a finished bag.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from collections.abc import Mapping
from contextlib import suppress
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.rosbag2.errors import WriterError

from svip.bags import messages as m
from svip.bags.episode import GripperSample, ObjectSample
from svip.bags.imaging import Subsampling, depth_to_units
from svip.bags.layout import BAG_FORMAT, META_KEYS, PART_SUFFIX, TOPIC_TYPES
from svip.bags.ros_time import seconds_to_ns
from svip.bags.settings import RecordingConfig
from svip.bags.types import bag_typestore
from svip.files import fsync_tree

TIME_TOLERANCE_S = 1e-6


class RateGate:
    """Decides which instants to record at a fixed rate, on a drift-free schedule."""

    def __init__(self, rate_hz: float) -> None:
        self.period = math.inf if rate_hz == 0 else 1.0 / rate_hz
        self.next_due: float | None = None

    def due(self, t: float) -> bool:
        if math.isinf(self.period):
            return False
        return self.next_due is None or t >= self.next_due - TIME_TOLERANCE_S

    def mark(self, t: float) -> None:
        """Record that a sample was taken at t (t must be due)."""
        self.next_due = t if self.next_due is None else self.next_due
        while self.next_due <= t + TIME_TOLERANCE_S:
            self.next_due += self.period


def _vector(name: str, value: ArrayLike, length: int) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (length,):
        raise ValueError(f"{name}: expected {length} numbers, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: contains NaN or inf: {array}")
    return array


def _finite_number(name: str, value: float) -> float:
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    return number


def _rigid_transform(T: ArrayLike) -> np.ndarray:
    matrix = np.asarray(T, dtype=np.float64)
    if matrix.shape != (4, 4) or not np.all(np.isfinite(matrix)):
        raise ValueError(f"T_world_cam: expected a finite 4x4 matrix, got shape {matrix.shape}")
    rotation = matrix[:3, :3]
    if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6) or not np.allclose(
        matrix[3], (0, 0, 0, 1)
    ):
        raise ValueError(f"T_world_cam: not a rigid transform:\n{matrix}")
    return matrix


def _intrinsics(K: ArrayLike) -> np.ndarray:
    matrix = np.asarray(K, dtype=np.float64)
    if matrix.shape != (3, 3) or not np.all(np.isfinite(matrix)):
        raise ValueError(f"camera K: expected a finite 3x3 matrix, got shape {matrix.shape}")
    if matrix[0, 0] <= 0 or matrix[1, 1] <= 0 or not np.allclose(matrix[2], (0, 0, 1)):
        raise ValueError(f"camera K: not a pinhole intrinsic matrix:\n{matrix}")
    return matrix


class EpisodeWriter:
    """Write one episode to the rosbag2 folder `path` (which must not exist yet).

    Use as a context manager: leaving the block normally finishes the bag, leaving it by an
    exception removes everything written. `camera_due(t)` / `cloud_due(t)` say whether a
    camera frame / cloud is wanted at t, so the caller renders only those.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        setup: str,
        seed: int,
        camera_rate_hz: float | None = None,
        cloud_rate_hz: float | None = None,
        label_names: Mapping[int, str] | None = None,
        extra: Mapping[str, str] | None = None,
        config: RecordingConfig | None = None,
    ) -> None:
        base = config if config is not None else RecordingConfig.load()
        overrides: dict[str, Any] = {}
        if camera_rate_hz is not None:
            overrides["camera_rate_hz"] = float(camera_rate_hz)
        if cloud_rate_hz is not None:
            overrides["cloud_rate_hz"] = float(cloud_rate_hz)
        self.config = base.with_overrides(**overrides) if overrides else base
        self.path = Path(path)
        self.part_dir = self.path.with_name(self.path.name + PART_SUFFIX)
        self.setup = str(setup)
        self.seed = int(seed)
        self.success = False
        self.label_names = {int(k): str(v) for k, v in (label_names or {}).items()}
        self.extra = {str(k): str(v) for k, v in (extra or {}).items()}
        self.steps = 0
        self.camera_frames = 0
        self.clouds = 0
        self._store = bag_typestore()
        self._writer: Writer | None = None
        self._connections: dict[str, Any] = {}
        self._last_step_t = -math.inf
        self._camera_gate = RateGate(self.config.camera_rate_hz)
        self._cloud_gate = RateGate(self.config.cloud_rate_hz)
        self._camera_pose: np.ndarray | None = None

    # -- lifecycle -------------------------------------------------------------------------

    def open(self) -> EpisodeWriter:
        if self.path.exists():
            raise FileExistsError(f"{self.path}: exists already, not overwriting")
        if self.part_dir.exists():
            shutil.rmtree(self.part_dir)  # left over by a crashed recording of the same name
        self.part_dir.mkdir(parents=True)
        writer = Writer(
            self.part_dir / self.path.name, version=9, storage_plugin=StoragePlugin.MCAP
        )
        if self.config.compression == "zstd":
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        writer.open()
        self._writer = writer
        for key, msgtype in TOPIC_TYPES.items():
            self._connections[key] = writer.add_connection(
                self.config.topics[key], msgtype, typestore=self._store
            )
        return self

    def set_success(self, success: bool) -> None:
        """Record how the episode ended (stored in the bag's metadata on close)."""
        self.success = bool(success)

    def close(self) -> Path:
        """Finish the bag and move it to its final path; returns that path."""
        writer = self._require_open()
        if self.steps == 0:
            self.discard()
            raise ValueError(f"{self.path}: no steps were written, nothing recorded")
        for key, value in self._metadata().items():
            writer.set_custom_data(META_KEYS[key], value)
        writer.close()
        self._writer = None
        inner = self.part_dir / self.path.name
        fsync_tree(inner)
        os.rename(inner, self.path)
        self.part_dir.rmdir()
        return self.path

    def discard(self) -> None:
        """Drop everything written so far; no bag is left behind."""
        writer, self._writer = self._writer, None
        if writer is not None:
            with suppress(WriterError, OSError):  # the folder is removed below in any case
                writer.abort()
        shutil.rmtree(self.part_dir, ignore_errors=True)

    def __enter__(self) -> EpisodeWriter:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is not None:
            self.discard()
        elif self._writer is not None:
            self.close()

    # -- recording -------------------------------------------------------------------------

    def write_step(
        self,
        t: float,
        qpos: ArrayLike,
        command: ArrayLike,
        objects: Mapping[str, ArrayLike | ObjectSample],
        grippers: Mapping[str, GripperSample],
        reward: float,
        qvel: ArrayLike | None = None,
    ) -> None:
        """One control step at time t (seconds, strictly increasing): /clock, /joint_states,
        the command, objects (a centre p_O or an ObjectSample with its box; objects not seen
        are left out), gripper centres p_H and openings, and the reward."""
        self._require_open()
        t = float(t)
        if not t > self._last_step_t:
            raise ValueError(f"step time {t} is not after the previous step ({self._last_step_t})")
        n = self.config.num_joints
        qpos_v = _vector("qpos", qpos, n)
        command_v = _vector("command", command, n)
        qvel_v = None if qvel is None else _vector("qvel", qvel, n)
        centres = {str(k): self._object(str(k), v) for k, v in objects.items()}
        samples = {str(k): self._gripper(k, v) for k, v in grippers.items()}
        reward_v = _finite_number("reward", reward)
        ns = seconds_to_ns(t)
        world = self.config.world_frame
        s = self._store
        self._write("clock", ns, m.clock_msg(s, ns))
        names = self.config.joint_names
        self._write("joint_states", ns, m.joint_state_msg(s, ns, names, qpos_v, qvel_v))
        self._write("command", ns, m.command_msg(s, command_v))
        self._write("objects", ns, m.detected_objects_msg(s, ns, world, centres))
        self._write("grippers", ns, m.gripper_states_msg(s, ns, world, samples))
        self._write("reward", ns, m.float64_msg(s, reward_v))
        self._last_step_t = t
        self.steps += 1

    def camera_due(self, t: float) -> bool:
        """Whether a camera frame at time t would be recorded (camera rate schedule)."""
        return self._camera_gate.due(float(t))

    def write_camera(
        self,
        t: float,
        depth_m: ArrayLike,
        labels: ArrayLike,
        K: ArrayLike,
        T_world_cam: ArrayLike,
    ) -> bool:
        """Record a top-camera frame if one is due at t; returns whether it was recorded.

        depth_m: (H, W) metres (NaN/inf/<= 0: missing); labels: (H, W) integers >= 0;
        K: intrinsics of that (H, W) frame; T_world_cam: the camera pose (fixed for the
        episode). H and W must be multiples of the configured recorded size.
        """
        self._require_open()
        t = float(t)
        if not self.camera_due(t):
            return False
        depth = np.asarray(depth_m, dtype=np.float64)
        label_frame = np.asarray(labels)
        if depth.ndim != 2 or label_frame.shape != depth.shape:
            raise ValueError(
                f"camera frame: depth {depth.shape} and labels {label_frame.shape} must be the "
                "same (H, W)"
            )
        cfg = self.config
        sub = Subsampling.between(depth.shape, (cfg.height, cfg.width))
        K_rec = sub.intrinsics(_intrinsics(K))
        pose = self._fixed_camera_pose(T_world_cam)
        units = depth_to_units(sub.apply(depth), cfg.depth_scale)
        label_img = self._label_image(sub.apply(label_frame))
        ns = seconds_to_ns(t)
        s, cam = self._store, cfg.camera_frame
        if self.camera_frames == 0:
            tf = m.transform_msg(s, ns, cfg.world_frame, cam, pose)
            self._write("tf_static", ns, tf)
        self._write("depth", ns, m.image_msg(s, ns, cam, units, "16UC1"))
        self._write("labels", ns, m.image_msg(s, ns, cam, label_img, cfg.label_encoding))
        self._write("camera_info", ns, m.camera_info_msg(s, ns, cam, K_rec, cfg.height, cfg.width))
        self._camera_gate.mark(t)
        self.camera_frames += 1
        return True

    def cloud_due(self, t: float) -> bool:
        """Whether a segmented cloud at time t would be recorded (cloud rate schedule)."""
        return self._cloud_gate.due(float(t))

    def write_cloud(self, t: float, points: ArrayLike, labels: ArrayLike) -> bool:
        """Record a world-frame segmented cloud if one is due at t; returns whether it was.

        points: (N, 3) metres; labels: (N,) integers >= 0.
        """
        self._require_open()
        t = float(t)
        if not self.cloud_due(t):
            return False
        xyz = np.asarray(points, dtype=np.float64)
        point_labels = np.asarray(labels)
        if xyz.ndim != 2 or xyz.shape[1] != 3 or point_labels.shape != (len(xyz),):
            raise ValueError(
                f"cloud: points {xyz.shape} must be (N, 3), labels {point_labels.shape} (N,)"
            )
        if not np.all(np.isfinite(xyz)):
            raise ValueError("cloud: points contain NaN or inf")
        self._check_labels("cloud labels", point_labels, 2**32 - 1)
        ns = seconds_to_ns(t)
        msg = m.cloud_msg(self._store, ns, self.config.world_frame, xyz, point_labels)
        self._write("cloud", ns, msg)
        self._cloud_gate.mark(t)
        self.clouds += 1
        return True

    # -- helpers ---------------------------------------------------------------------------

    def _require_open(self) -> Writer:
        if self._writer is None:
            raise RuntimeError(f"{self.path}: the episode writer is not open")
        return self._writer

    def _write(self, key: str, ns: int, msg: object) -> None:
        data = self._store.serialize_cdr(msg, TOPIC_TYPES[key])
        self._require_open().write(self._connections[key], ns, data)

    @staticmethod
    def _object(name: str, value: ArrayLike | ObjectSample) -> ObjectSample:
        sample = value if isinstance(value, ObjectSample) else ObjectSample(np.asarray(value))
        position = _vector(f"object {name!r} position", sample.position, 3)
        extents = sample.half_extents
        if extents is not None:
            extents = _vector(f"object {name!r} half_extents", extents, 3)
        yaw = None if sample.yaw is None else _finite_number(f"object {name!r} yaw", sample.yaw)
        if int(sample.num_points) < 0:
            raise ValueError(f"object {name!r}: num_points must be >= 0, got {sample.num_points}")
        return ObjectSample(position, extents, yaw, int(sample.num_points))

    def _gripper(self, name: str, sample: GripperSample) -> GripperSample:
        if not isinstance(sample, GripperSample):
            raise ValueError(f"gripper {name!r}: expected a GripperSample, got {type(sample)}")
        position = _vector(f"gripper {name!r} position", sample.position, 3)
        return GripperSample(position, _finite_number(f"gripper {name!r} opening", sample.opening))

    def _fixed_camera_pose(self, T_world_cam: ArrayLike) -> np.ndarray:
        pose = _rigid_transform(T_world_cam)
        if self._camera_pose is None:
            self._camera_pose = pose
        elif not np.allclose(pose, self._camera_pose, atol=1e-9):
            raise ValueError(
                "T_world_cam changed during the episode; the recorded top camera must be fixed"
            )
        return pose

    def _label_image(self, labels: np.ndarray) -> np.ndarray:
        self._check_labels("segmentation labels", labels, self.config.max_label)
        return labels.astype(np.uint8 if self.config.label_encoding == "mono8" else np.uint16)

    @staticmethod
    def _check_labels(name: str, labels: np.ndarray, max_label: int) -> None:
        if not np.issubdtype(labels.dtype, np.integer):
            raise ValueError(f"{name}: expected integers, got {labels.dtype}")
        if labels.size and (labels.min() < 0 or labels.max() > max_label):
            raise ValueError(
                f"{name}: values must lie in 0..{max_label}, got {labels.min()}..{labels.max()}"
            )

    def _metadata(self) -> dict[str, str]:
        return {
            "format": BAG_FORMAT,
            "setup": self.setup,
            "seed": str(self.seed),
            "success": "true" if self.success else "false",
            "steps": str(self.steps),
            "depth_scale": repr(self.config.depth_scale),
            "label_names": json.dumps({str(k): v for k, v in sorted(self.label_names.items())}),
            "extra": json.dumps(self.extra, sort_keys=True),
            "topics": json.dumps({k: self.config.topics[k] for k in TOPIC_TYPES}),
        }
