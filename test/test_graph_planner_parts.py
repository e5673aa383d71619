"""The planner node's parts without a graph: plan steps as messages, the perceived scene
rebuilt from the perception node's messages, and when a trajectory sent to the bridge has run."""

from __future__ import annotations

import numpy as np
import pytest
from svip_planner.session import step_label

from svip.bags.episode import ObjectSample
from svip.cell.bridge import CellBridge
from svip.cell.cell_config import cell_config
from svip.execution.remote import RemoteSkill, TrajectoryWatch, summarize, trajectory_steps
from svip.perception.clouds import perceive
from svip.planning.scene import PlanningScene
from svip.planning.tamp import LEARNED_SKILL, MOTION_PRIMITIVE, PlanStep, load_domain
from svip.skills.registry import find_skills
from svip_msgs.msg import PlanStep as PlanStepMsg
from svip_ros import conversions as conv


@pytest.fixture(scope="module")
def domain():
    return load_domain(find_skills().get("insert"))


def pick_step() -> PlanStep:
    arguments = {"?h": "left", "?o": "socket", "?p": "p0", "?r": "table", "?g": "g1",
                 "?q": "q1", "?t": "t1"}  # fmt: skip
    path = np.linspace(np.zeros(6), np.full(6, 0.2), 4)
    return PlanStep(MOTION_PRIMITIVE, "pick", arguments, {"?t": {"approach": [], "path": path}})


def test_a_primitive_step_carries_its_subgoal_and_timed_path(domain) -> None:
    step = pick_step()
    summary = summarize(step, domain)
    assert summary.subgoal == ["(AtGrasp left socket)"]  # continuous grasp left out
    assert "?o=socket" in summary.arguments and set(summary.paths) == {"left"}
    msg = conv.plan_step(summary, np.asarray(cell_config().velocity_limits), 0.5)
    assert msg.kind == PlanStepMsg.MOTION_PRIMITIVE and msg.action == "pick"
    (trajectory,) = msg.trajectories
    back = conv.from_joint_trajectory(trajectory, "left")
    np.testing.assert_allclose(back.positions[:, :6], step.values["?t"]["path"], atol=1e-9)
    assert back.duration > 0  # timed within the velocity limits
    assert step_label(msg) == step.label == "pick(left,socket)"


def test_a_learned_step_has_no_trajectories(domain) -> None:
    arguments = {"?g_left_socket": "g1", "?g_right_peg": "g2", "?q_left": "a", "?q_left_eff": "b",
                 "?q_right": "c", "?q_right_eff": "d"}  # fmt: skip
    summary = summarize(PlanStep(LEARNED_SKILL, "insert", arguments, {}), domain)
    msg = conv.plan_step(summary, np.ones(6), 0.5)
    assert msg.kind == PlanStepMsg.LEARNED_SKILL and not msg.trajectories
    # the insertion's observable effects (it ends with the parts in contact, e7d91b6); its
    # DoneBiOp is the policy runner's effect watch, not a sub-goal
    assert summary.subgoal == ["(AtConf left)", "(AtConf right)", "(Contact peg socket)"]
    assert step_label(msg) == "insert"
    with pytest.raises(RuntimeError, match="policy runner"):
        RemoteSkill("insert").step(np.zeros(14), [])


def test_the_scene_from_perception_messages_matches_the_scene_in_process() -> None:
    # a placement where no arm hides an object: a partly hidden object's cloud is completed with
    # its model's footprint in process, and the published scene cloud lacks those points
    bridge = CellBridge("xyh-ood", 0)
    try:
        seen = perceive(bridge.capture(), bridge.perception)
        q = bridge.joint_positions()
    finally:
        bridge.close()
    hdr = conv.header(1.5)
    points = conv.cloud(seen.scene_cloud, seen.labels, hdr)
    samples = {
        name: ObjectSample(c, seen.object_half_extents[name], seen.object_yaw[name], 1)
        for name, c in seen.object_centres.items()
        if c is not None
    }
    rebuilt = conv.perception(points, conv.detected_objects(hdr, samples))
    here, there = PlanningScene.from_perception(seen, q), PlanningScene.from_perception(rebuilt, q)
    assert set(here.objects) == set(there.objects) == {"peg", "socket"}
    assert there.stamp == pytest.approx(1.5)
    for name, obj in here.objects.items():
        other = there.objects[name]
        np.testing.assert_allclose(other.cloud, obj.cloud, atol=1e-6)  # float32 on the wire
        np.testing.assert_allclose(other.centre, obj.centre, atol=1e-9)
        assert other.yaw == pytest.approx(obj.yaw)
    unlabelled = conv.cloud(seen.scene_cloud, None, hdr)
    unlabelled.fields = unlabelled.fields[:3]
    with pytest.raises(ValueError, match="label"):
        conv.perception(unlabelled, conv.detected_objects(hdr, samples))


def test_a_trajectory_has_run_when_the_bridge_has_stepped_past_it_and_settled() -> None:
    n = trajectory_steps(1.0, 0.02)
    assert n == 50
    watch = TrajectoryWatch("left", start_steps=100, steps=n)
    assert not watch.update(100, [])  # not received yet
    assert not watch.update(120, ["left"])  # running
    assert not watch.update(150, ["left"])  # settling
    assert not watch.update(149, [])  # (not past its end)
    assert watch.update(160, [])
    other = TrajectoryWatch("right", start_steps=0, steps=2)
    assert not other.update(3, ["left"])  # another arm busy; never seen busy, too early
    assert other.update(2 + other.margin_steps, [])  # a wall-clock bridge stepped on
    # a lock-stepped bridge that ran it between two polls: its command is the trajectory's end
    final = np.array([0.1, -0.9, 1.1, 0.0, -0.3, 0.0, 1.0])
    quick = TrajectoryWatch("left", start_steps=10, steps=20, final=final)
    assert not quick.update(40, [], final + 0.05)  # commanding something else: not received
    assert not quick.update(10, [], final)  # not stepped yet
    assert quick.update(40, [], final)


def test_a_task_names_the_graphs_cell_objects_and_skill() -> None:
    """`svip eval --task T --ros`: the nodes of the graph are given T's cell, objects and skill
    (tasks.yaml), over the evaluation's own parameters."""
    from svip_planner.ros_agent import RosAgent, task_overrides

    over = task_overrides("handoff")
    assert over["sim_bridge"] == {"task": "handoff", "setup": "id"}  # the task's first setup
    assert over["scene_graph_monitor"] == {
        "objects": ["cube"], "skills": ["handoff"], "fixtures": [""]
    }  # fmt: skip
    assert over["policy_runner"] == {"skill": "handoff"} and over["planner"] == {
        "task": "handoff", "skills": ["handoff"], "fixtures": [""]
    }  # fmt: skip
    assert over["switching_conditions"] == over["feasibility"] == {"skill": "handoff"}
    # a task of several skills: one runner runs both policies, the planner knows the bin
    combined = task_overrides("combined")
    assert combined["policy_runner"] == {"skills": ["insert", "handoff"]}
    assert combined["planner"] == {
        "task": "combined", "skills": ["insert", "handoff"], "fixtures": ["bin"]
    }  # fmt: skip
    assert combined["sim_bridge"] == {"task": "combined", "setup": "multiple-instructions"}
    # the monitor reads the bin as a region (a drop's sub-goal (In bin cube)), not an object
    assert combined["scene_graph_monitor"]["fixtures"] == ["bin"]
    assert "bin" not in combined["scene_graph_monitor"]["objects"]
    agent = RosAgent(task="handoff", perception="ideal", switching="learned")
    params = agent.overrides()
    assert params["sim_bridge"] == {
        "mode": "lockstep", "on_limit": "clip", "perception_profile": "ideal", "task": "handoff",
        "setup": "id",
    }  # fmt: skip
    assert (
        params["planner"]["skills"] == ["handoff"] and params["planner"]["switching"] == "learned"
    )
    assert "policy_runner" not in RosAgent().overrides()  # the graph file's skill, the insertion
    # a run's regions (the reconfiguration setup's pad) go to the planner and to the monitor,
    # which judges the steps' sub-goals on them (place-joined's (On socket pad))
    pad = RosAgent(task="combined", regions=("pad:0.0,0.34,0.16,0.05",)).overrides()
    assert pad["planner"]["regions"] == pad["scene_graph_monitor"]["regions"]
    assert pad["scene_graph_monitor"]["regions"] == ["pad:0.0,0.34,0.16,0.05"]
    assert pad["scene_graph_monitor"]["fixtures"] == ["bin"]  # the task's, kept beside them
    assert "regions" not in RosAgent().overrides().get("scene_graph_monitor", {})
    models = RosAgent(models_dir="runs/m").overrides()  # the services serve the planner's models
    assert models["switching_conditions"]["models_dir"] == models["planner"]["models_dir"]
    assert models["feasibility"]["models_dir"] == models["planner"]["models_dir"]
