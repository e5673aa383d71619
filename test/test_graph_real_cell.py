"""Graph test: the real cell's graph (config/graphs/aloha_real.yaml, every node as the file has
it) against the stand-in driver (svip_standin.aloha_driver), which speaks only what the real
drivers speak: the Interbotix arms' joint states and joint-group / single-joint commands per
arm namespace, the RealSense camera's aligned depth, colour and camera infos, and a segmentation
model's labels. Each node its own process started by `svip launch`, over DDS; the test's own
messages reach the adapter as the drivers' and the graph's would."""

from __future__ import annotations

import time

import numpy as np
import pytest
import yaml
from conftest import (
    ROOT,
    Inbox,
    action_result,
    answered_action_client,
    call_service,
    launched,
    wait_for,
)
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64MultiArray, String
from test_graph_interfaces import (
    DOC,
    Row,
    cells,
    parse_reference,
    settled,
    ticked,
    untyped,
)
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from interbotix_xs_msgs.msg import JointGroupCommand, JointSingleCommand
from svip.cell.env import Cell
from svip.real_cell.settings import load_real_cell_config
from svip_msgs.action import ExecutePlan
from svip_msgs.msg import DetectedObjects
from svip_msgs.srv import GetCellStatus, ResetCell
from svip_ros import conversions as conv
from svip_ros.qos import COMMAND, RELIABLE, SENSOR

pytestmark = pytest.mark.graph

CFG = load_real_cell_config()
STANDIN = {
    "name": "standin_driver",
    "module": "svip_standin.aloha_driver",
    "parameters": {"setup": "id", "seed": 0},
}


# A table region the plan moves the socket into, for the planner (its `regions`) and the scene
# graph monitor (a scene_graph.yaml with it); the socket of setup id seed 0 stands at x -0.18,
# y 0.45
SPOT = {"name": "spot", "x": -0.15, "y": 0.33, "z": 0.0, "half_x": 0.04, "half_y": 0.04}


def real_cell_graph(folder) -> str:
    """aloha_real.yaml as it is, the stand-in driver beside its nodes, SPOT a region of the
    planner and the monitor."""
    spec = yaml.safe_load((ROOT / "config" / "graphs" / "aloha_real.yaml").read_text())
    spec["graph"]["name"] = "real-cell-test"
    spec["nodes"].insert(0, STANDIN)
    scene_graph = yaml.safe_load((ROOT / "config" / "scene_graph.yaml").read_text())
    scene_graph["regions"] = [*scene_graph.get("regions", []), {**SPOT, "container": False}]
    monitor_config = folder / "scene_graph.yaml"
    monitor_config.write_text(yaml.safe_dump(scene_graph))
    region = "{name}:{x},{y},{half_x},{half_y}".format(**SPOT)
    for node in spec["nodes"]:
        extra = {
            "planner": {"regions": [region]},
            "scene_graph_monitor": {"config": str(monitor_config)},
        }.get(node["name"], {})
        node["parameters"] = {**node.get("parameters", {}), **extra}
    return yaml.safe_dump(spec)


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    folder = tmp_path_factory.mktemp("graph")
    with launched(real_cell_graph(folder), folder) as handle:
        yield handle


@pytest.fixture(scope="module")
def driver_commands(module_ros_node, graph):
    """Every command the adapter sent to the left arm's driver while the module ran."""
    return Inbox(
        module_ros_node, JointGroupCommand, CFG.topic("left", "commands/joint_group"), COMMAND
    )


def status(node) -> GetCellStatus.Response:
    return call_service(node, GetCellStatus, "get_cell_status", GetCellStatus.Request(), 60)


def test_the_adapter_serves_the_cell_from_the_drivers(module_ros_node, graph, driver_commands):
    joints = Inbox(module_ros_node, JointState, "joint_states", RELIABLE)
    objects = Inbox(module_ros_node, DetectedObjects, "perception/objects", RELIABLE)
    msg = wait_for(joints.latest, 120, "the adapter's /joint_states")
    assert list(msg.name) == conv.JOINT_NAMES
    seen = wait_for(objects.latest, 120, "perception's objects from the adapter's frames")
    assert {o.name for o in seen.objects} >= {"peg", "socket"}
    first = status(module_ros_node)
    assert first.success and first.setup == "real"
    wait_for(lambda: status(module_ros_node).control_steps > first.control_steps, 60, "steps")
    command = wait_for(driver_commands.latest, 60, "a joint-group command to the driver")
    assert command.name == CFG.arm_group and len(command.cmd) == 6
    # the graph cannot reset a real cell: it says so, and the cell goes on
    reply = call_service(module_ros_node, ResetCell, "reset_cell", ResetCell.Request(setup="id"))
    assert not reply.success and "not reset" in reply.message


def adapter_reference() -> list[Row]:
    """The rows of docs/interfaces.md's `cell_adapter` table."""
    section = DOC.read_text().split("### `cell_adapter`", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        if not line.startswith("|") or line.startswith("|---") or cells(line)[0] == "role":
            continue
        row = cells(line)
        (name,), (kind,), profile = ticked(row[1]), ticked(row[2]), ticked(row[3])
        rows.append(Row("cell_adapter", row[0], name, kind, profile[0] if profile else ""))
    return rows


def test_the_adapter_has_every_documented_interface_and_no_other(module_ros_node, graph):
    reference = adapter_reference()
    qos = parse_reference(DOC.read_text()).qos
    expected = untyped(reference)
    assert len(expected) > 20
    rows, _ = settled(module_ros_node, expected, {"cell_adapter"}, timeout=120)
    problems = [f"documented, not in the graph: {r}" for r in sorted(expected - rows, key=str)]
    problems += [f"in the graph, not documented: {r}" for r in sorted(rows - expected, key=str)]
    for row in reference:
        if row.role == "publisher":
            infos = module_ros_node.get_publishers_info_by_topic(row.name)
        elif row.role == "subscriber":
            infos = module_ros_node.get_subscriptions_info_by_topic(row.name)
        else:
            continue
        for info in (i for i in infos if i.node_name == "cell_adapter"):
            got = (info.qos_profile.reliability, info.qos_profile.durability)
            if got != qos[row.qos]:
                problems.append(f"QoS of {row}: the graph has {got[0].name}, {got[1].name}")
    assert not problems, "docs/interfaces.md and the adapter differ:\n" + "\n".join(problems)


def test_commands_beyond_the_limits_are_refused_and_nothing_moves(module_ros_node, graph):
    rejected = Inbox(module_ros_node, String, "cell_adapter/rejected", RELIABLE)
    commands = Inbox(module_ros_node, Float64MultiArray, "command", RELIABLE)
    left = module_ros_node.create_publisher(JointTrajectory, "left/joint_trajectory", COMMAND)
    action = module_ros_node.create_publisher(Float64MultiArray, "action", COMMAND)
    wait_for(lambda: left.get_subscription_count() > 0, 60, "the adapter's trajectory topic")
    wait_for(lambda: action.get_subscription_count() > 0, 60, "the adapter's action topic")
    applied = np.array(wait_for(commands.latest, 60, "the applied command").data)
    q = applied[:6]

    def trajectory(*points: tuple[float, list[float]]) -> JointTrajectory:
        msg = JointTrajectory(joint_names=conv.arm_joint_names("left")[:6])
        for t, positions in points:
            sec = int(t)
            point = JointTrajectoryPoint(positions=[float(v) for v in positions])
            point.time_from_start.sec, point.time_from_start.nanosec = sec, int((t - sec) * 1e9)
            msg.points.append(point)
        return msg

    beyond_range = trajectory((0.0, q), (2.0, [5.0, *q[1:]]))
    too_fast = trajectory((0.0, q), (0.1, [q[0] + 0.5, *q[1:]]))  # the waist, 5 rad/s
    beyond = applied.copy()
    beyond[0] = 5.0
    for send, why, words in (
        (lambda: left.publish(beyond_range), "a waist beyond its range", "leaves its joint range"),
        (lambda: left.publish(too_fast), "a trajectory too fast", "slow it down"),
        (lambda: action.publish(Float64MultiArray(data=beyond.tolist())), "an action", "outside"),
    ):
        rejected.clear()
        send()
        text = wait_for(rejected.latest, 30, f"the refusal of {why}").data
        assert words in text, text
    # the adapter's 50 Hz commands go on meanwhile: the next 50 after the refusals, none moved
    since = len(commands.all())
    wait_for(lambda: len(commands.all()) >= since + 50, 60, "50 more of the adapter's commands")
    for command in commands.all()[since:]:
        np.testing.assert_allclose(np.array(command.data), applied, atol=1e-9)
    assert status(module_ros_node).busy_arms == []


def test_the_adapter_survives_bad_messages(module_ros_node, graph):
    pub = module_ros_node.create_publisher
    driver = pub(JointState, CFG.topic("left", "joint_states"), SENSOR)
    depth = pub(Image, CFG.camera.depth, SENSOR)
    info = pub(CameraInfo, CFG.camera.depth_info, SENSOR)
    labels = pub(Image, CFG.labels_topic, SENSOR)
    right = pub(JointTrajectory, "right/joint_trajectory", COMMAND)
    for p in (driver, depth, info, labels, right):
        wait_for(lambda p=p: p.get_subscription_count() > 0, 60, f"the adapter on {p.topic_name}")
    logged = len(graph.node_log("cell_adapter"))
    now = conv.to_stamp(time.time())
    names = [*CFG.joints, "gripper", "left_finger", "right_finger"]
    for msg in (
        JointState(name=names[1:], position=[0.0] * 8),  # no waist
        JointState(name=names, position=[0.0] * 8),  # a position missing
        JointState(name=names, position=[float("nan")] * 9),
    ):
        msg.header.stamp = now
        driver.publish(msg)
    driver.publish(JointState(name=names, position=[0.0] * 9))  # stamped 0: before the start
    depth.publish(Image(header=conv.header(0.0), height=2, width=2, encoding="rgb8"))
    short = Image(height=4, width=4, encoding="16UC1", step=8, data=b"\x00" * 5)
    short.header.stamp = now
    depth.publish(short)
    info.publish(CameraInfo(width=0, height=0))
    labels.publish(Image(height=2, width=2, encoding="16UC1", step=4, data=b"\x00" * 8))
    right.publish(JointTrajectory(joint_names=["right_waist"]))
    right.publish(JointTrajectory(joint_names=conv.arm_joint_names("right")[:6]))  # no points
    expected = (
        "lacks ['waist']",
        "9 joint names but 8 positions",
        "non-finite values",
        "before the adapter's start",
        "expected 16UC1",
        "do not fit",
        "image size 0x0",
        "expected mono8",
        "joint_names must be",
        "no points",
    )

    def all_logged() -> bool:
        text = graph.node_log("cell_adapter")[logged:]
        return all(e in text for e in expected)

    wait_for(all_logged, 60, f"the adapter to log each bad message ({expected})")
    # it still serves: joint states, frames (perception's objects), its status
    joints = Inbox(module_ros_node, JointState, "joint_states", RELIABLE)
    objects = Inbox(module_ros_node, DetectedObjects, "perception/objects", RELIABLE)
    wait_for(lambda: len(joints.all()) > 10, 60, "joint states after the bad messages")
    wait_for(objects.latest, 60, "frames after the bad messages")
    assert status(module_ros_node).success
    assert "cell_adapter" not in graph.exits()


def test_a_plan_runs_on_the_real_cells_graph(module_ros_node, graph, driver_commands):
    probe = ExecutePlan.Goal(goal="(Levitate peg)")
    client = answered_action_client(module_ros_node, ExecutePlan, "execute_plan", probe, 180)
    singles = Inbox(
        module_ros_node, JointSingleCommand, CFG.topic("left", "commands/joint_single"), COMMAND
    )
    before = status(module_ros_node).control_steps
    feedback: list = []
    # replans allowed beyond executive.yaml's 2: before the adapter's longer settle, at a load
    # average of 13-17, a place was seen 5-12 cm off the spot in 3 of 8 runs and replanned (once
    # the third attempt failed too); in the 3 runs since, none
    goal = ExecutePlan.Goal(goal="(On socket spot)", seed=0, max_replans=5)
    accepted, result = action_result(client, goal, 400, feedback)
    assert accepted
    print(f"execute_plan: {result.message}; feedback {[f.status for f in feedback]}")
    print(f"executed: {[s.action for s in result.executed_plan.steps]}")
    print(f"failed steps: {[f.message for f in feedback if f.status == 'failed']}")
    assert result.success, result.message
    assert result.steps_executed >= 2
    assert any(f.status == "confirmed" for f in feedback)  # the monitor saw each step done
    assert status(module_ros_node).control_steps > before
    # what the driver was told: the arm moved, within the cell's joint ranges, and the gripper
    # closed on the socket (its motor commanded toward closed)
    limits = Cell().limits
    sent = np.array([m.cmd for m in driver_commands.all()])
    assert np.ptp(sent, axis=0).max() > 0.1
    tol = limits.tolerance + 1e-6  # float32 on the wire
    assert np.all(sent >= limits.lower["left"] - tol) and np.all(sent <= limits.upper["left"] + tol)
    motors = np.array([m.cmd for m in singles.all()])
    print(f"gripper motor: {motors.min():.3f} .. {motors.max():.3f} rad, last {motors[-1]:.3f}")
    g = CFG.gripper
    assert motors.min() < g.motor_closed + 0.3 and motors.max() > g.motor_open - 0.3
    # and the socket is seen where the goal put it
    objects = Inbox(module_ros_node, DetectedObjects, "perception/objects", RELIABLE)
    seen = wait_for(
        lambda: next((o for o in (objects.latest() or DetectedObjects()).objects
                      if o.name == "socket"), None),
        60,
        "the socket perceived after the plan",
    )  # fmt: skip
    assert abs(seen.position.x - SPOT["x"]) <= SPOT["half_x"], seen.position
    assert abs(seen.position.y - SPOT["y"]) <= SPOT["half_y"], seen.position
