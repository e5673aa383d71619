"""Graph test: frames are honoured. A cloud in the camera's optical frame is brought into the
world by the calibrated camera pose the bridge publishes (/top/camera_pose), an unknown frame
is refused naming it: get_switching_condition answers the same samples for the same clouds
given in the world and in the camera's frame (and other samples for camera-frame points read
as world ones), and the policy runner and the scene graph monitor take camera-frame clouds and
log a cloud of an unknown frame as refused. The bridge (lock-stepped), the monitor, the learned
service and the runner run as config/graphs/cell.yaml starts them."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from conftest import ROOT, Inbox, call_service, launched, wait_for
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import PointCloud2

from svip_msgs.msg import MonitorProgress
from svip_msgs.srv import GetSwitchingCondition
from svip_ros import conversions as conv
from svip_ros.qos import RELIABLE, SENSOR

pytestmark = pytest.mark.graph

# in cell.yaml's order
NODES = ("sim_bridge", "scene_graph_monitor", "policy_runner", "switching_conditions")
CAMERA = "top_camera_optical_frame"
TIMEOUT = 300.0  # generous: the CI machine has 2 loaded cores


def frames_graph() -> str:
    cell = yaml.safe_load((ROOT / "config" / "graphs" / "cell.yaml").read_text())
    nodes = [n for n in cell["nodes"] if n["name"] in NODES]
    assert [n["name"] for n in nodes] == list(NODES)
    for n in nodes:
        if n["name"] == "sim_bridge":
            n["parameters"] = {**n.get("parameters", {}), "mode": "lockstep"}
    return yaml.safe_dump({"graph": {"name": "frames-test"}, "nodes": nodes})


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    with launched(frames_graph(), tmp_path_factory.mktemp("graph")) as handle:
        yield handle


def box_cloud(centre, n: int = 200, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.asarray(centre) + rng.uniform(-1, 1, (n, 3)) * [0.05, 0.012, 0.012]


SCENE = {"peg": box_cloud([0.12, 0.45, 0.02]), "socket": box_cloud([-0.12, 0.5, 0.02], seed=1)}


def camera_pose(node) -> np.ndarray:
    """T_world_cam as the bridge publishes it (with each frame; idle, every second)."""
    inbox = Inbox(node, PoseStamped, "top/camera_pose", RELIABLE)
    msg = wait_for(inbox.latest, TIMEOUT, "/top/camera_pose")
    assert msg.header.frame_id == "world"
    return conv.matrix_from_pose(msg.pose)


def request(clouds: dict[str, np.ndarray], frame: str) -> GetSwitchingCondition.Request:
    hdr = conv.header(0.0, frame)
    return GetSwitchingCondition.Request(
        skill="insert",
        object_names=list(clouds),
        object_clouds=[conv.cloud(c, None, hdr) for c in clouds.values()],
        num_samples=3,
        seed=11,
    )


def answer(node, req) -> GetSwitchingCondition.Response:
    return call_service(node, GetSwitchingCondition, "get_switching_condition", req, TIMEOUT)


def answer_once_posed(node, req) -> GetSwitchingCondition.Response:
    """The reply once the service has a camera pose: until its on-demand reader has taken one
    from /top/camera_pose it answers, rightly, that the frame's pose is not known yet."""
    replies = []

    def posed() -> bool:
        replies.append(answer(node, req))
        return "is not known yet" not in replies[-1].message

    wait_for(posed, TIMEOUT, "the service's camera pose", 0.5)
    return replies[-1]


def trajectories(reply) -> np.ndarray:
    """Every sample's object positions (samples, objects, H, 3)."""
    assert reply.success, reply.message
    samples = [conv.from_switching_condition(s) for s in reply.samples]
    return np.array([[t[2] for t in trajs] for _, _, trajs in samples])


def in_camera(points: np.ndarray, T: np.ndarray) -> np.ndarray:
    return (points - T[:3, 3]) @ T[:3, :3]


def test_a_camera_frame_cloud_is_sampled_as_the_same_world_cloud(ros_node, graph) -> None:
    T = camera_pose(ros_node)
    world = trajectories(answer(ros_node, request(SCENE, "world")))
    camera_clouds = {name: in_camera(c, T) for name, c in SCENE.items()}
    seen = trajectories(answer_once_posed(ros_node, request(camera_clouds, CAMERA)))
    # float32 clouds: the camera-frame points are rounded about 1e-7 m apart from the world's
    assert np.allclose(seen, world, atol=1e-4), np.abs(seen - world).max()
    # read as world points they are elsewhere (about a metre off): the frame made the difference
    misread = trajectories(answer(ros_node, request(camera_clouds, "world")))
    assert np.abs(misread - world).max() > 0.1


@pytest.mark.parametrize("frame", ["banana", "", "top_camera"])
def test_an_unknown_frame_is_refused_naming_it(ros_node, graph, frame) -> None:
    reply = answer(ros_node, request(SCENE, frame))
    assert not reply.success
    assert f"in frame '{frame}', not a known frame" in reply.message, reply.message
    assert CAMERA in reply.message and len(reply.samples) == 0
    assert answer(ros_node, request(SCENE, "world")).success  # still serving


def test_the_runner_takes_camera_frame_clouds_and_refuses_unknown_ones(ros_node, graph) -> None:
    poses = Inbox(ros_node, PoseStamped, "top/camera_pose", RELIABLE)
    msg = wait_for(poses.latest, TIMEOUT, "/top/camera_pose")
    T = conv.matrix_from_pose(msg.pose)
    pub = ros_node.create_publisher(PointCloud2, "perception/points", SENSOR)
    wait_for(lambda: pub.get_subscription_count() > 0, TIMEOUT, "the runner's subscription")
    peg = in_camera(SCENE["peg"], T)
    labels = np.full(len(peg), 5, np.uint32)  # peg (config/objects.yaml)

    def refused(frame: str) -> bool:
        return f"perception/points: in frame '{frame}'" in graph.node_log("policy_runner")

    def publish(frame: str) -> bool:
        pub.publish(conv.cloud(peg, labels, conv.header(0.0, frame)))
        return refused(frame)

    # best effort: sent until the refusal of the unknown frame is logged
    wait_for(lambda: publish("banana"), TIMEOUT, "the runner's refusal of frame 'banana'", 0.5)
    # two more poses published since: the runner, subscribed since it started, has one too
    seen = len(poses.all())
    wait_for(lambda: len(poses.all()) >= seen + 2, TIMEOUT, "two more camera poses")
    for _ in range(20):
        publish(CAMERA)
    wait_for(lambda: publish("banana_2"), TIMEOUT, "a refusal after the camera clouds", 0.5)
    assert not refused(CAMERA), graph.node_log("policy_runner")[-2000:]
    assert "internal error" not in graph.node_log("policy_runner")


def test_the_monitor_takes_camera_frame_clouds_and_refuses_unknown_ones(ros_node, graph) -> None:
    T = camera_pose(ros_node)
    progress = Inbox(ros_node, MonitorProgress, "scene_graph_monitor/progress", RELIABLE)
    pub = ros_node.create_publisher(PointCloud2, "perception/points", SENSOR)
    peg = in_camera(SCENE["peg"], T)
    labels = np.full(len(peg), 5, np.uint32)  # peg (config/objects.yaml)

    def refused(frame: str) -> bool:
        return f"perception/points: in frame '{frame}'" in graph.node_log("scene_graph_monitor")

    def send(frame: str, t: float) -> None:
        pub.publish(conv.cloud(peg, labels, conv.header(t, frame)))

    def last_cloud() -> float | None:
        p = progress.latest()
        return None if p is None else conv.from_stamp(p.last_cloud)

    # best effort: sent until the refusal is logged; a refused cloud is not taken
    wait_for(lambda: send("banana", 7.0) or refused("banana"), TIMEOUT, "the refusal", 0.5)
    assert last_cloud() != 7.0
    # the camera's frame: taken (the monitor's progress names the cloud's stamp), not refused
    wait_for(lambda: send(CAMERA, 9.0) or last_cloud() == 9.0, TIMEOUT, "the camera cloud", 0.5)
    assert not refused(CAMERA), graph.node_log("scene_graph_monitor")[-2000:]
    assert "internal error" not in graph.node_log("scene_graph_monitor")
