"""Graph test: the bridge and perception nodes as separate processes started by `svip launch`,
talking over DDS with a client in the test process."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import Inbox, bridge_graph, call_service, launched, wait_for
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64MultiArray, String

from svip.cell.setups import sample_setup
from svip_msgs.msg import DetectedObjects
from svip_msgs.srv import GetCellStatus, JudgeTrial, ResetCell
from svip_ros.qos import COMMAND, RELIABLE, SENSOR

pytestmark = pytest.mark.graph

GRAPH = """
graph: {name: cell-test}
nodes:
  - name: sim_bridge
    module: svip_sim_bridge.bridge_node
    params: nodes/sim_bridge.yaml
    parameters: {mode: realtime}
  - name: perception
    module: svip_perception.perception_node
    params: nodes/perception.yaml
"""


@pytest.fixture(scope="class")
def realtime_graph(tmp_path_factory):
    """GRAPH launched once for the tests of TestRealtimeGraph (each resets the cell, or needs
    no particular state): a launch costs seconds of process starts and discovery. launched()
    still checks the clean shutdown, after the class's last test, before the module's other
    graphs start their own bridge on this domain."""
    with launched(GRAPH, tmp_path_factory.mktemp("graph")) as graph:
        yield graph


class TestRealtimeGraph:
    def test_reset_then_perceived_objects_match_the_placement(self, ros_node, realtime_graph):
        objects = Inbox(ros_node, DetectedObjects, "perception/objects", RELIABLE)
        reply = call_service(
            ros_node, ResetCell, "reset_cell", ResetCell.Request(setup="xy-ood", seed=3)
        )
        assert reply.success, reply.message
        placement = sample_setup("xy-ood", 3).object_poses()

        def errors(msg) -> dict[str, float]:
            return {
                o.name: float(
                    np.hypot(o.position.x - placement[o.name].x, o.position.y - placement[o.name].y)
                )
                for o in msg.objects
                if o.name in ("peg", "socket")
            }

        def on_placement():  # frames of the scene before the reset may still be in flight
            msg = objects.latest()
            seen = errors(msg) if msg else {}
            return len(seen) == 2 and max(seen.values()) < 0.01

        wait_for(on_placement, 60, "DetectedObjects with peg and socket on the placement")
        # and every frame since: perception does not wander off it
        first = len(objects.all())
        wait_for(lambda: len(objects.all()) >= first + 5, 30, "five more frames")
        for msg in objects.all()[first:]:
            seen = errors(msg)
            assert set(seen) == {"peg", "socket"}, f"a frame without both objects: {sorted(seen)}"
            for name, error in seen.items():
                assert error < 0.01, f"{name}: centre {error * 100:.1f} cm from the placement"

        # a bad request is answered with an error and the bridge keeps serving
        bad = call_service(
            ros_node, ResetCell, "reset_cell", ResetCell.Request(setup="moon", seed=1)
        )
        assert not bad.success and "moon" in bad.message
        status = call_service(ros_node, GetCellStatus, "get_cell_status", GetCellStatus.Request())
        assert status.success and status.setup == "xy-ood" and status.seed == 3

    def test_bad_commands_are_rejected_and_the_arms_do_not_move(self, ros_node, realtime_graph):
        joints = Inbox(ros_node, JointState, "joint_states", RELIABLE)
        rejected = Inbox(ros_node, String, "sim_bridge/rejected", RELIABLE)
        commands = Inbox(ros_node, Float64MultiArray, "command", RELIABLE)
        action_pub = ros_node.create_publisher(Float64MultiArray, "action", COMMAND)
        reply = call_service(
            ros_node, ResetCell, "reset_cell", ResetCell.Request(setup="id", seed=0)
        )
        assert reply.success
        wait_for(
            lambda: action_pub.get_subscription_count() > 0, 30, "the bridge's action subscription"
        )
        wait_for(joints.latest, 30, "joint states")
        wait_for(commands.latest, 30, "applied commands")
        before = np.array(joints.latest().position)
        applied = np.array(commands.latest().data)
        start = list(applied)
        beyond = list(start)
        beyond[0] = 5.0  # waist far outside its range
        jump = list(start)
        jump[1] += 0.5  # far beyond the per-step velocity limit
        for data, why in (
            ([], "empty"),
            (start[:13], "13 numbers"),
            ([*start[:13], float("nan")], "NaN"),
            (beyond, "joint range"),
            (jump, "velocity"),
        ):
            rejected.clear()
            action_pub.publish(Float64MultiArray(data=[float(v) for v in data]))
            text = wait_for(rejected.latest, 20, f"a rejection of the {why} command").data
            assert "action rejected" in text
        wait_for(lambda: len(joints.messages) > 20, 20, "more joint states")
        # the applied command is still the start command, and the arms stayed where they were
        np.testing.assert_array_equal(np.array(commands.latest().data), applied)
        after = np.array(joints.latest().position)
        np.testing.assert_allclose(after, before, atol=1e-2)
        status = call_service(ros_node, GetCellStatus, "get_cell_status", GetCellStatus.Request())
        assert status.success and status.control_steps > 0  # the cell kept stepping
        verdict = call_service(ros_node, JudgeTrial, "referee/judge_trial", JudgeTrial.Request())
        assert verdict.success and verdict.max_reward == 0 and not verdict.trial_success

    def test_perception_survives_malformed_images(self, ros_node, realtime_graph):
        objects = Inbox(ros_node, DetectedObjects, "perception/objects", RELIABLE)
        depth_pub = ros_node.create_publisher(Image, "top/depth/image_raw", SENSOR)
        wait_for(objects.latest, 60, "DetectedObjects")
        wait_for(lambda: depth_pub.get_subscription_count() > 0, 30, "perception's subscription")
        logged = len(realtime_graph.output())  # the shared graph's log before these images
        for bad in (
            Image(height=4, width=4, encoding="16UC1", step=8, data=b"\x00" * 5),  # too short
            Image(height=0, width=0, encoding="16UC1"),  # empty
            Image(height=2, width=2, encoding="rgb8", step=6, data=b"\x00" * 12),  # wrong kind
        ):
            depth_pub.publish(bad)
        wait_for(
            lambda: "depth: rejected" in realtime_graph.output()[logged:],
            20,
            "perception to log the rejection",
        )
        objects.clear()
        wait_for(objects.latest, 30, "DetectedObjects after the bad images")


LOCKSTEP = GRAPH.replace("{mode: realtime}", "{mode: lockstep}")


def test_lockstep_bridge_follows_a_trajectory_and_counts_actions(ros_node, tmp_path) -> None:
    from trajectory_msgs.msg import JointTrajectory

    from svip.control import JointTrajectory as CoreTrajectory
    from svip_ros import conversions as conv

    joints = Inbox(ros_node, JointState, "joint_states", RELIABLE)
    traj_pub = ros_node.create_publisher(JointTrajectory, "right/joint_trajectory", COMMAND)
    action_pub = ros_node.create_publisher(Float64MultiArray, "action", COMMAND)
    with launched(LOCKSTEP, tmp_path):
        assert call_service(
            ros_node, ResetCell, "reset_cell", ResetCell.Request(setup="id", seed=1)
        ).success
        status = call_service(ros_node, GetCellStatus, "get_cell_status", GetCellStatus.Request())
        assert status.control_steps == 0
        # lock-stepped: nothing to do, so the simulation does not advance while the idle bridge
        # re-publishes its state (every 0.2 s)
        seen = len(joints.all())
        wait_for(lambda: len(joints.all()) >= seen + 5, 30, "five idle joint states")
        status = call_service(ros_node, GetCellStatus, "get_cell_status", GetCellStatus.Request())
        assert status.control_steps == 0
        wait_for(lambda: traj_pub.get_subscription_count() > 0, 30, "the trajectory subscription")
        start = np.array([0.0, -0.96, 1.16, 0.0, -0.3, 0.0, 0.5])
        goal = start + np.array([0.4, 0.2, -0.2, 0.0, 0.2, 0.0, 0.5])
        traj = CoreTrajectory.from_path(np.stack([start, goal]), max_velocity=np.r_[[1.0] * 6, 5.0])
        traj_pub.publish(conv.joint_trajectory("right", traj))

        def arrived():
            msg = joints.latest()
            return msg is not None and np.allclose(msg.position[7:13], goal[:6], atol=0.03)

        wait_for(arrived, 60, "the right arm at the trajectory's goal")

        def settled():  # lock-stepped: the simulation stops once the arm has settled
            status = call_service(
                ros_node, GetCellStatus, "get_cell_status", GetCellStatus.Request()
            )
            return None if status.busy_arms else status

        steps = wait_for(settled, 30, "the simulation to stop after the trajectory")
        expected = traj.duration / 0.02  # then up to 1 s of settling onto the goal
        assert expected <= steps.control_steps <= expected + 50
        command = list(np.array(joints.latest().position))
        for _ in range(5):
            action_pub.publish(Float64MultiArray(data=command))

        def stepped():
            status = call_service(
                ros_node, GetCellStatus, "get_cell_status", GetCellStatus.Request()
            )
            return status if status.control_steps >= steps.control_steps + 5 else None

        wait_for(stepped, 30, "five steps for the five actions")
        seen = len(joints.all())  # ... and no more while idle
        wait_for(lambda: len(joints.all()) >= seen + 5, 30, "five idle joint states")
        after = call_service(ros_node, GetCellStatus, "get_cell_status", GetCellStatus.Request())
        assert after.control_steps == steps.control_steps + 5


REALISTIC_GRAPH = bridge_graph(
    "cell-realistic-test", mode="lockstep", perception_profile="realistic"
)


def test_a_realistic_bridge_publishes_the_calibrated_camera_pose(ros_node, tmp_path) -> None:
    """The image comes from the true camera; /top/camera_pose is the pose the robot holds from
    calibration, off the true one by the trial's drawn error (svip.perception.profiles)."""
    from geometry_msgs.msg import PoseStamped

    from svip.cell.bridge import CellBridge
    from svip.perception.settings import load_perception_config
    from svip_ros import conversions as conv

    config = load_perception_config()
    bridge = CellBridge("xy-ood", 7)
    try:
        true_pose = bridge.capture().T_world_cam
    finally:
        bridge.close()
    offset = config.trial_camera(config.profile("realistic"), 7).extrinsics_offset
    calibrated = true_pose @ offset
    poses = Inbox(ros_node, PoseStamped, "top/camera_pose", RELIABLE)
    with launched(REALISTIC_GRAPH, tmp_path):
        reply = call_service(
            ros_node, ResetCell, "reset_cell", ResetCell.Request(setup="xy-ood", seed=7)
        )
        assert reply.success, reply.message

        def calibrated_pose():
            msg = poses.latest()
            if msg is None:
                return None
            T = conv.matrix_from_pose(msg.pose, "camera pose")
            return msg if np.allclose(T, calibrated, atol=1e-6) else None

        msg = wait_for(calibrated_pose, 60, "the calibrated camera pose of seed 7")
        T = conv.matrix_from_pose(msg.pose, "camera pose")
        assert np.linalg.norm(T[:3, 3] - true_pose[:3, 3]) > 1e-5  # not the true one
