"""A learned skill starts only from grasps like its demonstrations' (BiHoldGrasp, checked by
test-biop-grasp against the skill dataset's picks): the insertion policy failed with the socket
held 2.5-3.5 degrees off the demonstrated axis. A sampled grasp off it is not planned with, and
an object held off it at a replan is put down and picked again."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from test_replan_scene import held_scene, planner  # noqa: F401  (fixture and scene helper)
from test_streams import models  # noqa: F401  (the session's recorded and segmented demos)

from svip.cell.bridge import CellBridge
from svip.execution.cell import InProcessCell
from svip.planning.demonstration_models import pose7_to_matrix
from svip.planning.scene import yaw_matrix
from svip.planning.skill_grasps import GraspTolerance, SkillGrasps


def demonstrated() -> np.ndarray:
    """A top-down grasp: gripper x down, its z along the object's long axis, the object's
    centre 21 mm along it and 3 mm deep (as the demonstrations hold the socket)."""
    held = np.eye(4)  # the object in the gripper's frame
    held[:3, :3] = np.column_stack([[0, 0, 1], [0, 1, 0], [-1, 0, 0]])
    held[:3, 3] = [0.003, 0.0, 0.021]
    return np.linalg.inv(held)  # the gripper in the object's frame


def about_gripper_x(grasp: np.ndarray, degrees: float) -> np.ndarray:
    """The gripper turned about its approach axis (the object yawed in the fingers)."""
    turn = np.eye(4)
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    turn[:3, :3] = [[1, 0, 0], [0, c, -s], [0, s, c]]
    return grasp @ turn


def test_the_demonstrated_grasps_and_only_those_are_admitted() -> None:
    g = demonstrated()
    grasps = SkillGrasps({("insert", "left", "socket"): g[None]}, GraspTolerance(2.0, 0.008))
    ok = lambda grasp: grasps.handles("insert", "left", "socket", grasp)  # noqa: E731
    assert ok(g) and ok(about_gripper_x(g, 1.5)) and ok(about_gripper_x(g, -1.5))
    assert not ok(about_gripper_x(g, 3.0)) and not ok(about_gripper_x(g, -3.0))
    flipped = np.eye(4)
    flipped[:3, :3] = yaw_matrix(math.pi)
    assert ok(flipped @ g)  # the box's half-turn symmetry: the same grasp
    slid = g.copy()
    slid[:3, 3] -= g[:3, :3] @ np.array([0.0, 0.0, 0.02])  # 2 cm along the fingers
    assert not ok(slid)
    assert grasps.handles("insert", "right", "peg", slid)  # a role with no demonstrations


def test_a_grasp_a_few_degrees_off_is_turned_onto_the_demonstrated_one() -> None:
    """Realistic clouds put the learned generator's grasps a few degrees off the perceived
    axis: within the snap limits a grasp is turned onto the nearest demonstrated one (axis
    onto its axis, centre to half the window), beyond them it is refused, and without snap
    limits only the window's grasps pass."""
    g = demonstrated()
    snapping = GraspTolerance(2.0, 0.008, snap_axis_deg=6.0, snap_offset_m=0.01)
    grasps = SkillGrasps({("insert", "left", "socket"): g[None]}, snapping)
    fit = lambda grasp: grasps.fit("insert", "left", "socket", grasp)  # noqa: E731
    for degrees in (3.5, -5.0):
        off = about_gripper_x(g, degrees)
        fitted = fit(off)
        assert fitted is not None
        angle, offset = grasps.deviation("insert", "left", "socket", fitted)
        # turned about the object's centre: onto the demonstrated axis, the centre (inside
        # the window) where the off grasp held it
        _, off_offset = grasps.deviation("insert", "left", "socket", off)
        assert angle < 1e-6 and offset == pytest.approx(off_offset, abs=1e-9), (degrees, angle)
        assert 0.001 < off_offset < 0.008
    assert fit(about_gripper_x(g, 7.0)) is None  # beyond the snap limit
    assert fit(about_gripper_x(g, 1.0)) is not None and np.allclose(
        fit(about_gripper_x(g, 1.0)), about_gripper_x(g, 1.0)
    )  # inside the window: as it was
    slid = g.copy()
    slid[:3, 3] -= g[:3, :3] @ np.array([0.0, 0.0, 0.012])  # 12 mm along the fingers
    fitted = fit(slid)
    assert fitted is not None
    _, offset = grasps.deviation("insert", "left", "socket", fitted)
    assert offset == pytest.approx(0.004, abs=1e-9)  # half the window from the demonstrated
    far = g.copy()
    far[:3, 3] -= g[:3, :3] @ np.array([0.0, 0.0, 0.02])  # 20 mm: 12 beyond the window
    assert fit(far) is None
    strict = SkillGrasps({("insert", "left", "socket"): g[None]}, GraspTolerance(2.0, 0.008))
    assert strict.fit("insert", "left", "socket", about_gripper_x(g, 3.5)) is None


def test_a_turned_grasp_brings_its_approach_with_it() -> None:
    from svip.planning.tamp import distinct_grasps

    g = demonstrated()
    off = about_gripper_x(g, 4.0)
    above = off.copy()
    above[:3, 3] += [0.0, 0.0, 0.05]  # the approach: 5 cm above the grasp
    tau = np.stack([above, off])
    snapping = GraspTolerance(2.0, 0.008, snap_axis_deg=6.0, snap_offset_m=0.01)
    grasps = SkillGrasps({("insert", "left", "socket"): g[None]}, snapping)
    fit = lambda arm, obj, grasp: grasps.fit("insert", arm, obj, grasp)  # noqa: E731
    (grasp, turned), *_ = distinct_grasps(lambda *_: iter([(off, tau)]), fit)("left", "socket")
    assert np.allclose(turned[-1], grasp)
    assert grasps.handles("insert", "left", "socket", grasp)
    # rigidly: the approach keeps its 5 cm to the grasp
    assert np.linalg.norm(turned[0][:3, 3] - turned[1][:3, 3]) == pytest.approx(0.05)


def test_snap_limits_must_be_numbers_at_least_zero() -> None:
    raw = {"max_axis_deg": 2.0, "max_offset_m": 0.008}
    assert GraspTolerance.from_config(raw).snap_axis_deg == 0.0
    with pytest.raises(ValueError, match="snap_axis_deg"):
        GraspTolerance.from_config({**raw, "snap_axis_deg": -1.0})
    with pytest.raises(ValueError, match="snap_offset_m"):
        GraspTolerance.from_config({**raw, "snap_offset_m": float("nan")})


@pytest.fixture(scope="module")
def held():
    """Both objects lifted, with the heights they were seen with on the table (as the
    executive keeps them: a lifted object's frame is then not its centre)."""
    bridge = CellBridge("id", 0, on_limit="clip")
    try:
        heights = InProcessCell(bridge).observe()[0].heights()
    finally:
        bridge.close()
    return held_scene("id", 0, extra_steps=80).with_heights(heights)


def held_grasp(scene, obj: str) -> tuple[str, np.ndarray]:
    (edge,) = [e for e in scene.scene_graph().edges if e.predicate == "AtGrasp" and e.child == obj]
    return edge.parent, pose7_to_matrix(np.asarray(edge.pose, dtype=np.float64))


def test_the_demonstrations_own_grasps_pass(planner, held) -> None:  # noqa: F811
    assert planner.skill_grasps is not None
    for scene in (held, held_scene("id", 0)):  # with heights, and without (just lifted)
        centres = planner.object_centres(scene)
        for obj in ("socket", "peg"):
            arm, g = held_grasp(scene, obj)
            assert planner.skill_grasp_ok("insert", arm, obj, g, *centres[obj])


def test_a_socket_held_off_the_demonstrated_axis_is_put_down_and_picked_again(
    planner,  # noqa: F811
    held,
) -> None:
    socket = held.objects["socket"]
    turned = np.array([*socket.centre, socket.yaw + math.radians(4.0)])
    off = replace(socket, cloud=socket.cloud_at(turned), yaw=float(turned[3]))
    scene = replace(held, objects={**held.objects, "socket": off})
    arm, g = held_grasp(scene, "socket")
    centre = planner.object_centres(scene)["socket"]
    assert arm == "left" and not planner.skill_grasp_ok("insert", "left", "socket", g, *centre)
    result = planner.plan(scene, "(DoneBiOp insert)", time_limit=60)
    assert result.solved, result.reason
    labels = result.plan.skeleton()
    assert labels[-1] == "insert"
    assert labels.index("place(left,socket)") < labels.index("pick(left,socket)")
    assert "pick(right,peg)" not in labels  # the peg is held as demonstrated
    (pick,) = [s for s in result.plan.steps if s.label == "pick(left,socket)"]
    assert planner.skill_grasp_ok("insert", "left", "socket", pick.values["?g"], *centre)


def test_a_demonstrated_approach_is_put_on_a_lifted_object_where_it_is(models, held) -> None:  # noqa: F811
    """The demonstrations baseline puts a recorded approach on the object's frame from its
    cloud: for a lifted object at its centre (its top less half its recorded height), not at
    half its top's height above the table."""
    socket = held.objects["socket"]
    assert socket.centre[2] - socket.height / 2 > 0.03  # lifted
    (tau,) = models.sample_tau("socket", socket.cloud, 1, seed=0)
    grasp_z = tau[-1][2, 3]
    centre_z = socket.shape().position[2]  # the fitted box down to its floor (known height)
    assert abs(grasp_z - centre_z) < 0.01, (grasp_z, centre_z)


def test_sampled_grasps_come_without_repeats_and_as_the_skill_needs_them() -> None:
    from svip.planning.tamp import distinct_grasps

    g = demonstrated()
    off = about_gripper_x(g, 4.0)
    near = about_gripper_x(g, 1.0)

    def generator(_arm, _obj):  # a batch of one grasp, twice; then ones off the axis
        yield from [(g, "tau")] * 8 + [(off, "tau")] * 3 + [(near, "tau")]
        yield from [(off, "tau")] * 70

    grasps = SkillGrasps({("insert", "left", "socket"): g[None]}, GraspTolerance(2.0, 0.008))
    keep = lambda arm, obj, grasp: grasps.handles("insert", arm, obj, grasp)  # noqa: E731
    fit = lambda arm, obj, grasp: grasp if keep(arm, obj, grasp) else None  # noqa: E731
    out = list(distinct_grasps(generator, fit, patience=64)("left", "socket"))
    assert len(out) == 3 and out[0][0] is g and out[1][0] is near and out[2] is None
    unfiltered = list(distinct_grasps(generator)("right", "peg"))
    assert all(o[0] is x for o, x in zip(unfiltered[:3], (g, off, near), strict=True))
    assert unfiltered[3:] == [None]


def test_a_demonstrated_approach_is_put_on_the_perceived_frame(models) -> None:  # noqa: F811
    """Where the socket is partly seen (XY-OOD seed 6 of the evaluation stream), its cloud's
    principal axis is 4 degrees off its perceived yaw; a recorded approach put on the cloud's
    axis failed the insertion's grasp check there (the baseline planned nothing). On the
    perceived frame, the approach in the object's frame is the recorded one (at the cloud's
    height)."""
    from svip.planning.demonstration_models import cloud_frame
    from svip.planning.scene import pose_matrix

    bridge = CellBridge("xy-ood", 6, on_limit="clip")
    try:
        scene, _ = InProcessCell(bridge).observe()
    finally:
        bridge.close()
    socket = scene.objects["socket"]
    frame = pose_matrix(socket.pose)
    axis = cloud_frame(socket.cloud)[:3, 0]
    assert math.degrees(math.acos(min(1.0, abs(float(axis @ frame[:3, 0]))))) > 2.0
    (tau,) = models.sample_tau("socket", socket.cloud, 1, seed=0, frame=frame)
    frame[2, 3] = cloud_frame(socket.cloud, models.heights["socket"])[2, 3]  # as it rests
    in_object = np.linalg.inv(frame) @ tau
    assert any(np.allclose(in_object, recorded, atol=1e-9) for recorded in models.taus["socket"])
