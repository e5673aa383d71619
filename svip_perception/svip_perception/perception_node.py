"""The perception node: the top camera's depth + labels -> world-frame clouds, object centres
p_O and gripper centres p_H, as the real cell (one RealSense + a segmentation tool) gives them.
The frames come as the camera delivers them (the bridge's perception_profile: noise,
segmentation errors, latency, the calibrated camera pose); nothing is added here. Each frame
is fused with the trial's earlier ones (svip.perception.evidence: an object missed in a frame
keeps its last measurement a while, a still resting object is its frames' median).

Subscribes: cell/episode (the cell's episode token: a new one resets the evidence),
top/depth/image_raw (16UC1 mm or 32FC1 m), top/segmentation/image_raw (mono8
labels), top/depth/camera_info, top/camera_pose, joint_states (gripper openings; read when a
frame is perceived, svip_ros.on_demand: the 50 Hz stream wakes nothing here).
Publishes: perception/points (PointCloud2 with a per-point `label`), perception/objects
(svip_msgs/DetectedObjects), perception/grippers (svip_msgs/GripperStates), in frame `world`.
A malformed or mismatched message is logged and dropped; the node keeps serving. Depth and
labels published before the current episode's token (their DDS source stamps) are of the
scene before the reset and are dropped: the topics are read in no fixed order, so such a
frame may be taken after the token, and a still cell's stamps do not tell the episodes apart.
Depth and labels pair by stamp; a pair must be of one size, the camera info's, and of its frame; the
camera pose must be in `world` (the frame the outputs are in).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from geometry_msgs.msg import PoseStamped, Vector3
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, JointState, PointCloud2
from std_msgs.msg import String

from svip.cell.kinematics import gripper_poses
from svip.perception.camera import Frame
from svip.perception.clouds import perceive
from svip.perception.published import published_cloud
from svip.perception.settings import load_perception_config
from svip_msgs.msg import DetectedObject, DetectedObjects, GripperState, GripperStates
from svip_ros import conversions as conv
from svip_ros.cell_topics import EPISODE_TOPIC, episode_token
from svip_ros.node import declare, guarded, run
from svip_ros.on_demand import OnDemand
from svip_ros.qos import LATCHED, RELIABLE, SENSOR

WORLD = "world"  # the frame of the outputs, and of the camera pose


class PerceptionNode(Node):
    def __init__(self) -> None:
        super().__init__("perception")
        self.depth_scale = declare(self, "depth_scale", 0.001, "metres per 16UC1 depth unit")
        config_name = declare(self, "config", "perception.yaml", "perception YAML under config/")
        self.config = load_perception_config(config_name)
        self.evidence = self.config.object_evidence()
        self._last_stamp = -np.inf
        self._depth: tuple | None = None  # (stamp, frame id, depth in metres)
        self._labels: tuple | None = None  # (stamp, frame id, labels)
        self._K: np.ndarray | None = None
        self._info: tuple[str, int, int] | None = None  # the camera info's frame id, height, width
        self._T: np.ndarray | None = None
        self._openings: dict[str, float] = {}
        self._joints: np.ndarray | None = None  # the cell's 14 joint positions, latest
        # the last frame perceived and what perceive made of it: a frame of the same images,
        # K and pose (a still cell, a re-published frame) is not perceived again
        self._last: tuple[tuple[bytes, ...], object] | None = None
        self.frames = 0

        self.pub_points = self.create_publisher(PointCloud2, "perception/points", SENSOR)
        self.pub_objects = self.create_publisher(DetectedObjects, "perception/objects", RELIABLE)
        self.pub_grippers = self.create_publisher(GripperStates, "perception/grippers", RELIABLE)
        self._episode: str | None = None  # the cell's episode (its token, restorations apart)
        self._episode_since = 0  # the token's DDS source stamp (ns): a frame published before
        self.stale_frames = 0  # ... is of the scene before the reset (this episode's count)
        sub = self.create_subscription
        # first, so that a reset's token is handled before the frames that follow it
        sub(String, EPISODE_TOPIC, guarded(self, "cell/episode")(self.on_episode), LATCHED)
        sub(Image, "top/depth/image_raw", guarded(self, "depth")(self.on_depth), SENSOR)
        sub(Image, "top/segmentation/image_raw", guarded(self, "labels")(self.on_labels), SENSOR)
        sub(CameraInfo, "top/depth/camera_info", guarded(self, "camera_info")(self.on_info), SENSOR)
        sub(PoseStamped, "top/camera_pose", guarded(self, "camera_pose")(self.on_pose), RELIABLE)
        # the joints matter once a frame: read then, the newest the reader holds (waking this
        # node for each of the 50 Hz messages cost more than perceiving a still scene)
        self.on_demand = OnDemand(self)
        self.joint_states = self.on_demand.subscribe(JointState, "joint_states", RELIABLE)
        self._joints_in = guarded(self, "joint_states")(self.on_joints)
        self.get_logger().info(f"perceiving through '{self.config.camera.name}'")

    def on_episode(self, msg: String, info: dict) -> None:
        """A new episode of the cell (a reset): the evidence of the last one is of another
        scene. A reset keeps the clock where the episode before began when it never stepped
        (both at 0 s), so the frames' time does not tell it; a bridge that came back with the
        episode's state (`<token>+<n>`) is the same episode. Images published before the
        token are dropped from then on (is_stale): the rule assumes the clocks of the token's
        and the camera's publishers agree (one host, or hosts kept in step); a camera host
        behind by d seconds loses d seconds of frames after each reset, no more."""
        episode = episode_token(msg.data)[0]
        if episode == self._episode:
            return
        if self._episode is not None:
            self._new_episode()
            self.get_logger().info(f"new episode {episode[:8]}: evidence reset")
        self._episode = episode
        self._episode_since = int(info.get("source_timestamp") or 0)
        self.stale_frames = 0

    def is_stale(self, what: str, info: dict) -> bool:
        """Whether an image was published before the episode's token (see on_episode)."""
        sent = int(info.get("source_timestamp") or 0)
        if not sent or sent >= self._episode_since:
            return False
        self.stale_frames += 1
        if self.stale_frames == 1:
            self.get_logger().info(f"{what}: dropped, published before the episode's token")
        return True

    def _new_episode(self) -> None:
        """The evidence, the last frame and any half pair are of the scene before."""
        self.evidence = self.config.object_evidence()
        self._last = None
        self._depth = self._labels = None

    def on_info(self, msg: CameraInfo) -> None:
        K = conv.from_camera_info(msg)
        if msg.width == 0 or msg.height == 0:
            raise ValueError(f"CameraInfo: image size {msg.width}x{msg.height}")
        self._K, self._info = K, (msg.header.frame_id, int(msg.height), int(msg.width))

    def on_pose(self, msg: PoseStamped) -> None:
        if msg.header.frame_id != WORLD:
            raise ValueError(f"camera pose in frame '{msg.header.frame_id}', not '{WORLD}'")
        self._T = conv.matrix_from_pose(msg.pose, "camera pose")

    def on_joints(self, msg: JointState) -> None:
        if len(msg.name) != len(msg.position):
            raise ValueError(f"{len(msg.name)} names but {len(msg.position)} positions")
        for arm in ("left", "right"):
            name = f"{arm}_gripper"
            if name in msg.name:
                opening = float(msg.position[msg.name.index(name)])
                if not np.isfinite(opening):
                    raise ValueError(f"{name} opening {opening}")
                self._openings[arm] = opening
        if set(conv.JOINT_NAMES) <= set(msg.name):  # the whole cell: the grippers' frames
            self._joints = conv.from_joint_state(msg, conv.JOINT_NAMES)

    def on_depth(self, msg: Image, info: dict) -> None:
        if self.is_stale("depth", info):
            return
        depth = conv.from_image(msg, "depth")  # a malformed image is rejected here, logged
        if msg.encoding in ("16UC1", "mono16"):
            depth = depth.astype(np.float32) * self.depth_scale
        elif msg.encoding != "32FC1":
            raise ValueError(f"depth: encoding must be 16UC1 or 32FC1, got {msg.encoding!r}")
        self._depth = (msg.header.stamp, msg.header.frame_id, depth)
        self.try_perceive()

    def on_labels(self, msg: Image, info: dict) -> None:
        if self.is_stale("labels", info):
            return
        if msg.encoding not in ("mono8", "16UC1", "mono16"):
            raise ValueError(f"labels: encoding must be mono8 or 16UC1, got {msg.encoding!r}")
        self._labels = (msg.header.stamp, msg.header.frame_id, conv.from_image(msg, "labels"))
        self.try_perceive()

    def try_perceive(self) -> None:
        if self._depth is None or self._labels is None or self._K is None or self._T is None:
            return
        (stamp, frame_id, depth), (label_stamp, label_frame, labels) = self._depth, self._labels
        if stamp != label_stamp:
            return  # wait for the matching half of the pair
        self._depth = self._labels = None
        if labels.shape != depth.shape:
            raise ValueError(f"labels {labels.shape} and depth {depth.shape} differ in size")
        camera_frame, height, width = self._info
        if frame_id != camera_frame or label_frame != camera_frame:
            raise ValueError(
                f"depth in frame '{frame_id}' and labels in '{label_frame}': the camera info's "
                f"frame is '{camera_frame}'"
            )
        frame = Frame(
            depth=depth, labels=labels, K=self._K, T_world_cam=self._T, stamp=conv.from_stamp(stamp)
        )
        if depth.shape != (height, width):
            raise ValueError(
                f"images of {depth.shape[1]}x{depth.shape[0]}, the camera_info's of "
                f"{width}x{height}"
            )
        if frame.stamp < self._last_stamp:  # time went back: a cell reset, a new trial
            self._new_episode()
        self._last_stamp = frame.stamp
        for taken in self.joint_states.take():
            self._joints_in(taken.msg)
        # the grippers' frames by forward kinematics carry held objects through bad masks
        grippers = None if self._joints is None else gripper_poses(self._joints)
        self.publish(self.evidence.update(self.perceive(frame), grippers), stamp)

    def perceive(self, frame: Frame):
        """perceive(frame), or the last frame's result re-stamped when the frame shows the
        same (perceive reads nothing else of it: its output is the same)."""
        key = tuple(np.ascontiguousarray(a).tobytes() for a in (frame.depth, frame.labels))
        key += (frame.K.tobytes(), np.asarray(frame.T_world_cam, dtype=float).tobytes())
        if self._last is not None and self._last[0] == key:
            return replace(self._last[1], stamp=frame.stamp)
        seen = perceive(frame, self.config)
        self._last = (key, seen)
        return seen

    def publish(self, seen, stamp) -> None:
        hdr = conv.header(0.0, WORLD)
        hdr.stamp = stamp
        points, labels = published_cloud(seen)  # each object's points its (completed) cloud
        self.pub_points.publish(conv.cloud(points, labels, hdr))
        objects = DetectedObjects(header=hdr)
        for name, centre in seen.object_centres.items():
            if centre is None:
                continue
            half = seen.object_half_extents[name]
            objects.objects.append(
                DetectedObject(
                    header=hdr,
                    name=name,
                    position=conv.point(centre),
                    half_extents=Vector3(x=float(half[0]), y=float(half[1]), z=float(half[2])),
                    yaw=float(seen.object_yaw[name] or 0.0),
                    num_points=len(seen.object_clouds[name]),
                )
            )
        self.pub_objects.publish(objects)
        grippers = GripperStates(header=hdr)
        for arm, centre in seen.gripper_centres.items():
            if centre is not None:
                grippers.grippers.append(
                    GripperState(
                        header=hdr,
                        name=arm,
                        position=conv.point(centre),
                        opening=self._openings.get(arm, float("nan")),
                    )
                )
        self.pub_grippers.publish(grippers)
        self.frames += 1

    def destroy_node(self) -> None:
        self.on_demand.close()
        super().destroy_node()


def main() -> int:
    return run(PerceptionNode, threads=1)


if __name__ == "__main__":
    raise SystemExit(main())
