"""A depth camera in the MuJoCo scene: depth and label images, intrinsics and pose.

Conventions of a `Frame` (those of a RealSense and of ROS `sensor_msgs/Image` depth):
- `depth` is float32 metres along the optical axis (z-depth, not ray length); 0 = missing.
- `K` is the 3x3 pinhole matrix for pixel indices (u = column, v = row; pixel centres at integers).
- `T_world_cam` is the 4x4 pose of the optical frame in the world: x right, y down, z forward.
  A MuJoCo camera looks along its -z with y up, so the optical frame is the MuJoCo camera frame
  turned by pi about its x axis.

Rendering is off-screen through `mujoco.Renderer`; set MUJOCO_GL=egl where there is no display.
MuJoCo's renderer returns linear z-depth in metres (checked for mujoco 3.x/4.0 by
`test_perception.py`); the far clipping plane (model.vis.map.zfar * model.stat.extent), where
nothing was drawn, and anything beyond the camera's range become 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from svip.perception.labels import LabelPatterns, geom_label_table, labels_from_segmentation

# The optical frame seen from the MuJoCo camera frame: a half turn about x (y and z flip).
MUJOCO_CAM_TO_OPTICAL = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class CameraSettings:
    """Which camera to render and how: MJCF camera name, image size, usable depth range."""

    name: str
    width: int
    height: int
    max_range_m: float = 3.0
    # A capture of a scene whose geoms and camera moved no more than this (metres, and the
    # same number for the entries of their rotation matrices) since the last render gives
    # that render again, re-stamped: a still scene costs no rendering. 0: every capture renders.
    still_tolerance_m: float = 0.0

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(
                f"camera '{self.name}': image size must be positive, got {self.width}x{self.height}"
            )
        if not self.max_range_m > 0:
            raise ValueError(f"camera '{self.name}': max_range_m must be > 0")
        if not self.still_tolerance_m >= 0:
            raise ValueError(f"camera '{self.name}': still_tolerance_m must be >= 0")

    @classmethod
    def from_mapping(cls, mapping: dict[str, Any]) -> CameraSettings:
        try:
            return cls(
                name=str(mapping["name"]),
                width=int(mapping["width"]),
                height=int(mapping["height"]),
                max_range_m=float(mapping.get("max_range_m", 3.0)),
            )
        except KeyError as exc:
            raise ValueError(f"camera: missing key {exc}") from None


@dataclass(frozen=True, eq=False)
class Frame:
    """One depth frame with per-pixel labels, as a calibrated camera would deliver it."""

    depth: np.ndarray  # (H, W) float32 metres, 0 = missing
    labels: np.ndarray  # (H, W) uint8, values of svip.perception.labels.Label
    K: np.ndarray  # (3, 3)
    T_world_cam: np.ndarray  # (4, 4), optical frame in the world
    stamp: float = 0.0  # seconds (simulation time for rendered frames)
    camera: str = ""

    def __post_init__(self) -> None:
        validate_frame_arrays(self.depth, self.labels, self.K, self.T_world_cam)

    @property
    def shape(self) -> tuple[int, int]:
        return self.depth.shape  # type: ignore[return-value]


def validate_frame_arrays(
    depth: np.ndarray, labels: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray
) -> None:
    """ValueError naming what is wrong with a frame's arrays, else nothing."""
    depth = np.asarray(depth)
    if depth.ndim != 2 or depth.size == 0:
        raise ValueError(f"depth: expected a non-empty (H, W) image, got shape {depth.shape}")
    if not np.issubdtype(depth.dtype, np.floating):
        raise ValueError(f"depth: expected float metres, got dtype {depth.dtype}")
    bad = ~np.isfinite(depth)
    if bad.any():
        raise ValueError(
            f"depth: {int(bad.sum())} of {depth.size} pixels are NaN or infinite "
            "(missing pixels must be 0)"
        )
    if (depth < 0).any():
        raise ValueError("depth: negative values (missing pixels must be 0)")
    if np.asarray(labels).shape != depth.shape:
        raise ValueError(
            f"labels: shape {np.asarray(labels).shape} differs from depth {depth.shape}"
        )
    K = np.asarray(K, dtype=float)
    if K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"K: expected a finite 3x3 pinhole matrix with fx, fy > 0, got {K}")
    T = np.asarray(T_world_cam, dtype=float)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise ValueError(f"T_world_cam: expected a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
        raise ValueError("T_world_cam: the rotation part is not a proper rotation")


def camera_id(model: mujoco.MjModel, camera: str | int) -> int:
    """Id of a camera given by name or id; a ValueError lists the model's cameras."""
    names = [model.camera(i).name for i in range(model.ncam)]
    if isinstance(camera, int | np.integer) and 0 <= int(camera) < model.ncam:
        return int(camera)
    if isinstance(camera, str) and camera in names:
        return names.index(camera)
    raise ValueError(f"unknown camera {camera!r} (the model has: {', '.join(names)})")


def intrinsics(model: mujoco.MjModel, camera: str | int, width: int, height: int) -> np.ndarray:
    """Pinhole K of a MuJoCo camera rendered at width x height (from its vertical fovy).

    MuJoCo renders square pixels with a symmetric frustum, so fx = fy and the principal point is
    the image centre ((W - 1) / 2, (H - 1) / 2) in pixel-index coordinates.
    """
    cam = camera_id(model, camera)
    if np.any(model.cam_sensorsize[cam] > 0):
        raise ValueError(
            f"camera {camera!r}: cameras with a sensor size / explicit intrinsics "
            "are not supported (only fovy)"
        )
    f = 0.5 * height / math.tan(math.radians(model.cam_fovy[cam]) / 2.0)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def camera_pose(model: mujoco.MjModel, data: mujoco.MjData, camera: str | int) -> np.ndarray:
    """T_world_cam (4x4) of the camera's optical frame, from data.cam_xpos / data.cam_xmat.

    `data` must be forward-computed (mj_forward or a physics step) for the pose to be current.
    """
    cam = camera_id(model, camera)
    T = np.eye(4)
    T[:3, :3] = data.cam_xmat[cam].reshape(3, 3) @ MUJOCO_CAM_TO_OPTICAL
    T[:3, 3] = data.cam_xpos[cam]
    return T


def _scene_pose(data: mujoco.MjData) -> np.ndarray:
    """Everything a render of `data` depends on that moves: the geoms' and cameras' poses."""
    return np.concatenate(
        [
            data.geom_xpos.ravel(),
            data.geom_xmat.ravel(),
            data.cam_xpos.ravel(),
            data.cam_xmat.ravel(),
        ]
    )


def far_plane_m(model: mujoco.MjModel) -> float:
    """Distance of the far clipping plane in metres (where nothing was drawn)."""
    return float(model.vis.map.zfar * model.stat.extent)


class DepthCamera:
    """Renders `Frame`s from one MuJoCo camera. Holds a GL context: close() it, or use `with`."""

    def __init__(
        self, model: mujoco.MjModel, settings: CameraSettings, patterns: LabelPatterns
    ) -> None:
        self.model = model
        self.settings = settings
        self.camera_id = camera_id(model, settings.name)
        self.K = intrinsics(model, self.camera_id, settings.width, settings.height)
        self.geom_labels = geom_label_table(model, patterns)
        self._renderer = make_renderer(model, settings.width, settings.height)
        self._still: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # pose, depth, labels
        self.renders = 0  # captures that rendered (the others were of a still scene)

    def render_depth(self, data: mujoco.MjData) -> np.ndarray:
        """Depth (H, W) float32 metres, 0 where nothing is within range."""
        self._renderer.update_scene(data, camera=self.camera_id)
        return self._render_depth_of_scene()

    def render_segmentation(self, data: mujoco.MjData) -> np.ndarray:
        """MuJoCo segmentation (H, W, 2) int32 of (object id, object type); -1 = nothing."""
        self._renderer.update_scene(data, camera=self.camera_id)
        return self._render_segmentation_of_scene()

    def render_color(self, data: mujoco.MjData) -> np.ndarray:
        """The camera's colour image (H, W, 3) uint8 RGB."""
        self._renderer.update_scene(data, camera=self.camera_id)
        return np.asarray(self._renderer.render(), dtype=np.uint8).copy()

    def capture(self, data: mujoco.MjData, stamp: float | None = None) -> Frame:
        """Depth and labels of one scene update, with the camera's K and current pose."""
        tolerance = self.settings.still_tolerance_m
        pose = _scene_pose(data) if tolerance > 0 else None
        still = self._still
        if pose is not None and still is not None and np.abs(pose - still[0]).max() <= tolerance:
            depth, labels = still[1].copy(), still[2].copy()
        else:
            self._renderer.update_scene(data, camera=self.camera_id)
            depth = self._render_depth_of_scene()
            segmentation = self._render_segmentation_of_scene()
            labels = labels_from_segmentation(segmentation, self.geom_labels)
            self.renders += 1
            # compared with the pose of this render, not the latest capture's: a scene that
            # creeps is rendered again once it has crept the tolerance
            self._still = None if pose is None else (pose, depth.copy(), labels.copy())
        return Frame(
            depth=depth,
            labels=labels,
            K=self.K.copy(),
            T_world_cam=camera_pose(self.model, data, self.camera_id),
            stamp=float(data.time if stamp is None else stamp),
            camera=self.settings.name,
        )

    def _render_depth_of_scene(self) -> np.ndarray:
        self._renderer.enable_depth_rendering()
        try:
            depth = np.asarray(self._renderer.render(), dtype=np.float32)
        finally:
            self._renderer.disable_depth_rendering()
        limit = min(self.settings.max_range_m, 0.999 * far_plane_m(self.model))
        depth[~(depth < limit)] = 0.0
        return depth

    def _render_segmentation_of_scene(self) -> np.ndarray:
        self._renderer.enable_segmentation_rendering()
        try:
            return np.asarray(self._renderer.render(), dtype=np.int32)
        finally:
            self._renderer.disable_segmentation_rendering()

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> DepthCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A mujoco.Renderer of width x height; the model's off-screen buffer is enlarged if needed.

    The buffer size is read when the renderer is made; the model's own setting is restored after.
    """
    global_vis = model.vis.global_
    old = (global_vis.offwidth, global_vis.offheight)
    global_vis.offwidth = max(old[0], width)
    global_vis.offheight = max(old[1], height)
    try:
        return mujoco.Renderer(model, height=height, width=width)
    finally:
        global_vis.offwidth, global_vis.offheight = old
