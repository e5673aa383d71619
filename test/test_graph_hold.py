"""Graph test: the hold after a skill (RosCell.hold with the skill's step count). A
lock-stepped bridge steps once per action it receives; the policy runner's last actions may
still be on their way (or queued in the bridge) when it reports its end. A hold made from
the command heard then is refused as a jump, or its trajectory is cleared by the next action
(svip.control.mux): the next trajectory, from the measured joints, then jumps."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from conftest import bridge_graph, call_service, launched, wait_for
from std_msgs.msg import Float64MultiArray

from svip.action_layout import ARM_BLOCK
from svip.cell.cell_config import cell_config
from svip_msgs.srv import GetCellStatus, ResetCell
from svip_ros.qos import COMMAND

pytestmark = pytest.mark.graph

GRAPH = bridge_graph("hold-test", mode="lockstep", perception_profile="ideal")
ACTIONS = 75  # 1.5 s of a 50 Hz stream: longer than a hold's three attempts 0.2 s apart


@pytest.fixture(scope="module")
def graph(tmp_path_factory, ros_domain):
    with launched(GRAPH, tmp_path_factory.mktemp("graph")) as handle:
        yield handle


def test_a_hold_after_a_skill_waits_for_the_actions_still_on_their_way(module_ros_node, graph):
    """The left waist swung out and back by a 50 Hz action stream that is still arriving when
    the hold is asked for: the hold waits until the bridge has stepped every action, is not
    refused, and leaves the bridge's command on the measured joints."""
    from svip_planner.ros_cell import RosCell, RosCellSettings

    node = module_ros_node
    reply = call_service(node, ResetCell, "reset_cell", ResetCell.Request(setup="id", seed=3))
    assert reply.success, reply.message
    limits = tuple(float(v) for v in cell_config().velocity_limits)
    cell = RosCell(node, RosCellSettings(velocity_limits=limits))
    before = int(cell.status().control_steps)
    cell.joint_positions()

    def heard():
        cell._read()
        return cell.command is not None

    wait_for(heard, 10, "the bridge's command (re-published every 0.2 s idle)")
    base = cell.command.copy()
    waist = ARM_BLOCK["left"].start
    pub = node.create_publisher(Float64MultiArray, "action", COMMAND)
    sent = threading.Event()

    def stream() -> None:
        action = base.copy()
        for k in range(ACTIONS):
            action[waist] += 0.02 if k < ACTIONS // 2 else -0.02
            pub.publish(Float64MultiArray(data=action.tolist()))
            time.sleep(0.02)  # the runner's 50 Hz
        sent.set()

    streamer = threading.Thread(target=stream, daemon=True)
    streamer.start()
    try:
        cell.hold(steps=before + ACTIONS)
        assert sent.is_set(), "the hold was made while the actions were still coming"
        status = call_service(node, GetCellStatus, "get_cell_status", GetCellStatus.Request())
        assert status.control_steps >= before + ACTIONS
        q = cell.joint_positions()
        cell._read()
        part = slice(waist, waist + 6)
        # the bridge's command on the arm (the hold ran last), not the stream's last action
        np.testing.assert_allclose(cell.command[part], q[part], atol=0.02)
    finally:
        streamer.join(timeout=10)
        node.destroy_publisher(pub)
