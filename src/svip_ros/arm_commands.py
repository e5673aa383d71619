"""The arms' command inputs of a cell node, the simulated cell's bridge or the real cell's
adapter alike: the policies' 50 Hz `action` stream (std_msgs/Float64MultiArray, 14 numbers) and
one trajectory_msgs/JointTrajectory per arm on `{arm}/joint_trajectory`, each handed to the
node's own submit function. A command it refuses (a ValueError: a limit broken, a malformed
message) is logged and reported on `~/rejected` (std_msgs/String, "<what> rejected: <why>"),
and nothing moves; a bug is reported as an internal error, its traceback logged, so that its
sender is never left waiting.
"""

from __future__ import annotations

import traceback
from collections.abc import Callable

import numpy as np
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg

from svip.action_layout import ARMS
from svip.control import JointTrajectory
from svip_ros import conversions as conv
from svip_ros.node import guarded
from svip_ros.qos import COMMAND, RELIABLE


class ArmCommandInputs:
    def __init__(
        self,
        node: Node,
        submit_action: Callable[[np.ndarray], None],
        submit_trajectory: Callable[[str, JointTrajectory], None],
    ) -> None:
        self.node = node
        self.submit_action = submit_action
        self.submit_trajectory = submit_trajectory
        self.pub_rejected = node.create_publisher(String, "~/rejected", RELIABLE)
        node.create_subscription(
            Float64MultiArray, "action", guarded(node, "action")(self.on_action), COMMAND
        )
        for arm in ARMS:
            node.create_subscription(
                JointTrajectoryMsg,
                f"{arm}/joint_trajectory",
                guarded(node, f"{arm} trajectory")(lambda msg, a=arm: self.on_trajectory(a, msg)),
                COMMAND,
            )

    def reject(self, what: str, exc: Exception) -> None:
        """Log and report on ~/rejected a command that was not applied."""
        if isinstance(exc, ValueError):
            text = f"{what} rejected: {exc}"
        else:
            text = f"{what} rejected: internal error: {type(exc).__name__}: {exc}"
            self.node.get_logger().error(f"{what}: internal error:\n{traceback.format_exc()}")
        self.node.get_logger().error(text)
        self.pub_rejected.publish(String(data=text))

    def on_action(self, msg: Float64MultiArray) -> None:
        try:
            self.submit_action(np.asarray(msg.data, dtype=np.float64))
        except Exception as exc:  # reported, nothing moves
            self.reject("action", exc)

    def on_trajectory(self, arm: str, msg: JointTrajectoryMsg) -> None:
        try:
            self.submit_trajectory(arm, conv.from_joint_trajectory(msg, arm))
        except Exception as exc:  # reported, nothing moves
            self.reject(f"{arm} trajectory", exc)


__all__ = ["ArmCommandInputs"]
