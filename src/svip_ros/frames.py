"""The frames a node can bring points into `world` from: `world` itself, and the top camera's
optical frame (the bridge's `camera_frame`) by the calibrated camera pose the cell publishes on
`top/camera_pose` (geometry_msgs/PoseStamped in `world`, the pose the robot holds, as perception
uses it). There is no tf tree: these are the only frames of the cell. The latest pose is used
(the camera is fixed; a pose arrives with every frame), read when points are brought over
(svip_ros.on_demand: the camera's 10 Hz poses wake nothing in between). Points in another
frame, or in the camera's before its pose has come, are refused naming the frame: read as
world positions they would be wrong.
"""

from __future__ import annotations

import threading

import numpy as np
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import Header

from svip_ros import conversions as conv
from svip_ros.on_demand import OnDemand
from svip_ros.qos import RELIABLE

WORLD = "world"
CAMERA_FRAME = "top_camera_optical_frame"  # config/nodes/sim_bridge.yaml camera_frame
CAMERA_POSE_TOPIC = "top/camera_pose"


class KnownFrames:
    def __init__(self, on_demand: OnDemand, camera_frame: str = CAMERA_FRAME) -> None:
        """Reads the camera pose through `on_demand`'s node (the newest when asked)."""
        self.camera_frame = camera_frame
        self._lock = threading.Lock()
        self._camera: np.ndarray | None = None  # T_world_cam (4, 4)
        self._logger = on_demand.node.get_logger()
        self._poses = on_demand.subscribe(PoseStamped, CAMERA_POSE_TOPIC, RELIABLE)

    def _read(self) -> None:
        """The newest camera pose come since the last read; a bad one is logged and dropped
        (the last good one stays)."""
        with self._lock:  # one read at a time: poses are applied in the order they came
            for taken in self._poses.take():
                try:
                    conv.check_frame(taken.msg.header, WORLD, CAMERA_POSE_TOPIC)
                    T = conv.matrix_from_pose(taken.msg.pose, "camera pose")
                except ValueError as exc:
                    self._logger.error(f"camera_pose: rejected: {exc}")
                    continue
                self._camera = T

    @property
    def names(self) -> tuple[str, ...]:
        return (WORLD, self.camera_frame)

    def to_world(self, header: Header, points: np.ndarray, what: str) -> np.ndarray:
        """Points (N, 3) given in header.frame_id, in `world`; ValueError for an unknown frame
        or the camera's before its pose is known."""
        frame = header.frame_id
        if frame == WORLD:
            return points
        if frame != self.camera_frame:
            known = ", ".join(f"'{n}'" for n in self.names)
            raise ValueError(f"{what}: in frame '{frame}', not a known frame ({known})")
        self._read()
        with self._lock:
            T = self._camera
        if T is None:
            raise ValueError(
                f"{what}: in frame '{frame}', whose pose in '{WORLD}' is not known yet (nothing "
                f"on /{CAMERA_POSE_TOPIC})"
            )
        return points @ T[:3, :3].T + T[:3, 3]


__all__ = ["CAMERA_FRAME", "WORLD", "KnownFrames"]
