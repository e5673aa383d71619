"""For testing only: the real ALOHA cell's drivers stood in for by the MuJoCo cell, so that the
real cell's graph (config/graphs/aloha_real.yaml) runs a plan without the hardware.

It speaks what the real drivers speak (config/real_cell.yaml): per puppet arm, the Interbotix
driver's <namespace>/joint_states (the six joints and the gripper motor in rad, the fingers in
m) and its commands/joint_group (JointGroupCommand "arm", rad) and commands/joint_single
(JointSingleCommand "gripper", the motor in rad); the RealSense camera's colour (rgb8) and
aligned depth (16UC1, depth_scale m per unit) with their camera infos, all of one frame, stamp
and optical frame id; and, for the segmentation model an operator adds on the real cell, mono8
labels of that frame (the simulator's segmentation: the stand-in's one piece of truth, as the
bridge's labels are). Stamps are this node's clock, as a real driver's are.

The cell steps in real time at the cell's rate, each arm following its last command as a
position-controlled servo does: the simulated cell's limits clip what it is told to its joint
ranges and velocity limits (`on_limit: clip`). It checks nothing else: the checks are the
adapter's. A command it cannot read (another group or joint name, a wrong count, NaN) is logged
and dropped, as the driver does.
"""

from __future__ import annotations

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, JointState

from interbotix_xs_msgs.msg import JointGroupCommand, JointSingleCommand
from svip.action_layout import ARM_BLOCK, ARM_DOF, ARMS, GRIPPER
from svip.cell.bridge import CellBridge
from svip.real_cell.interbotix import (
    ArmState,
    driver_joint_state,
    motor_from_opening,
    opening_from_motor,
)
from svip.real_cell.settings import load_real_cell_config
from svip_ros import conversions as conv
from svip_ros.node import declare, guarded, run
from svip_ros.qos import RELIABLE, SENSOR

MAX_CATCH_UP = 50  # control steps run at most per tick (1 s of the cell)


class StandInDriver(Node):
    def __init__(self) -> None:
        super().__init__("standin_driver")
        p = {
            "config": declare(self, "config", "real_cell.yaml", "driver conventions (config/)"),
            "task": declare(self, "task", "", "the cell task (tasks.yaml; '': the default)"),
            "setup": declare(self, "setup", "id", "the setup the cell stands in"),
            "seed": declare(self, "seed", 0, "its seed"),
            "camera_rate_hz": declare(self, "camera_rate_hz", 10.0, "camera frames per second"),
            "camera_frame": declare(
                self, "camera_frame", "cam_high_color_optical_frame", "the images' frame id"
            ),
            "publish_color": declare(self, "publish_color", True, "render the colour image"),
        }
        self.p = p
        self.cfg = load_real_cell_config(p["config"])
        self.bridge = CellBridge(
            p["setup"], int(p["seed"]), on_limit="clip", task=p["task"] or None
        )
        self.target = self.bridge.cell.command  # the arms' last commands (14)
        self.depth_scale = self.cfg.camera.depth_scale
        self._last_frame = -np.inf
        self.dt = self.bridge.cell.cfg.control_dt
        self.bridge.capture()  # the camera's renderer made now, not in the first steps' time
        self._started, self._steps = self.now(), 0

        self.pub_joints = {
            arm: self.create_publisher(JointState, self.cfg.topic(arm, "joint_states"), RELIABLE)
            for arm in ARMS
        }
        camera = self.cfg.camera
        self.pub_depth = self.create_publisher(Image, camera.depth, RELIABLE)
        self.pub_depth_info = self.create_publisher(CameraInfo, camera.depth_info, RELIABLE)
        self.pub_color = self.create_publisher(Image, camera.color, RELIABLE)
        self.pub_color_info = self.create_publisher(CameraInfo, camera.color_info, RELIABLE)
        self.pub_labels = self.create_publisher(Image, self.cfg.labels_topic, SENSOR)
        for arm in ARMS:
            self.create_subscription(
                JointGroupCommand,
                self.cfg.topic(arm, "commands/joint_group"),
                guarded(self, f"{arm} joint_group")(lambda m, a=arm: self.on_group(a, m)),
                RELIABLE,
            )
            self.create_subscription(
                JointSingleCommand,
                self.cfg.topic(arm, "commands/joint_single"),
                guarded(self, f"{arm} joint_single")(lambda m, a=arm: self.on_single(a, m)),
                RELIABLE,
            )
        self.create_timer(self.dt, guarded(self, "step")(self.on_tick))
        self.get_logger().info(
            f"standing in for arms {self.cfg.namespaces} and camera {camera.depth}: "
            f"setup {p['setup']} seed {p['seed']}"
        )

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_group(self, arm: str, msg: JointGroupCommand) -> None:
        if msg.name != self.cfg.arm_group:
            raise ValueError(f"unknown joint group {msg.name!r} (this arm's: {self.cfg.arm_group})")
        q = conv.finite_vector(msg.cmd, ARM_DOF, f"{arm} group command")
        self.target[ARM_BLOCK[arm].start : ARM_BLOCK[arm].start + ARM_DOF] = q

    def on_single(self, arm: str, msg: JointSingleCommand) -> None:
        if msg.name != self.cfg.gripper_joint:
            raise ValueError(f"unknown joint {msg.name!r} (the gripper: {self.cfg.gripper_joint})")
        motor = conv.finite_vector([msg.cmd], 1, f"{arm} gripper command")[0]
        self.target[GRIPPER[arm]] = opening_from_motor(float(motor), self.cfg.gripper)

    def on_tick(self) -> None:
        # the cell keeps to the wall clock: the control steps due since the last tick (a late
        # timer on a loaded machine), each with the servos following their commands as fast
        # as they may, clipped to the ranges and velocities; a backlog beyond MAX_CATCH_UP
        # steps is dropped (the cell then runs behind the clock, and says so)
        stamp = self.now()
        due = int((stamp - self._started) / self.dt) - self._steps
        if due > MAX_CATCH_UP:
            self._started += (due - MAX_CATCH_UP) * self.dt
            self.get_logger().warning(
                f"{due - MAX_CATCH_UP} control steps dropped: the cell runs behind the clock"
            )
            due = MAX_CATCH_UP
        for _ in range(max(due, 0)):
            self.bridge.submit_action(self.target)
            self.bridge.step()
            self._steps += 1
        if due <= 0:
            return
        q, v = self.bridge.joint_positions(), self.bridge.joint_velocities()
        applied = self.bridge.cell.command
        for arm in ARMS:
            block = ARM_BLOCK[arm]
            state = ArmState(q[block], v[block])
            motor = motor_from_opening(float(applied[GRIPPER[arm]]), self.cfg.gripper)
            names, positions, velocities = driver_joint_state(state, motor, self.cfg)
            msg = JointState(name=names, position=positions, velocity=velocities)
            msg.header = conv.header(stamp, "")
            self.pub_joints[arm].publish(msg)
        if stamp - self._last_frame >= 1.0 / self.p["camera_rate_hz"] - 1e-9:
            self._last_frame = stamp
            self.publish_camera(stamp)

    def publish_camera(self, stamp: float) -> None:
        frame = self.bridge.capture()
        hdr = conv.header(stamp, self.p["camera_frame"])
        units = np.clip(np.round(frame.depth / self.depth_scale), 0, 65535).astype(np.uint16)
        h, w = frame.shape
        info = conv.camera_info(frame.K, w, h, hdr)
        self.pub_depth.publish(conv.image(units, "16UC1", hdr))
        self.pub_depth_info.publish(info)
        if self.p["publish_color"]:
            rgb = self.bridge.capture_color()
            self.pub_color.publish(
                Image(
                    header=hdr,
                    height=h,
                    width=w,
                    encoding="rgb8",
                    step=3 * w,
                    data=np.ascontiguousarray(rgb).tobytes(),
                )
            )
            self.pub_color_info.publish(info)
        self.pub_labels.publish(conv.image(frame.labels, "mono8", hdr))

    def destroy_node(self) -> None:
        self.bridge.close()
        super().destroy_node()


def main() -> int:
    # One thread: the camera's GL context belongs to the thread that made it.
    return run(StandInDriver, threads=1)


if __name__ == "__main__":
    raise SystemExit(main())
