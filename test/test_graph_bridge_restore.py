"""Graph test: a bridge SIGKILLed after its arms moved away from the start pose is restarted by
`svip launch` and comes back in the state it had (issue #13 item 3): the joint states after the
restart are where they were, not the start pose; the episode is the same (its token restored
once), the clock did not go back, and the restored bridge takes the next trajectory from
where the arms hold."""

from __future__ import annotations

import json
import os
import re
import signal

import numpy as np
import pytest
from conftest import Inbox, call_resent, launched, wait_for
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory as TrajectoryMsg

from svip.action_layout import ARM_JOINTS
from svip.cell.bridge_state import FILE_NAME
from svip.cell.cell_config import cell_config
from svip.control import JointTrajectory
from svip_msgs.srv import GetCellStatus, ResetCell
from svip_ros import conversions as conv
from svip_ros.qos import COMMAND, RELIABLE

pytestmark = pytest.mark.graph

GRAPH = """
graph: {name: bridge-restore-test, restart_delay_s: 0.2}
nodes:
  - name: sim_bridge
    module: svip_sim_bridge.bridge_node
    params: nodes/sim_bridge.yaml
    parameters: {mode: lockstep}
    on_exit: restart
"""
TOLERANCE = 1e-3  # rad (normalized for the grippers): the arms held still across the restart


def bridge_pid(graph) -> int:
    return int(re.findall(r"\[launch\] started sim_bridge \(\S+\) pid (\d+)", graph.output())[-1])


def status(node) -> GetCellStatus.Response:
    reply = call_resent(node, GetCellStatus, "get_cell_status", GetCellStatus.Request())
    assert reply.success, reply.message
    return reply


def joints_after(inbox: Inbox, t: float) -> list[float] | None:
    """The latest joint state stamped at or after simulated time `t` (14 numbers)."""
    msg = inbox.latest()
    if msg is None or conv.from_stamp(msg.header.stamp) < t - 1e-9:
        return None
    return conv.from_joint_state(msg, conv.JOINT_NAMES).tolist()


def run_left(node, pub, inbox, start: np.ndarray, goal: np.ndarray) -> GetCellStatus.Response:
    """A 1.5 s trajectory of the left arm from `start` to `goal`; the status once it has run
    and the arm settled."""
    before = status(node)
    pub.publish(conv.joint_trajectory("left", JointTrajectory([0.0, 1.5], [start, goal])))

    def ran():
        s = status(node)
        return s if s.control_steps >= before.control_steps + 75 and not s.busy_arms else None

    return wait_for(ran, 120, "the left trajectory run and settled", interval=0.2)


def test_a_restarted_bridge_comes_back_where_its_arms_were(ros_node, tmp_path):
    with launched(GRAPH, tmp_path) as graph:
        joints = Inbox(ros_node, JointState, "joint_states", RELIABLE)
        pub = ros_node.create_publisher(TrajectoryMsg, "left/joint_trajectory", COMMAND)
        reply = call_resent(
            ros_node, ResetCell, "reset_cell", ResetCell.Request(setup="xyh-ood", seed=7003)
        )
        assert reply.success, reply.message
        home = np.asarray(cell_config().start_arm, dtype=np.float64)
        away = home + np.array([0.4, -0.3, 0.3, 0.0, 0.2, 0.0])
        wait_for(lambda: pub.get_subscription_count() > 0, 30, "the bridge's trajectory input")
        moved = run_left(ros_node, pub, joints, home, away)
        before = np.array(wait_for(lambda: joints_after(joints, moved.time), 30, "the joints"))
        assert np.abs(before[ARM_JOINTS["left"]] - away).max() < 0.02, before
        # the state the cell rests in is saved (a lock-stepped bridge saves it when it goes idle)
        saved = tmp_path / "logs" / "state" / "sim_bridge" / FILE_NAME

        def saved_steps() -> int:
            try:
                return json.loads(saved.read_text())["record"]["control_steps"]
            except (OSError, ValueError, KeyError):  # not there yet, or being replaced
                return -1

        wait_for(lambda: saved_steps() == moved.control_steps, 30, f"{saved} at rest")

        pid = bridge_pid(graph)
        os.kill(pid, signal.SIGKILL)
        wait_for(lambda: bridge_pid(graph) != pid, 60, "the bridge restarted")
        back = wait_for(
            lambda: (s := status(ros_node)).episode != moved.episode and s, 90, "the new bridge"
        )
        assert back.episode == f"{moved.episode}+1", (moved.episode, back.episode)
        assert (back.setup, back.seed) == ("xyh-ood", 7003)
        assert back.time > moved.time and back.control_steps > moved.control_steps
        after = wait_for(
            lambda: joints_after(joints, back.time), 30, "the restored bridge's joints"
        )
        jump = np.abs(after - before).max()
        print(f"restored: t {moved.time:.2f} -> {back.time:.2f} s, largest joint change {jump:.2e}")
        assert jump < TOLERANCE, (before, after)
        assert np.abs(after[ARM_JOINTS["left"]] - home).max() > 0.2  # not the start pose
        assert "restored the saved cell state" in graph.output()
        # it carries on: a trajectory from where the arm holds runs (a jump would be rejected)
        done = run_left(ros_node, pub, joints, after[ARM_JOINTS["left"]], home)
        final = np.array(wait_for(lambda: joints_after(joints, done.time), 30, "the joints"))
        assert np.abs(final[ARM_JOINTS["left"]] - home).max() < 0.02
        assert graph.exits() == {"sim_bridge": 1}
