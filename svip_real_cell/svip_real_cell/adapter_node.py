"""The real cell's adapter node: the puppet arms' Interbotix drivers, the RealSense top camera
and the operator's segmentation model mapped onto the graph's own interfaces, the ones the
MuJoCo bridge serves in the simulated cell (docs/interfaces.md, "The real cell's adapter").

From the drivers (config/real_cell.yaml): each arm's <namespace>/joint_states, the camera's
aligned depth and its camera info, the segmentation model's labels. To the graph:
/joint_states (14 joints, grippers 0..1), /clock and /command, /top/depth/image_raw (16UC1
mm), /top/segmentation/image_raw, /top/depth/camera_info, /top/camera_pose (the calibration
given as parameters), get_cell_status. From the graph: /action and {left,right}/joint_trajectory,
checked against the cell's limits as the bridge checks them (svip.real_cell.adapter), then sent
each control step as the arm's JointGroupCommand and the gripper's JointSingleCommand. A refused
command is logged, reported on ~/rejected, and nothing moves; a malformed message is logged and
dropped. reset_cell is answered, always with success false: the graph cannot reset a real cell.
Once it serves it announces itself on ~/alive, as the bridge does (svip_ros.liveness: the
console's watch).
"""

from __future__ import annotations

import uuid

from geometry_msgs.msg import Pose
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, JointState

from interbotix_xs_msgs.msg import JointGroupCommand, JointSingleCommand
from svip.action_layout import ARM_BLOCK, ARMS
from svip.cell.env import Cell
from svip.real_cell.adapter import DriverAdapter
from svip.real_cell.frames import FramePairing, graph_depth
from svip.real_cell.interbotix import arm_state, driver_command
from svip.real_cell.settings import load_real_cell_config
from svip_msgs.srv import GetCellStatus, ResetCell
from svip_ros import conversions as conv
from svip_ros.arm_commands import ArmCommandInputs
from svip_ros.cell_topics import CellTopics
from svip_ros.liveness import announce_alive
from svip_ros.node import declare, guarded, guarded_service, run
from svip_ros.qos import COMMAND, SENSOR

SETUP = "real"  # what get_cell_status names the episode: the cell as it stands


def cell_limits(on_limit: str):
    """The cell's command limits (its model's joint ranges, cell.yaml's velocity limits): the
    very ones the simulated cell checks. The cell is only read for them, never stepped."""
    return Cell(on_limit=on_limit).limits


class AdapterNode(Node):
    def __init__(self) -> None:
        super().__init__("cell_adapter")
        self.episode = uuid.uuid4().hex  # GetCellStatus.episode
        p = {
            "config": declare(self, "config", "real_cell.yaml", "driver conventions (config/)"),
            "rate_hz": declare(self, "rate_hz", 50.0, "control rate (must match the cell)"),
            "on_limit": declare(self, "on_limit", "reject", "reject or clip commands at limits"),
            "settle_s": declare(
                self, "settle_s", 1.0, "an arm is busy at most this long after its trajectory"
            ),
            "settle_tolerance": declare(
                self, "settle_tolerance", 0.005, "... or until this close to its command (rad)"
            ),
            "camera_position": declare(
                self, "camera_position", [0.0, 0.0, 0.0], "calibration: optical frame in world (m)"
            ),
            "camera_orientation": declare(
                self, "camera_orientation", [0.0, 0.0, 0.0, 1.0], "calibration: quaternion xyzw"
            ),
        }
        self.cfg = load_real_cell_config(p["config"])
        limits = cell_limits(p["on_limit"])
        if abs(1.0 / p["rate_hz"] - limits.dt) > 1e-9:
            raise ValueError(f"rate_hz {p['rate_hz']} differs from the cell's {1 / limits.dt} Hz")
        self.camera_pose = self._calibration(p["camera_position"], p["camera_orientation"])
        self.adapter = DriverAdapter(
            limits, self.now(), float(p["settle_s"]), float(p["settle_tolerance"])
        )
        self.frames = FramePairing(self.cfg.pair_tolerance_s, self.cfg.camera.frame_rate_hz)
        self.info: CameraInfo | None = None
        self._published_joints = -1.0

        self.topics = CellTopics(self)  # the graph's side: what the bridge publishes
        self.topics.episode(self.episode)  # one per start: a real cell has no reset
        self.pub_group = {
            arm: self.create_publisher(
                JointGroupCommand, self.cfg.topic(arm, "commands/joint_group"), COMMAND
            )
            for arm in ARMS
        }
        self.pub_single = {
            arm: self.create_publisher(
                JointSingleCommand, self.cfg.topic(arm, "commands/joint_single"), COMMAND
            )
            for arm in ARMS
        }

        sub = self.create_subscription
        for arm in ARMS:
            sub(
                JointState,
                self.cfg.topic(arm, "joint_states"),
                guarded(self, f"{arm} driver joint_states")(
                    lambda msg, a=arm: self.on_driver_joints(a, msg)
                ),
                SENSOR,
            )
        # action and {left,right}/joint_trajectory in, checked; a refused one on ~/rejected
        self.commands = ArmCommandInputs(
            self, self.adapter.submit_action, self.adapter.submit_trajectory
        )
        camera = self.cfg.camera
        sub(Image, camera.depth, guarded(self, "camera depth")(self.on_depth), SENSOR)
        sub(CameraInfo, camera.depth_info, guarded(self, "camera info")(self.on_info), SENSOR)
        sub(Image, self.cfg.labels_topic, guarded(self, "labels")(self.on_labels), SENSOR)
        self.create_service(
            GetCellStatus,
            "get_cell_status",
            guarded_service(self, "get_cell_status")(self.on_status),
        )
        self.create_service(
            ResetCell, "reset_cell", guarded_service(self, "reset_cell")(self.on_reset)
        )
        self.create_timer(limits.dt, guarded(self, "control step")(self.on_tick))
        self.alive = announce_alive(self)  # serving: the console watches it (svip_ros.liveness)
        self.get_logger().info(
            f"adapting arms {self.cfg.namespaces} and camera {camera.depth} at {p['rate_hz']} Hz "
            f"(on_limit {p['on_limit']}); waiting for both arms' joint states"
        )

    @staticmethod
    def _calibration(position, orientation) -> Pose:
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = (float(v) for v in position)
        q = pose.orientation
        q.x, q.y, q.z, q.w = (float(v) for v in orientation)
        conv.matrix_from_pose(pose, "camera calibration")  # a ValueError unless a proper pose
        return pose

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # -- the drivers --------------------------------------------------------------------------
    def on_driver_joints(self, arm: str, msg: JointState) -> None:
        state = arm_state(msg.name, msg.position, msg.velocity, self.cfg)
        first = not self.adapter.ready
        self.adapter.on_arm_state(arm, conv.from_stamp(msg.header.stamp), state)
        if first and self.adapter.ready:
            self.get_logger().info("both arms heard: holding them where they are")

    def on_depth(self, msg: Image) -> None:
        if msg.encoding != "16UC1":
            raise ValueError(f"depth: expected 16UC1, got {msg.encoding!r}")
        t = self.adapter.graph_time(conv.from_stamp(msg.header.stamp))
        depth = graph_depth(conv.from_image(msg, "depth"), self.cfg.camera.depth_scale)
        self.frames.add_depth(t, msg.header.frame_id, depth)

    def on_info(self, msg: CameraInfo) -> None:
        if msg.width == 0 or msg.height == 0:
            raise ValueError(f"camera info: image size {msg.width}x{msg.height}")
        conv.from_camera_info(msg)  # a ValueError for a K without focal lengths
        self.info = msg

    def on_labels(self, msg: Image) -> None:
        if msg.encoding != "mono8":
            raise ValueError(f"labels: expected mono8, got {msg.encoding!r}")
        t = self.adapter.graph_time(conv.from_stamp(msg.header.stamp))
        pair = self.frames.add_labels(t, msg.header.frame_id, conv.from_image(msg, "labels"))
        if pair is None:
            return
        info = self.info
        if info is None:
            raise ValueError("no camera info yet: the frame is dropped")
        h, w = pair.depth.shape
        if (info.height, info.width) != (h, w) or info.header.frame_id != pair.frame_id:
            raise ValueError(
                f"camera info of {info.width}x{info.height} in '{info.header.frame_id}' for "
                f"frames of {w}x{h} in '{pair.frame_id}'"
            )
        info = CameraInfo(
            height=info.height,
            width=info.width,
            distortion_model=info.distortion_model,
            d=list(info.d),
            k=list(info.k),
            r=list(info.r),
            p=list(info.p),
        )
        hdr = conv.header(pair.stamp, pair.frame_id)
        self.topics.frame(hdr, pair.depth, pair.labels, info, self.camera_pose)

    # -- the graph's commands (ArmCommandInputs takes them in) --------------------------------
    def on_tick(self) -> None:
        try:
            command = self.adapter.tick()
        except ValueError as exc:  # the arms hold the command sent last
            self.commands.reject("command", exc)
            return
        if command is None:
            return
        for arm in ARMS:
            joints, motor = driver_command(command[ARM_BLOCK[arm]], self.cfg)
            self.pub_group[arm].publish(JointGroupCommand(name=self.cfg.arm_group, cmd=joints))
            self.pub_single[arm].publish(JointSingleCommand(name=self.cfg.gripper_joint, cmd=motor))
        self.topics.command(command)
        self.topics.clock(self.adapter.status(self.now()).time)
        state = self.adapter.joint_state()
        if state is not None and state[0] > self._published_joints:
            self._published_joints = state[0]
            self.topics.joints(*state)

    # -- services -----------------------------------------------------------------------------
    def on_status(self, _request, response: GetCellStatus.Response):
        s = self.adapter.status(self.now())
        response.success = True
        response.setup, response.seed = SETUP, 0
        response.control_steps, response.time, response.busy_arms = (
            s.control_steps,
            s.time,
            s.busy_arms,
        )
        response.episode = self.episode  # one per start of the adapter: a real cell has no reset
        response.message = f"t={s.time:.2f} s" + ("" if self.adapter.ready else ", no arms yet")
        return response

    def on_reset(self, request: ResetCell.Request, response: ResetCell.Response):
        response.success = False
        response.message = (
            f"the real cell is not reset by the graph (asked for setup '{request.setup}' seed "
            f"{request.seed}): place the objects by hand; the arms hold where they are"
        )
        self.get_logger().warning(response.message)
        return response


def main() -> int:
    return run(AdapterNode, threads=1)


if __name__ == "__main__":
    raise SystemExit(main())
