"""Graph test: a scene graph monitor SIGKILLed while its held account holds an object is
restarted by `svip launch` and reports the same holding (issue #13 item 3): the restarted
monitor restores the account its predecessor saved in its state folder for the cell's episode
and reports AtGrasp at the saved grasp though perception's box of the object has strayed from
the fingers (its own builder alone reads no AtGrasp there); a new episode ends the account.

The monitor is fed from this test: the joints (the start pose, the left gripper's opening) and
perception's objects as a peg seen resting away from the grippers, then between the left
fingers, then 8 cm across from them at their height."""

from __future__ import annotations

import json
import os
import signal

import numpy as np
import pytest
from conftest import Inbox, launched, wait_for
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from svip.action_layout import GRIPPER, with_grippers
from svip.bags.episode import ObjectSample
from svip.cell.cell_config import cell_config
from svip.cell.kinematics import gripper_poses
from svip.scene_graph.held_state import FILE_NAME
from svip_msgs.msg import DetectedObjects, SceneGraph
from svip_ros import conversions as conv
from svip_ros.cell_topics import EPISODE_TOPIC
from svip_ros.qos import LATCHED, RELIABLE

pytestmark = pytest.mark.graph

# the monitor alone, restarted by the launcher (its state folder kept across the restart)
GRAPH = """
graph: {restart_delay_s: 0.2, name: monitor-restart-test}
nodes:
  - {name: scene_graph_monitor, on_exit: restart, params: nodes/scene_graph_monitor.yaml,
     module: svip_perception.scene_graph_monitor,
     parameters: {wait_for_objects: false, publish_rate_hz: 2.0}}
"""
HALF = np.array([0.06, 0.01, 0.01])  # a peg lying down
CLOSED_ON_PEG = 0.32  # the left gripper's opening on the peg (scene_graph.yaml grasp)


class Feed:
    """The monitor's inputs, one tick (objects, then the joints, stamped alike) per call."""

    def __init__(self, node) -> None:
        self.joints = node.create_publisher(JointState, "joint_states", RELIABLE)
        self.objects = node.create_publisher(DetectedObjects, "perception/objects", RELIABLE)
        self.episode = node.create_publisher(String, EPISODE_TOPIC, LATCHED)
        arm = np.asarray(cell_config().start_arm, dtype=np.float64)
        self.q = with_grippers(np.concatenate([arm, arm]), 1.0)
        self.left = gripper_poses(self.q)["left"].position
        self.t = 0.0

    def tick(self, peg: np.ndarray, opening: float) -> None:
        self.t += 0.05
        q = self.q.copy()
        q[GRIPPER["left"]] = opening
        sample = ObjectSample(np.asarray(peg, dtype=float), HALF, 0.0, 100)
        self.objects.publish(conv.detected_objects(conv.header(self.t), {"peg": sample}))
        self.joints.publish(conv.cell_joint_state(self.t, q, np.zeros(14)))


def held(msg: SceneGraph | None) -> np.ndarray | None:
    """The pose (7,) of AtGrasp(left, peg) in a scene graph message, None without it."""
    for edge in [] if msg is None else msg.edges:
        if (edge.predicate, edge.parent, edge.child) == ("AtGrasp", "left", "peg"):
            position, quat = conv.from_pose(edge.pose)
            return np.concatenate([position, quat])
    return None


def test_a_restarted_monitor_holds_what_its_predecessor_held(ros_node, tmp_path):
    with launched(GRAPH, tmp_path) as graph:
        feed = Feed(ros_node)
        graphs = Inbox(ros_node, SceneGraph, "scene_graph", LATCHED)
        feed.episode.publish(String(data="0123456789abcdef"))
        wait_for(lambda: feed.joints.get_subscription_count() > 0, 60, "the monitor's inputs")
        rest = np.array([feed.left[0] + 0.25, feed.left[1], HALF[2]])  # on the table, clear
        wait_for(
            lambda: feed.tick(rest, 1.0) or _rests(graphs.latest()), 60, "the peg seen resting"
        )
        for _ in range(10):  # more resting views than the account keeps
            feed.tick(rest, 1.0)
        at_fingers = feed.left.copy()
        wait_for(
            lambda: feed.tick(at_fingers, CLOSED_ON_PEG) or held(graphs.latest()) is not None,
            60,
            "AtGrasp(left, peg) at the pick",
        )
        saved = tmp_path / "logs" / "state" / "scene_graph_monitor" / FILE_NAME

        def saved_grasp() -> list | None:
            try:
                doc = json.loads(saved.read_text())
            except (OSError, ValueError):  # not there yet
                return None
            grasp = doc["grasps"].get("peg")
            return grasp["grasp"] if doc["episode"] == "0123456789abcdef" and grasp else None

        grasp = np.array(wait_for(saved_grasp, 30, f"the grasp saved in {saved}"))

        pid = graph.pid("scene_graph_monitor")
        os.kill(pid, signal.SIGKILL)
        wait_for(lambda: graph.pid("scene_graph_monitor") not in (None, pid), 60, "a restart")
        before = len(graphs.all())
        # perception's box off the fingers, across the peg: 7 cm from the gripper's centre
        strayed = feed.left + np.array([0.0, 0.08, 0.0])

        def restored_holding() -> list[np.ndarray]:
            feed.tick(strayed, CLOSED_ON_PEG)
            after = graphs.all()[before:]
            pose = held(after[-1]) if after else None
            return [] if pose is None else [pose]

        (pose,) = wait_for(restored_holding, 90, "the restarted monitor's AtGrasp(left, peg)")
        assert np.allclose(pose, grasp, atol=1e-6), (pose, grasp)
        assert "restored the held account" in graph.node_log("scene_graph_monitor")
        # the same inputs in another episode: no account, and the builder reads no AtGrasp
        feed.episode.publish(String(data="fedcba9876543210"))
        wait_for(
            lambda: feed.tick(strayed, CLOSED_ON_PEG) or held(graphs.latest()) is None,
            60,
            "no AtGrasp(left, peg) in another episode",
        )
        doc = json.loads(saved.read_text())
        assert doc["episode"] == "fedcba9876543210" and doc["grasps"] == {}
        assert graph.exits() == {"scene_graph_monitor": 1}


def _rests(msg: SceneGraph | None) -> bool:
    return msg is not None and any((e.predicate, e.child) == ("AtPose", "peg") for e in msg.edges)
