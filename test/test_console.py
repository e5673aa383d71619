"""The console's core (svip.console, no ROS, no browser): goals checked as typed, the plan's
progress from execute_plan feedback, label colours, the arms posed by forward kinematics, the
stop's hold, the settings."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import yaml

from svip.bags.episode import ObjectSample
from svip.cell.cell_config import cell_config
from svip.cell.kinematics import fk
from svip.cell.objects import object_registry
from svip.config import ConfigError, load_yaml
from svip.console.arm_model import ArmModel
from svip.console.goal_check import GoalChecker
from svip.console.graph_view import graph_lines, graph_picture
from svip.console.plan_progress import Feedback, PlanProgress, StepView
from svip.console.scene_view import BoxView, LabelPalette, thinned_cloud
from svip.console.settings import ConsoleSettings
from svip.console.stop import hold_here
from svip.planning.assembly import PlannerSources
from svip.planning.tamp import load_domain
from svip.scene_graph.graph import Edge, GraphNode, SceneGraph


@pytest.fixture(scope="module")
def checker():
    domain = load_domain(PlannerSources().skill_folders())
    return GoalChecker(domain, ["table", "pad"], "(DoneBiOp insert)")


def start_q(grippers: float = 1.0) -> np.ndarray:
    arm = list(cell_config().start_arm)
    return np.array([*arm, grippers, *arm, grippers])


def test_goal_check_names_every_unknown_predicate_and_object(checker):
    verdict = checker.check("(and (Levitate peg) (On peg moon) (Fly cat))", ["peg", "socket"])
    assert not verdict.ok
    assert verdict.unknown_predicates == ("Levitate", "Fly")
    assert verdict.unknown_objects == ("moon", "cat")
    assert "'Levitate', 'Fly'" in verdict.message and "'moon', 'cat'" in verdict.message
    # a syntax error, a wrong argument count and a variable are the planner's own messages
    assert "missing ')'" in checker.check("(DoneBiOp insert", []).message
    assert "takes 2 arguments" in checker.check("(On peg)", []).message
    assert "variables" in checker.check("(On ?x table)", []).message
    # what the planner accepts: seen objects, the regions, negations; empty is the default goal
    assert checker.check("(and (On peg pad) (not (HandEmpty left)))", ["peg"]).ok
    assert checker.check("(On pole table)", ["pole"]).ok
    assert not checker.check("(On pole table)", ["peg"]).ok  # the pole is not seen
    empty = checker.check("  ", [])
    assert empty.ok and "(DoneBiOp insert)" in empty.message


def test_plan_progress_follows_feedback_and_replans():
    progress = PlanProgress()
    step = StepView.from_arguments("pick", ["?h=left", "?o=socket", "?g=g4"], False, ["(x)"])
    assert step.label == "pick(left,socket)"
    with pytest.raises(ValueError, match="'left'"):
        StepView.from_arguments("pick", ["left"], False, [])
    progress.show_plan("(G)", [StepView("transit(left)"), step])
    assert progress.status == "planned" and progress.statuses == ["pending", "pending"]
    progress.start_run("(G)")
    for fb in (
        Feedback("planning", 0, 2, "", "plan: transit(left) pick(left,socket)"),
        Feedback("executing", 0, 2, "transit(left)"),
        Feedback("confirmed", 0, 2, "transit(left)", "sub-goal (AtConf left)"),
        Feedback("executing", 1, 2, "pick(left,socket)"),
    ):
        progress.on_feedback(fb)
    assert progress.steps[1] is step  # the plan shown is the one run: its details are kept
    assert progress.statuses == ["done", "running"] and progress.status == "executing"
    progress.on_feedback(Feedback("failed", 1, 2, "pick(left,socket)", "step failed: x"))
    progress.on_feedback(Feedback("replanning", 1, 2, "", "replanning"))
    progress.on_feedback(Feedback("planning", 0, 1, "", "plan: pick(left,socket)"))
    assert [s.label for s in progress.steps] == ["pick(left,socket)"] and progress.replans == 1
    progress.on_feedback(Feedback("succeeded", 0, 1, "", "goal reached"))
    progress.finish(True, False, "goal reached")
    assert progress.status == "succeeded" and progress.statuses == ["done"]
    assert "| 1 | pick(left,socket) | motion | done |" in progress.markdown()
    with pytest.raises(ValueError, match="'dancing'"):
        progress.on_feedback(Feedback("dancing"))
    progress.start_run("(G)")
    progress.on_feedback(Feedback("planning", 0, 1, "", "plan: insert"))
    progress.on_feedback(Feedback("waiting", 0, 1, "insert", "policy insert"))
    progress.finish(False, True, "canceled")
    assert progress.status == "stopped" and progress.statuses == ["failed"]


def test_palette_colours_labels_and_refuses_unknown_names():
    objects = object_registry()
    palette = LabelPalette({"peg": (255, 0, 0), "table": (1, 2, 3)}, (9, 9, 9), objects)
    colours = palette.colours(np.array([objects.label_of("peg"), 1, 250, -1]))
    assert colours.tolist() == [[255, 0, 0], [1, 2, 3], [9, 9, 9], [9, 9, 9]]
    assert palette.colour("peg") == (255, 0, 0) and palette.colour("moon") == (9, 9, 9)
    with pytest.raises(ValueError, match="'moon'"):
        LabelPalette({"moon": (1, 1, 1)}, (0, 0, 0), objects)


def test_thinned_cloud_keeps_at_most_max_points_the_same_each_time():
    points = np.random.default_rng(0).normal(size=(10_001, 3))
    points[5] = np.nan
    labels = np.arange(len(points))
    a, kept = thinned_cloud(points, labels, 3000)
    b, _ = thinned_cloud(points, labels, 3000)
    assert len(a) <= 3000 and np.array_equal(a, b) and np.isfinite(a).all()
    assert 5 not in kept  # the point without a position is dropped
    assert len(thinned_cloud(points[:10], labels[:10], 3000)[0]) == 9
    with pytest.raises(ValueError, match="labels"):
        thinned_cloud(points, labels[:5], 10)


def test_box_view_is_the_objects_box_turned_by_its_yaw():
    box = BoxView.of("peg", ObjectSample(np.zeros(3), np.array([0.06, 0.01, 0.01]), np.pi / 2))
    assert np.allclose(box.dimensions, [0.12, 0.02, 0.02])
    assert np.allclose(box.quaternion, [np.sqrt(0.5), 0, 0, np.sqrt(0.5)])
    unknown = BoxView.of("peg", ObjectSample(np.zeros(3)))
    assert np.allclose(unknown.dimensions, 0.02) and np.allclose(unknown.quaternion, [1, 0, 0, 0])


def test_arm_links_are_posed_as_the_cells_forward_kinematics():
    arms = ArmModel()
    assert len(arms.links) >= 16 and arms.table is not None
    assert all(len(link.faces) and link.faces.max() < len(link.vertices) for link in arms.links)
    model = arms.model
    rng = np.random.default_rng(1)
    for _ in range(3):
        q = start_q() + np.r_[rng.uniform(-0.3, 0.3, 6), 0, rng.uniform(-0.3, 0.3, 6), 0]
        poses = arms.link_poses(q)
        for arm, offset in (("left", 0), ("right", 7)):
            site = model.site(cell_config().site_name(arm))
            body = model.body(int(model.site_bodyid[site.id])).name
            position, quat = poses[body]
            rotation = np.zeros(9)
            mujoco.mju_quat2Mat(rotation, quat)
            centre = position + rotation.reshape(3, 3) @ model.site_pos[site.id]
            assert np.allclose(centre, fk(arm, q[offset : offset + 6]).position, atol=1e-9)
    fingers = [n for n in poses if n.endswith("left/left_finger_link")]
    opened = arms.link_poses(start_q(1.0))[fingers[0]][0]
    closed = arms.link_poses(start_q(0.0))[fingers[0]][0]
    assert np.linalg.norm(opened - closed) > 0.01  # the fingers follow the gripper value
    with pytest.raises(ValueError, match="14 finite"):
        arms.link_poses(np.zeros(12))


def test_hold_here_replaces_both_arms_motion_with_one_onto_the_joints():
    limits = np.array(cell_config().velocity_limits)
    command = start_q(0.3)
    q = command.copy()
    q[1] += 0.2  # the left arm lags its command
    holds = dict(hold_here(command, q, limits, speed=0.5))
    assert set(holds) == {"left", "right"}  # the right arm's running motion is replaced too
    left, right = holds["left"], holds["right"]
    assert np.allclose(left.positions[0, :6], command[:6])
    assert np.allclose(left.positions[-1, :6], q[:6]) and np.allclose(left.positions[:, 6], 0.3)
    speed = np.abs(np.diff(left.positions[:, :6], axis=0)) / np.diff(left.times)[:, None]
    assert np.all(speed <= 0.5 * limits + 1e-9)
    assert np.allclose(right.positions[:, :6], command[7:13])
    with pytest.raises(ValueError, match="command"):
        hold_here(np.full(14, np.nan), q, limits, 0.5)


def test_settings_load_and_name_a_bad_value(tmp_path):
    settings = ConsoleSettings.load()
    assert settings.host == "127.0.0.1" and settings.stop.hold_attempts >= 1
    raw = load_yaml("console.yaml")
    raw["label_colours"]["peg"] = "red"
    bad = tmp_path / "console.yaml"
    bad.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match=r"label_colours\.peg"):
        ConsoleSettings.load(str(bad))
    raw = load_yaml("console.yaml")
    raw["colour_of_the_day"] = 1
    bad.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match="colour_of_the_day"):
        ConsoleSettings.load(str(bad))


def test_graph_view_draws_the_graph_and_lists_its_edges():
    graph = SceneGraph(
        (GraphNode("left", "gripper"), GraphNode("peg", "object"), GraphNode("table", "region")),
        (Edge("table", "left", "AtConf"), Edge("left", "peg", "AtGrasp")),
        stamp=2.0,
    )
    assert graph_lines(graph) == ["AtGrasp(left, peg)", "AtConf(table, left)"]
    image = graph_picture(graph, "G1")
    assert image.ndim == 3 and image.shape[2] == 3
    assert (image < 128).any() and (image > 200).any()  # drawn nodes on a white page


def test_skill_starts_are_where_each_arm_ends_before_the_learned_step():
    from svip.console.scene_view import PlannedStep, skill_starts

    a, b, c = np.eye(3)
    steps = [
        PlannedStep("transit(left)", False, (("left", np.array([c, a])),)),
        PlannedStep("transit(right)", False, (("right", np.array([c, b])),)),
        PlannedStep("transfer(left,socket)", False, (("left", np.array([a, c])),)),
        PlannedStep("insert", True),
        PlannedStep("transit(left)", False, (("left", np.array([a, b])),)),
    ]
    starts = skill_starts(steps)
    assert [name for name, _ in starts] == ["insert start (left)", "insert start (right)"]
    assert np.allclose(starts[0][1], c) and np.allclose(starts[1][1], b)
    assert skill_starts(steps[:3]) == []  # no learned step, no switching condition


def test_the_console_command_builds_its_graph_and_names_bad_arguments(tmp_path, capsys):
    import argparse

    from svip.commands import console as command

    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    args = parser.parse_args(
        [
            "--with-graph",
            "--port",
            "0",
            "--set",
            "sim_bridge.mode=lockstep",
            "--set",
            "console.seed=3",
        ]
    )
    spec = command.console_spec(args)
    nodes = {n.name: n for n in spec.nodes}
    assert list(nodes)[-1] == "console" and "planner" in nodes
    assert nodes["sim_bridge"].parameters["mode"] == "lockstep"
    assert nodes["console"].parameters["port"] == 0 and nodes["console"].parameters["seed"] == 3
    alone = command.console_spec(parser.parse_args([]))
    assert [n.name for n in alone.nodes] == ["console"]
    for bad, says in (
        (["--set", "planner.goal"], "NODE.PARAM=VALUE"),
        (["--set", "moon.x=1"], "no node 'moon'"),
        (["--screenshot", "shot.jpg"], ".png"),
        (["--bag", str(tmp_path / "none"), "--with-graph"], "leave --with-graph out"),
        (["--bag", str(tmp_path / "none"), "--port", "0"], "does not exist"),
    ):
        assert command.run(parser.parse_args(bad)) == 2, bad
        assert says in capsys.readouterr().out, bad


def test_the_console_starts_its_graph_on_a_free_domain_or_the_one_given(capsys):
    """--with-graph: no domain given, a free one of this host is picked, held by this process
    and printed; one given (--domain-id over ROS_DOMAIN_ID) is used as given, with a warning
    naming another graph's hold; joining a running graph, the environment's is left alone."""
    import argparse
    import os
    import subprocess
    import sys

    from svip.commands import console as command
    from svip.launch import domains

    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    holder = "import sys\nfrom svip.launch import domains\nlease = domains.claim_free_domain()\n"
    holder += "print(lease.domain, flush=True)\nsys.stdin.read()\n"
    other = subprocess.Popen(  # another graph's launcher, holding its domain
        [sys.executable, "-c", holder], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        taken = int(other.stdout.readline())
        env: dict[str, str] = {}
        said = command.console_domain(parser.parse_args(["--with-graph"]), env)
        picked = int(env["ROS_DOMAIN_ID"])
        try:
            assert picked in domains.DOMAINS and picked != taken
            assert picked not in domains.ports_in_use()
            assert domains.lock_holder(picked) == os.getpid()  # held while the console runs
            assert said.startswith(f"ROS_DOMAIN_ID={picked}: a free domain of this host")
        finally:
            domains._HELD.pop().release()
        env = {"ROS_DOMAIN_ID": str(taken)}
        said = command.console_domain(parser.parse_args(["--with-graph"]), env)
        assert env["ROS_DOMAIN_ID"] == str(taken)
        assert said.startswith(f"ROS_DOMAIN_ID={taken}, as given; warning: ROS domain {taken}")
        assert f"held by pid {other.pid}" in said
        env = {"ROS_DOMAIN_ID": "7"}
        args = parser.parse_args(["--with-graph", "--domain-id", str(taken)])
        said = command.console_domain(args, env)
        assert env["ROS_DOMAIN_ID"] == str(taken) and f"held by pid {other.pid}" in said
    finally:
        other.stdin.close()
        other.wait(timeout=30)
    env = {"ROS_DOMAIN_ID": "7"}  # joining the graph of the environment's domain
    assert command.console_domain(parser.parse_args([]), env) is None
    assert env == {"ROS_DOMAIN_ID": "7"}
    assert command.run(parser.parse_args(["--domain-id", "300"])) == 2
    assert "--domain-id must be in 0..232" in capsys.readouterr().out


def test_a_hold_stops_a_running_trajectory_on_the_bridge_and_a_stale_one_is_refused():
    """The stop's hold against the real bridge core: sent from the command the bridge applies
    now it replaces the arm's running trajectory and the arm stops short of its end; sent from
    a command some steps old (what a console hears while a trajectory runs on) it is refused,
    which is why the console makes it again from the next command."""
    from svip.cell.bridge import CellBridge
    from svip.primitives import timed

    bridge = CellBridge("id", 0)
    limits = np.array(cell_config().velocity_limits)
    start = bridge.cell.command.copy()
    goal = start[:6] + np.array([0.6, -0.3, 0.3, 0.0, 0.2, 0.0])
    # at a tenth of the limits: about 2 s, 95 control steps
    bridge.submit_trajectory("left", timed(np.vstack([start[:6], goal]), 1.0, limits, 0.1))
    stale = None
    for step in range(40):
        if step == 20:
            stale = bridge.cell.command.copy()  # 20 steps behind: twice a step's limit
        bridge.step()
    assert bridge.busy() == ["left"]
    holds = dict(hold_here(stale, bridge.joint_positions(), limits, 0.5))
    with pytest.raises(ValueError, match="in one step"):
        bridge.submit_trajectory("left", holds["left"])
    now = bridge.cell.command.copy()
    for arm, trajectory in hold_here(now, bridge.joint_positions(), limits, 0.5):
        bridge.submit_trajectory(arm, trajectory)
    held = bridge.joint_positions()
    for _ in range(100):
        bridge.step()
    final = bridge.joint_positions()
    assert np.abs(final[:6] - goal).max() > 0.2  # not where the trajectory was going
    assert np.abs(final[:6] - held[:6]).max() < 0.02  # where the arm was when held
    bridge.close()
