"""Each stream of the SViP domain on a perceived unsafe scene (the pole between the objects):
grasps from the demonstrations and geometric side grasps of the pole, IK, placements on the table
and in a named region, bimanual configurations, OMPL motions, and the tests IsReachable,
SafeBiOp and the configuration clearance (a few mm, at a skill's start too)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from recorded_demos import segmented_skills

from svip.cell.bridge import CellBridge
from svip.execution.cell import InProcessCell
from svip.planning.deadline import Deadline
from svip.planning.demonstration_models import DemonstrationModels
from svip.planning.model_set import SkillModelSet
from svip.planning.motion import MotionPlanner
from svip.planning.scene import pose_matrix
from svip.planning.streams import SViPStreams
from svip.scene_graph.settings import Region

PAD = Region("pad", 0.0, 0.31, 0.0, 0.05, 0.04)


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> DemonstrationModels:
    skills = segmented_skills(tmp_path_factory.getbasetemp(), 2)
    return DemonstrationModels.load(skills)


@pytest.fixture(scope="module")
def streams(models) -> SViPStreams:
    bridge = CellBridge("unsafe", 0, on_limit="clip")
    try:
        scene, _ = InProcessCell(bridge).observe()
    finally:
        bridge.close()
    assert {"peg", "socket", "pole"} <= set(scene.objects)
    return SViPStreams(
        scene, SkillModelSet.shared(models, ["insert"]), seed=0, regions={"pad": PAD}
    )


def first(iterable, n=1):
    return list(itertools.islice(iterable, n))


def test_grasps_ik_and_reachability(streams) -> None:
    scene = streams.scene
    for arm, obj in (("right", "peg"), ("left", "socket"), ("right", "pole"), ("left", "pole")):
        found = []
        for g, tau in first(streams.sample_grasp(arm, obj), 8):
            assert g.shape == (4, 4) and tau.ndim == 3 and np.allclose(tau[-1], g)
            found += streams.ik(arm, obj, scene.objects[obj].pose, g, tau)
        assert found, f"no IK for {arm} grasping {obj}"
        q, traj = found[0]
        assert q.shape == (6,) and len(traj["path"]) == len(traj["approach"])
        assert streams.test_reachable(arm, obj, scene.objects[obj].pose)
    # the socket is beyond what the right arm reaches with the left arm's demonstrated grasps
    g, tau = first(streams.sample_grasp("left", "socket"))[0]
    far = scene.objects["socket"].pose + np.array([0.45, 0.0, 0.0, 0.0])
    assert streams.ik("left", "socket", far, g, tau) == []


def test_pole_side_grasps_close_across_its_axis(streams) -> None:
    pole = streams.scene.objects["pole"]
    T = pose_matrix(pole.pose)
    for g, tau in first(streams.sample_grasp("right", "pole"), 6):
        world = T @ g
        assert np.linalg.norm(world[:2, 3] - pole.centre[:2]) < 1e-6  # on the axis
        assert abs(world[2, 1]) < 1e-6  # the fingers close horizontally
        assert (T @ tau[0])[2, 3] > world[2, 3]  # the approach ends coming down onto it


def test_placements_on_the_table_and_in_a_region(streams) -> None:
    for (pose,) in first(streams.sample_placement("pole", "table"), 10):
        assert streams._placement_clear("pole", pose)
        assert pose[3] == pytest.approx(streams.scene.objects["pole"].yaw)  # a cylinder keeps yaw
    for (pose,) in first(streams.sample_placement("peg", "pad"), 10):
        assert PAD.contains_xy(pose[:3])
    assert first(streams.sample_placement("peg", "nowhere")) == []


def test_bimanual_confs_motions_and_safety(streams) -> None:
    ql, qr, ql2, qr2 = first(streams.sample_biop_conf("insert", "left", "right"))[0]
    assert all(q.shape == (6,) for q in (ql, qr, ql2, qr2))
    q0_left = streams.scene.q[0:6]
    ((path,),) = streams.plan_free_motion("left", q0_left, ql)
    assert np.allclose(path[0][:6] if path.shape[1] > 6 else path[0], q0_left, atol=1e-6)
    g, tau = first(streams.sample_grasp("left", "socket"))[0]
    q_pick, _ = streams.ik("left", "socket", streams.scene.objects["socket"].pose, g, tau)[0]
    assert streams.plan_holding_motion("left", "socket", g, q_pick, ql)
    # the pole where it stands blocks the insertion for some start; far away it never does
    pole = streams.scene.objects["pole"]
    starts = [q for q in first(streams.sample_biop_conf("insert", "left", "right"), 8)]
    blocked = [not streams.test_safe_biop("insert", a, b, "pole", pole.pose) for a, b, *_ in starts]
    away = pole.pose + np.array([0.0, -0.25, 0.0, 0.0])
    assert any(blocked)
    assert all(streams.test_safe_biop("insert", a, b, "pole", away) for a, b, *_ in starts)
    # at a skill's start the configuration clearance is the physical check it is everywhere
    # (a few mm): a pole 2-5 cm from the arm passes, one it touches does not; whether the
    # skill's motion keeps clear of it is SafeBiOp's question
    ql = starts[0][0]
    world = streams.free_world
    world.robot.set_configuration(streams._full("left", ql, 1.0))
    tip, _ = world.robot.body_pose(world.cfg.gripper_body("left"))
    gaps = {}
    for dy in np.linspace(0.0, 0.2, 41):
        pose = np.array([tip[0], tip[1] + dy, pole.pose[2], pole.pose[3]])
        world.set_obstacle("probe-gap", pole.shape_at(pose))
        gaps[dy] = (world.distance(streams._full("left", ql, 1.0), "probe-gap"), pose)
        world.remove_obstacle("probe-gap")
    touching = [p for d, p in gaps.values() if d == 0.0]
    nearby = [p for d, p in gaps.values() if 0.02 < d < 0.05]
    assert touching and nearby
    assert not streams.test_cfree_conf("left", ql, "pole", touching[0])
    assert all(streams.test_cfree_conf("left", ql, "pole", p) for p in nearby)
    assert streams.test_cfree_conf("left", q0_left, "pole", pole.pose)


def test_a_skill_start_keeps_what_the_arm_holds_clear(streams) -> None:
    """At a start of the insertion the left arm holds the socket (the transfer there): an
    object where the held socket's far end would be (the peg, across it), clear of the arm
    itself, fails the clearance at that start; at a configuration that starts no skill, or
    with nothing held at the start, the arm alone is checked."""
    ql = first(streams.sample_biop_conf("insert", "left", "right"))[0][0]
    g, _ = first(streams.sample_grasp("left", "socket"))[0]
    socket, peg = streams.scene.objects["socket"], streams.scene.objects["peg"]
    full = streams._full("left", ql, 0.0)
    held = streams._held_shape("left", full, socket, g)
    axis = held.rotation[:, 0]
    world = streams.free_world
    reach = float(socket.half_extents[0]) + float(peg.half_extents[1]) - 0.005  # 5 mm in
    gaps = []
    for end in (1.0, -1.0):
        at = held.position + end * reach * axis
        # the peg across the socket's end, centred on its axis, at its height
        pose = np.array([*at, math.atan2(axis[1], axis[0]) + math.pi / 2])
        world.set_obstacle("probe-gap", peg.shape_at(pose))
        gaps.append(world.distance(streams._full("left", ql, 1.0), "probe-gap"))
        world.remove_obstacle("probe-gap")
        if gaps[-1] > 0.02:
            break
    else:
        pytest.fail(f"the held socket's ends lie {gaps} m from the arm: none clear of it")
    assert streams.test_cfree_conf("left", ql, "peg", pose)  # nothing held at the start
    streams.start_holds = {("insert", "left"): ("socket", g)}
    try:
        assert not streams.test_cfree_conf("left", ql, "peg", pose)
        other = ql.copy()
        other[0] += 0.6  # turned away at the base: starts no skill, the arm alone
        world.set_obstacle("probe-gap", peg.shape_at(pose))
        assert world.distance(streams._full("left", other, 1.0), "probe-gap") > 0.02
        world.remove_obstacle("probe-gap")
        assert streams.test_cfree_conf("left", other, "peg", pose)
        assert "held" not in world.obstacles and "left" not in world.attachments
    finally:
        streams.start_holds = {}


def test_a_learned_grasp_is_also_tried_at_each_turn_the_object_looks_the_same() -> None:
    from svip.planning.streams import symmetry_turns

    # the box-shaped peg and socket: the half turn (as before); the cube: its quarter turns
    assert symmetry_turns("peg") == symmetry_turns("socket") == (0.0, math.pi)
    assert symmetry_turns("cube") == pytest.approx((0.0, math.pi / 2, math.pi, 3 * math.pi / 2))
    assert symmetry_turns("pole") == (0.0,)  # the same at any turn: turning finds nothing new


class _RecordingMotionPlanner(MotionPlanner):
    """The real planner, recording the time and the budget of checks each motion was given."""

    def __init__(self, world, limits: list[tuple[float, int | None]]) -> None:
        super().__init__(world)
        self.limits = limits

    def plan(self, *args, time_limit: float = 1.0, checks: int | None = None, **kw):
        self.limits.append((time_limit, checks))
        return super().plan(*args, time_limit=time_limit, checks=checks, **kw)


def test_streams_take_no_more_than_what_is_left_of_the_planning_deadline(streams) -> None:
    now = [0.0]
    deadline = Deadline(10.0, lambda: now[0])
    late = SViPStreams(streams.scene, streams.models, streams.settings, seed=0, deadline=deadline)
    limits: list[tuple[float, int | None]] = []
    late.motion = _RecordingMotionPlanner(late.free_world, limits)
    checks = streams.settings.motion_checks
    ql = first(streams.sample_biop_conf("insert", "left", "right"))[0][0]
    q0 = streams.scene.q[0:6]
    g, tau = first(streams.sample_grasp("left", "socket"))[0]
    q_pick, _ = streams.ik("left", "socket", streams.scene.objects["socket"].pose, g, tau)[0]
    now[0] = 9.8  # 0.2 s left: each motion gets that, its work bounded by its budget of checks
    late.plan_free_motion("left", q0, ql)
    late.plan_holding_motion("left", "socket", g, q_pick, ql)
    assert limits == [(pytest.approx(0.2), checks), (pytest.approx(0.2), checks)]
    now[0] = 10.0  # spent: no motion is planned, no sample loop runs
    assert late.plan_free_motion("left", q0, ql) == []
    assert late.plan_holding_motion("left", "socket", g, q_pick, ql) == []
    assert len(limits) == 2
    assert first(late.sample_grasp("left", "socket")) == []
    assert first(late.sample_placement("peg", "table")) == []
    assert first(late.sample_biop_conf("insert", "left", "right")) == []
