"""Graph test: one policy runner for several skills (`skills: [insert, handoff]`, the combined
task's), each from its own shipped folder: a goal runs the policy of the skill it names on that
skill's object clouds, and an unknown skill is refused naming the ones it runs."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import yaml
from conftest import launched, wait_for
from sensor_msgs.msg import PointCloud2
from test_graph_policy_runner import START, box, run_goal

from svip.cell.objects import object_registry
from svip_msgs.action import RunSkill
from svip_ros import conversions as conv
from svip_ros.qos import RELIABLE, SENSOR

pytestmark = pytest.mark.graph


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    runner = {
        "name": "policy_runner",
        "module": "svip_policy.policy_runner",
        "params": "nodes/policy_runner.yaml",
        # max_joint_age_s as in test_graph_policy_runner: the fake cell's publishing thread can
        # be starved 2 s on a loaded machine (a CI run: "joint_states silent for 2.0 s ...
        # stopped after 47 actions", 6 s into the run), which is not what this test is about
        "parameters": {"skills": ["insert", "handoff"], "threads": 1, "max_joint_age_s": 30.0},
    }
    spec = yaml.safe_dump({"graph": {"name": "runner-skills-test"}, "nodes": [runner]})
    with launched(spec, tmp_path_factory.mktemp("graph")) as handle:
        yield handle


def test_each_goal_runs_the_policy_of_the_skill_it_names(ros_node, graph) -> None:
    rng = np.random.default_rng(2)
    labels = object_registry()
    # only the cube is seen: the handoff's policy runs on it, the insertion's has no peg
    cube = box([0.0, 0.5, 0.25], 60, rng)
    cloud = conv.cloud(cube, np.full(len(cube), labels.label_of("cube")), conv.header(0.0))
    joints = ros_node.create_publisher(
        type(conv.cell_joint_state(0.0, START)), "joint_states", RELIABLE
    )
    points = ros_node.create_publisher(PointCloud2, "perception/points", SENSOR)
    stop = threading.Event()

    def loop() -> None:
        while not stop.is_set():
            joints.publish(conv.cell_joint_state(time.time() % 1000, START))
            points.publish(cloud)
            time.sleep(0.02)  # the fake cell's 50 Hz

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    try:
        wait_for(
            lambda: joints.get_subscription_count() > 0 and points.get_subscription_count() > 0,
            60,
            "the runner's subscriptions",
        )
        # a deadline long enough that the first observations reach the runner (matched is not
        # delivered: a clean-clone run's 1.5 s passed with none, 0 actions)
        handoff, _ = run_goal(ros_node, RunSkill.Goal(skill="handoff", timeout_s=10.0))
        assert handoff.reason == "deadline" and handoff.steps > 0, handoff.message
        insert, _ = run_goal(ros_node, RunSkill.Goal(skill="insert", timeout_s=1.0))
        assert insert.reason == "deadline" and insert.steps == 0  # no peg or socket seen
        assert "no observations" in insert.message
        bad, _ = run_goal(ros_node, RunSkill.Goal(skill="stack", timeout_s=1.0))
        assert not bad.success and "'insert', 'handoff'" in bad.message
    finally:
        stop.set()
        thread.join()
        ros_node.destroy_publisher(joints)
        ros_node.destroy_publisher(points)
