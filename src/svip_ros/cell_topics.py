"""What a cell node publishes for the graph, the simulated cell's bridge or the real cell's
adapter alike (docs/interfaces.md): the cell's episode on /cell/episode (std_msgs/String,
latched: its token, another at every reset of the simulated cell; what was perceived before
one is of another scene), the cell's state on /joint_states, /clock and /command, and
each camera frame on /top/depth/image_raw (16UC1 mm), /top/segmentation/image_raw (mono8
labels), /top/depth/camera_info and /top/camera_pose (the optical frame in `world`), the images
and the info under one header.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Pose, PoseStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64MultiArray, Header, String

from svip_ros import conversions as conv
from svip_ros.qos import LATCHED, RELIABLE, SENSOR

EPISODE_TOPIC = "cell/episode"


def episode_token(token: str) -> tuple[str, int]:
    """GetCellStatus.episode as (the episode's token, its restorations): `<token>+<n>` from a
    bridge that restored the episode's state n times, `<token>` (0) from one that began it."""
    base, _, life = token.partition("+")
    return (base, int(life)) if life.isdigit() else (token, 0)


class CellTopics:
    def __init__(self, node: Node) -> None:
        pub = node.create_publisher
        self.pub_joints = pub(JointState, "joint_states", RELIABLE)
        self.pub_clock = pub(Clock, "clock", RELIABLE)
        self.pub_command = pub(Float64MultiArray, "command", RELIABLE)
        self.pub_depth = pub(Image, "top/depth/image_raw", SENSOR)
        self.pub_labels = pub(Image, "top/segmentation/image_raw", SENSOR)
        self.pub_info = pub(CameraInfo, "top/depth/camera_info", SENSOR)
        self.pub_pose = pub(PoseStamped, "top/camera_pose", RELIABLE)
        self.pub_episode = pub(String, EPISODE_TOPIC, LATCHED)

    def episode(self, token: str) -> None:
        """The cell's episode token (GetCellStatus.episode), published when it changes."""
        self.pub_episode.publish(String(data=token))

    def clock(self, t: float) -> None:
        self.pub_clock.publish(Clock(clock=conv.to_stamp(t)))

    def joints(self, t: float, positions: np.ndarray, velocities: np.ndarray) -> None:
        """The 14 joints at time t (rad; grippers 0..1)."""
        self.pub_joints.publish(conv.cell_joint_state(t, positions, velocities))

    def command(self, command: np.ndarray) -> None:
        """The 14 numbers applied now."""
        self.pub_command.publish(Float64MultiArray(data=np.asarray(command).tolist()))

    def frame(
        self, hdr: Header, depth_mm: np.ndarray, labels: np.ndarray, info: CameraInfo, pose: Pose
    ) -> None:
        """One camera frame: depth (uint16 mm), labels (uint8), the camera info, all under
        `hdr`, and the optical frame's pose in `world` at the same stamp."""
        self.pub_depth.publish(conv.image(depth_mm, "16UC1", hdr))
        self.pub_labels.publish(conv.image(labels, "mono8", hdr))
        info.header = hdr
        self.pub_info.publish(info)
        self.pub_pose.publish(
            PoseStamped(header=Header(stamp=hdr.stamp, frame_id="world"), pose=pose)
        )


__all__ = ["EPISODE_TOPIC", "CellTopics"]
