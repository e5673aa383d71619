"""What the scene graph monitor is built from, without ROS processes: the observation stream
(messages of several topics, in any cross-topic order, back to per-step observations), sub-goal
parsing and checking, and the SceneGraph / DetectedObjects message conversions."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from recorded_demos import record_demos
from svip_perception.bag_replay import objects_at

from svip.bags import read_episode
from svip.bags.episode import ObjectSample
from svip.bags.ros_time import seconds_to_ns
from svip.scene_graph.episodes import observations_from_episode
from svip.scene_graph.graph import Edge, GraphNode, SceneGraph
from svip.scene_graph.observation import Observation
from svip.scene_graph.streaming import ObservationStream
from svip.skills.pddl import PddlSyntaxError
from svip.skills.subgoals import known_entities, parse_subgoal
from svip_msgs.msg import DetectedObject, DetectedObjects, SceneGraphNode
from svip_ros import conversions as conv

Q0 = np.array([0, -0.96, 1.16, 0, -0.3, 0, 1.0] * 2)


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    return read_episode(record_demos(tmp_path_factory.getbasetemp(), 2) / "episode_0000")


def same_observation(a: Observation, b: Observation) -> None:
    assert a.time == b.time
    np.testing.assert_array_equal(a.joint_positions, b.joint_positions)
    assert a.gripper_openings == b.gripper_openings and a.object_yaw == b.object_yaw
    for field in ("object_centres", "object_half_extents", "object_clouds", "gripper_centres"):
        mine, theirs = getattr(a, field), getattr(b, field)
        assert mine.keys() == theirs.keys(), (field, a.time)
        for key in mine:
            np.testing.assert_array_equal(mine[key], theirs[key])


def test_stream_in_any_topic_order_gives_the_offline_observations(episode) -> None:
    offline = observations_from_episode(episode)
    cloud_ns = [seconds_to_ns(t) for t in episode.clouds.times]
    stream, out, rng, next_cloud = ObservationStream(), [], random.Random(1), 0
    for k in range(episode.num_steps):
        stamp = seconds_to_ns(episode.times[k])
        while next_cloud < len(cloud_ns) and cloud_ns[next_cloud] <= stamp + 1000:
            i = next_cloud  # clouds are acknowledged before the step (as the replay does)
            out += stream.add_cloud(
                cloud_ns[i], episode.clouds.points[i], episode.clouds.labels[i], 0
            )
            next_cloud += 1
        sends = [
            lambda s=stamp, k=k: stream.add_joints(s, episode.qpos[k], 0.0),
            lambda s=stamp, k=k: stream.add_objects(s, objects_at(episode, k), 0.0),
        ]
        rng.shuffle(sends)
        for send in sends:
            out += send()
        if rng.random() < 0.2:  # a resent step changes nothing
            out += stream.add_objects(stamp, objects_at(episode, k), 0.0)
            out += stream.add_joints(stamp, episode.qpos[k], 0.0)
    assert len(out) == len(offline) == episode.num_steps
    for mine, theirs in zip(out, offline, strict=True):
        same_observation(mine, theirs)
    assert stream.counts.duplicates > 0 and stream.counts.clouds == len(cloud_ns)


def test_joint_states_wait_for_perception_then_give_up() -> None:
    stream = ObservationStream(max_wait_s=0.5)
    peg = {"peg": ObjectSample(np.array([0.1, 0.5, 0.01]), np.array([0.06, 0.01, 0.01]), 0.0)}
    assert stream.add_joints(20_000_000, Q0, now=0.0) == []
    assert stream.add_joints(40_000_000, Q0, now=0.01) == []
    assert stream.waiting == 2
    out = stream.add_objects(20_000_000, peg, now=0.02)  # perception caught up with step 1
    assert [o.time for o in out] == [0.02] and "peg" in out[0].object_centres
    assert stream.flush(now=0.3) == []
    late = stream.flush(now=0.6)  # waited longer than max_wait_s: goes without perception
    assert [o.time for o in late] == [0.04] and late[0].object_centres == {}
    # time going back starts a new timeline: the next observation is earlier
    stream.add_objects(20_000_000, peg, now=1.0)
    again = stream.add_joints(20_000_000, Q0, now=1.0)
    assert [o.time for o in again] == [0.02] and stream.counts.timelines == 1
    with pytest.raises(ValueError, match="14 finite numbers"):
        stream.add_joints(60_000_000, Q0[:13], now=1.0)
    with pytest.raises(ValueError, match="max_wait_s"):
        ObservationStream(max_wait_s=-1.0)


def graph(*edges: Edge) -> SceneGraph:
    nodes = [
        GraphNode("table", "region", np.zeros(3)),
        GraphNode("left", "gripper", np.array([-0.2, 0.5, 0.2])),
        GraphNode("right", "gripper", None),
        GraphNode("peg", "object", np.array([0.1, 0.5, 0.01])),
        GraphNode("socket", "object", np.array([-0.1, 0.5, 0.02])),
    ]
    confs = [Edge("table", a, "AtConf", configuration=np.zeros(6)) for a in ("left", "right")]
    return SceneGraph(tuple(nodes), (*confs, *edges), stamp=1.5)


POSE = np.array([0.01, 0.0, 0.02, 1.0, 0.0, 0.0, 0.0])
ENTITIES = known_entities(["left", "right"], ["table"], ["peg", "socket", "pole"])


def test_sub_goals_parse_and_hold_like_pr_of_the_graph() -> None:
    g = graph(
        Edge("right", "peg", "AtGrasp", pose=POSE),
        Edge("peg", "socket", "Contact", pose=POSE),
        Edge("table", "socket", "AtPose", pose=POSE),
    )
    holds = [
        "(AtGrasp right peg)",
        "(AtGrasp right peg ?g)",
        "(Contact socket peg)",  # either order
        "(and (Contact peg socket) (HandEmpty left) (not (AtPose peg)))",
        "(and (On socket table) (AtConf left) (AtPose socket ?p))",
    ]
    fails = ["(AtGrasp left peg)", "(not (Contact peg socket))", "(HandEmpty right)"]
    for text in holds:
        assert parse_subgoal(text, ENTITIES).holds(g), text
    for text in fails:
        assert not parse_subgoal(text, ENTITIES).holds(g), text


@pytest.mark.parametrize(
    ("text", "error"),
    [
        ("(AtGrasp right peg", "unbalanced"),
        ("AtGrasp right peg", "exactly one parenthesised"),
        ("(DoneBiOp insert)", "DoneBiOp needs a skill effect, and none is loaded"),
        ("(Holding right peg)", "unknown predicate 'Holding'"),
        ("(AtGrasp right banana)", "unknown object 'banana'"),
        ("(AtGrasp peg right)", "'peg' is a obj, AtGrasp wants a gripper"),
        ("(AtGrasp right)", "AtGrasp takes 2 or 3 arguments, got 1"),
        ("(AtGrasp right peg g_right_peg)", "must be a variable"),
        ("(On ?o table)", "needs a named obj"),
        ("(and)", "empty conjunction"),
        ("   ", "empty condition"),
    ],
)
def test_bad_sub_goals_say_what_is_wrong(text, error) -> None:
    with pytest.raises(ValueError, match=error.replace("(", r"\(")):
        parse_subgoal(text, ENTITIES)


def test_syntax_errors_are_pddl_syntax_errors() -> None:
    with pytest.raises(PddlSyntaxError):
        parse_subgoal("(and (Contact peg socket)", ENTITIES)


def test_scene_graph_message_round_trip() -> None:
    g = graph(Edge("right", "peg", "AtGrasp", pose=POSE), Edge("peg", "socket", "Contact"))
    msg = conv.scene_graph(g, 7)
    assert msg.sequence == 7 and msg.header.stamp.sec == 1
    back, sequence = conv.from_scene_graph(msg)
    assert sequence == 7 and back.structure() == g.structure() and back.stamp == 1.5
    assert back.node("right").position is None
    np.testing.assert_allclose(back.node("peg").position, g.node("peg").position)
    np.testing.assert_allclose(back.edge("right", "peg", "AtGrasp").pose, POSE)
    assert back.edge("peg", "socket", "Contact").pose is None
    np.testing.assert_array_equal(back.edge("table", "left", "AtConf").configuration, np.zeros(6))
    msg.nodes.append(SceneGraphNode(name="bin", kind=9))
    with pytest.raises(ValueError, match="unknown kind 9"):
        conv.from_scene_graph(msg)
    msg.nodes.pop()
    msg.edges[0].predicate = "Holding"
    with pytest.raises(ValueError, match="unknown edge predicate"):
        conv.from_scene_graph(msg)


def test_detected_objects_round_trip_keeps_unknown_boxes_unknown() -> None:
    samples = {
        "peg": ObjectSample(np.array([0.1, 0.5, 0.01]), np.array([0.06, 0.01, 0.01]), 0.3, 40),
        "socket": ObjectSample(np.array([-0.1, 0.5, 0.02]), None, None),
    }
    back = conv.from_detected_objects(conv.detected_objects(conv.header(2.0), samples))
    assert back.keys() == samples.keys()
    assert back["peg"].yaw == 0.3 and back["peg"].num_points == 40
    np.testing.assert_array_equal(back["peg"].half_extents, samples["peg"].half_extents)
    assert back["socket"].half_extents is None and back["socket"].yaw is None
    unseen = DetectedObjects(objects=[DetectedObject(name="pole")])
    unseen.objects[0].position.x = unseen.objects[0].position.y = math.nan
    unseen.objects[0].position.z = math.nan
    assert conv.from_detected_objects(unseen) == {}
    twice = DetectedObjects(objects=[DetectedObject(name="peg"), DetectedObject(name="peg")])
    with pytest.raises(ValueError, match="listed twice"):
        conv.from_detected_objects(twice)
    partly = DetectedObjects(objects=[DetectedObject(name="peg")])
    partly.objects[0].position.x = math.nan
    with pytest.raises(ValueError, match="NaN"):
        conv.from_detected_objects(partly)


def test_stamps_near_a_whole_second_do_not_go_back() -> None:
    # the cell's clock sums 0.02 s steps: 100 steps give 1.9999999999999...
    t, stamps = 0.0, []
    for _ in range(300):
        t += 0.02
        stamps.append(conv.stamp_ns(conv.to_stamp(t)))
    assert np.all(np.diff(stamps) > 0)
    assert conv.stamp_ns(conv.to_stamp(1.9999999999)) == 2_000_000_000
