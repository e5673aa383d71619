"""The frames a node can bring points into `world` from: `world` itself, and the top camera's
optical frame (the bridge's `camera_frame`) by the calibrated camera pose the cell publishes on
`top/camera_pose` (geometry_msgs/PoseStamped in `world`, the pose the robot holds, as perception
uses it). There is no tf tree: these are the only frames of the cell. The latest pose is used
(the camera is fixed; a pose arrives with every frame). Points in another frame, or in the
camera's before its pose has come, are refused naming the frame: read as world positions they
would be wrong.
"""

from __future__ import annotations

import threading

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from std_msgs.msg import Header

from svip_ros import conversions as conv
from svip_ros.node import guarded
from svip_ros.qos import RELIABLE

WORLD = "world"
CAMERA_FRAME = "top_camera_optical_frame"  # config/nodes/sim_bridge.yaml camera_frame
CAMERA_POSE_TOPIC = "top/camera_pose"


class KnownFrames:
    def __init__(self, node: Node, camera_frame: str = CAMERA_FRAME, **subscription) -> None:
        """Subscribes `node` to the camera pose (`subscription`: create_subscription's keyword
        arguments, e.g. a callback group)."""
        self.camera_frame = camera_frame
        self._lock = threading.Lock()
        self._camera: np.ndarray | None = None  # T_world_cam (4, 4)
        node.create_subscription(
            PoseStamped,
            CAMERA_POSE_TOPIC,
            guarded(node, "camera_pose")(self._on_pose),
            RELIABLE,
            **subscription,
        )

    def _on_pose(self, msg: PoseStamped) -> None:
        conv.check_frame(msg.header, WORLD, CAMERA_POSE_TOPIC)
        T = conv.matrix_from_pose(msg.pose, "camera pose")
        with self._lock:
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
        with self._lock:
            T = self._camera
        if T is None:
            raise ValueError(
                f"{what}: in frame '{frame}', whose pose in '{WORLD}' is not known yet (nothing "
                f"on /{CAMERA_POSE_TOPIC})"
            )
        return points @ T[:3, :3].T + T[:3, 3]


__all__ = ["CAMERA_FRAME", "WORLD", "KnownFrames"]
