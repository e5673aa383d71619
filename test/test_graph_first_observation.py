"""Graph test: a trial's first observation. The bridge announces every episode on cell/episode
and streams camera frames after a reset (a lock-stepped cell otherwise re-publishes one a
second); perception forgets the last episode's objects on a new token, also when the reset
kept the clock at 0 s; the planner's cell (RosCell) plans from a frame that fused several,
and takes more while an object the setup places is not seen."""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import Inbox, bridge_graph, call_service, launched, wait_for
from std_msgs.msg import String

from svip.cell.setups import sample_setup
from svip_msgs.msg import DetectedObjects
from svip_msgs.srv import GetCellStatus, ResetCell
from svip_ros.qos import LATCHED, RELIABLE

pytestmark = pytest.mark.graph

GRAPH = bridge_graph(
    "first-observation-test",
    perception=True,
    mode="lockstep",
    perception_profile="ideal",
    reset_camera_frames=20,
)


@pytest.fixture(scope="module")
def graph(tmp_path_factory, ros_domain):
    with launched(GRAPH, tmp_path_factory.mktemp("graph")) as handle:
        yield handle


def reset(node, setup: str, seed: int) -> GetCellStatus.Response:
    reply = call_service(node, ResetCell, "reset_cell", ResetCell.Request(setup=setup, seed=seed))
    assert reply.success, reply.message
    return call_service(node, GetCellStatus, "get_cell_status", GetCellStatus.Request())


def test_a_reset_at_the_same_time_forgets_the_last_episodes_objects(module_ros_node, graph):
    """Two resets with no step between them keep the clock at 0 s; the pole of the unsafe
    setup, absent from the id setup's table, must not be filled in from the episode before
    (an object missed in a frame keeps its last measurement a while: of another scene here)."""
    node = module_ros_node
    objects = Inbox(node, DetectedObjects, "perception/objects", RELIABLE)
    episodes = Inbox(node, String, "cell/episode", LATCHED)
    first = reset(node, "unsafe", 7)
    wait_for(
        lambda: any(o.name == "pole" for m in objects.all() for o in m.objects),
        60,
        "the unsafe setup's pole perceived",
    )
    second = reset(node, "id", 7)
    assert second.time == first.time == 0.0 and second.episode != first.episode
    wait_for(
        lambda: episodes.latest() is not None and episodes.latest().data == second.episode,
        30,
        "cell/episode carrying the new episode's token (GetCellStatus.episode)",
    )
    since = time.monotonic()
    objects.clear()
    # the frames streamed after the reset (20 at 10 Hz): perception fuses them all
    wait_for(lambda: len(objects.all()) >= 10, 30, "ten frames perceived after the reset")
    assert time.monotonic() - since < 10.0, "frames after a reset come at the camera's rate"
    status = call_service(node, GetCellStatus, "get_cell_status", GetCellStatus.Request())
    assert status.control_steps == second.control_steps  # the cell stood still meanwhile
    placement = sample_setup("id", 7).object_poses()
    for msg in objects.all()[3:]:  # past any frame in flight at the reset
        names = {o.name for o in msg.objects}
        assert "pole" not in names, "the last episode's pole was filled into this one"
        for obj in msg.objects:
            true = placement[obj.name]
            error = np.hypot(obj.position.x - true.x, obj.position.y - true.y)
            assert error < 0.01, f"{obj.name}: {error * 100:.1f} cm from the id placement"


def test_the_first_observation_fuses_frames_and_waits_for_the_setups_objects(
    module_ros_node, graph
):
    """RosCell's first observation of an episode comes from a frame taken after first_frames
    frames of it; while an object the setup places is not in it, up to first_extra_frames more
    are taken (here one that is never there: it plans from the last, the rest of the scene
    as seen)."""
    from svip_planner.ros_cell import RosCell, RosCellSettings

    node = module_ros_node
    settings = RosCellSettings(reset_settle_s=0.0, first_frames=3, first_extra_frames=4)
    expected = {"id": ("peg", "socket"), "xy-ood": ("peg", "socket", "bin")}
    cell = RosCell(node, settings, lambda setup: expected.get(setup, ()))
    reset(node, "id", 11)
    _, seen = cell.observe()
    assert cell.frames_taken >= 3
    assert seen.object_centres.get("peg") is not None
    assert seen.object_centres.get("socket") is not None
    taken = cell.frames_taken
    cell.observe()  # not the first of the episode: the newest frame, no waiting for more
    assert cell.frames_taken - taken <= 2

    reset(node, "xy-ood", 11)  # "bin" is never seen: 3 + 4 frames, then the scene as seen
    _, seen = cell.observe()
    assert cell.frames_taken >= 7
    assert seen.object_centres.get("peg") is not None and seen.object_centres.get("bin") is None
