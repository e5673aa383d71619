"""The executive's account of held objects: an object picked at a grasp moves rigidly with the
gripper; perception that reads it badly while held is corrected, perception that contradicts
the account (dropped, pulled away, the gripper closed on nothing) ends it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from svip.action_layout import GRIPPER
from svip.cell.kinematics import Pose, gripper_poses
from svip.execution.held import HeldObject, HeldObjects
from svip.planning.scene import PerceivedObject, PlanningScene

Q = np.array([0, -0.96, 1.16, 0, -0.3, 0, 0.6, 0, -0.96, 1.16, 0, -0.3, 0, 0.6])
HALF = np.array([0.03, 0.01, 0.01])


def resting_box(centre, yaw: float = 0.0, name: str = "peg") -> PerceivedObject:
    """A box's top face as a camera above sees it, its box resting on the table."""
    xs, ys = np.meshgrid(np.linspace(-HALF[0], HALF[0], 13), np.linspace(-HALF[1], HALF[1], 5))
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.column_stack([xs.ravel(), ys.ravel()])
    xy = local @ np.array([[c, s], [-s, c]]) + np.asarray(centre[:2])
    cloud = np.column_stack([xy, np.full(len(xy), centre[2] + HALF[2])])
    return PerceivedObject(name, cloud, np.asarray(centre, dtype=float), yaw, HALF.copy())


def yawed(pose: Pose, yaw: float, shift) -> Pose:
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    return Pose(R @ pose.position + np.asarray(shift), R @ pose.rotation)


def pointing_down(position, yaw: float) -> Pose:
    """A gripper pointing down at `position`, its fingers closing across an axis at `yaw`."""
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    return Pose(np.asarray(position, dtype=float), R @ np.diag([1.0, -1.0, -1.0]))


def test_a_held_object_moves_rigidly_with_the_gripper() -> None:
    model = resting_box([0.1, 0.5, HALF[2]], yaw=0.3)
    gripper = pointing_down([0.1, 0.5, HALF[2] + 0.08], 0.3)  # fingers closing across it
    held = HeldObject.picked(model, 0.08, gripper)
    lifted = held.at(gripper)  # where it was lifted to: straight above where it rested
    assert np.allclose(lifted.centre, [0.1, 0.5, HALF[2] + 0.08])
    assert lifted.yaw == pytest.approx(0.3)
    turn, shift = 0.5, np.array([0.02, -0.03, 0.1])
    moved = held.at(yawed(gripper, turn, shift))
    c, s = math.cos(turn), math.sin(turn)
    expected = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ lifted.centre + shift
    assert np.allclose(moved.centre, expected)
    assert moved.yaw == pytest.approx(0.3 + turn)
    assert np.allclose(moved.cloud.mean(axis=0)[:2], moved.centre[:2], atol=1e-9)
    assert not moved.resting


@pytest.mark.parametrize("turn_deg", [12.0, -20.0, 60.0])
def test_the_grasp_takes_the_objects_axis_and_centre_across_from_the_fingers(turn_deg) -> None:
    """A peg seen resting 12 or 20 degrees off square to the closing fingers and 4 mm aside
    of them is held as the closed fingers leave it: its axis square to their closing axis, its
    centre between them, its position along its axis and its height as seen. Seen 60 degrees
    off, the fingers did not close across it: the account keeps the view."""
    grip_yaw = 0.3
    gripper = pointing_down([0.1, 0.5, HALF[2] + 0.08], grip_yaw)
    axis = np.array([math.cos(grip_yaw), math.sin(grip_yaw), 0.0])
    across = np.array([-axis[1], axis[0], 0.0])
    seen_centre = np.array([0.1, 0.5, HALF[2]]) + 0.015 * axis + 0.004 * across
    seen_yaw = grip_yaw + math.radians(turn_deg)
    held = HeldObject.picked(resting_box(seen_centre, seen_yaw), 0.08, gripper, 30.0)
    lifted = held.at(gripper)
    if abs(turn_deg) > 30:
        assert lifted.yaw == pytest.approx(seen_yaw)
        assert np.allclose(lifted.centre, seen_centre + np.array([0, 0, 0.08]))
        return
    assert lifted.yaw == pytest.approx(grip_yaw)
    offset = lifted.centre - gripper.position
    assert np.dot(offset, across) == pytest.approx(0.0, abs=1e-9)  # between the fingers
    assert np.dot(offset, axis) == pytest.approx(0.015)  # along: as seen
    assert lifted.centre[2] == pytest.approx(seen_centre[2] + 0.08)
    assert np.allclose(lifted.cloud.mean(axis=0)[:2], lifted.centre[:2], atol=1e-9)


def test_a_leaning_peg_picked_keeps_its_tilted_frame_and_is_level_when_turned_level() -> None:
    """A peg perceived leaning (its frame pitched by its lean, PerceivedObject.pitch) picked
    by a gripper pitched with it keeps that frame in the grasp, not one squared upright to the
    fingers: turned so that the peg's axis is level, the account puts it level (its yaw, its
    centre where the turn takes it), as the insertion's start has it."""
    from svip.planning.scene import pose_matrix

    lean = math.radians(25.0)
    along = np.linspace(-0.06, 0.06, 41)
    centre = np.array([0.1, 0.5, 0.06 * math.sin(lean) + 0.01 * math.cos(lean)])
    top = centre + np.outer(along, [math.cos(lean), 0.0, math.sin(lean)])
    top[:, 2] += 0.01 * math.cos(lean)
    cloud = np.vstack([top + np.array([0.0, dy, 0.0]) for dy in (-0.008, 0.0, 0.008)])
    model = PerceivedObject("peg", cloud, centre, 0.0, np.array([0.05, 0.01, 0.03]))
    assert abs(math.degrees(model.pitch) + 25.0) < 2.5  # its +x end raised
    frame = pose_matrix(model.pose)
    down = np.diag([1.0, -1.0, -1.0])  # pointing down, square to a level peg
    gripper = Pose(frame[:3, 3] + 0.08 * frame[:3, 2], frame[:3, :3] @ down)
    lifted_gripper = Pose(gripper.position + np.array([0.0, 0.0, 0.08]), gripper.rotation)
    held = HeldObject.picked(model, 0.08, lifted_gripper)
    level = np.eye(4)
    level[:3, 3] = [0.2, 0.4, 0.15]
    G = level @ np.linalg.inv(frame) @ lifted_gripper.matrix  # the gripper turned to level it
    at = held.at(Pose(G[:3, 3], G[:3, :3]))
    lifted_frame = frame.copy()
    lifted_frame[2, 3] += 0.08
    expected = level @ np.linalg.inv(frame) @ lifted_frame
    assert np.allclose(at.centre, expected[:3, 3], atol=1e-9)
    assert at.yaw == pytest.approx(0.0, abs=1e-9)
    assert abs(float(expected[2, 0])) < 1e-9  # level: the frame's x has no rise
    assert np.ptp(at.cloud[:, 2]) < 0.005  # its top face level (5 cm of rise when squared)


def account(opening: float = 0.6):
    """A scene whose left gripper holds a peg picked 8 cm below it, and the account of it."""
    q = Q.copy()
    q[GRIPPER["left"]] = opening
    gripper = gripper_poses(q)["left"]
    rest = gripper.position - np.array([0.0, 0.0, 0.08])
    holding = HeldObjects(agreement_m=0.05, min_opening=0.08)
    holding.picked("left", "peg", HeldObject.picked(resting_box(rest), 0.08, gripper))
    return q, holding, holding.held["left"][1].at(gripper)


def test_a_badly_read_held_object_is_where_its_grasp_puts_it() -> None:
    q, holding, believed = account()
    # perception's box of the held peg: a quarter turn off, 3 cm aside, stood on the table
    bad = replace_pose(believed, believed.centre + np.array([0.03, 0.0, -0.05]), believed.yaw + 1.5)
    events: list[str] = []
    scene = holding.apply(PlanningScene(q, {"peg": bad}), events.append)
    assert np.allclose(scene.objects["peg"].centre, believed.centre)
    assert scene.objects["peg"].yaw == pytest.approx(believed.yaw)
    assert holding.holding("left") == "peg" and not events
    # hidden from the camera (under the fingers): it is still held, where the grasp puts it
    hidden = holding.apply(PlanningScene(q, {}))
    assert np.allclose(hidden.objects["peg"].centre, believed.centre)


def replace_pose(obj: PerceivedObject, centre, yaw: float) -> PerceivedObject:
    from dataclasses import replace

    return replace(obj, centre=np.asarray(centre, dtype=float), yaw=float(yaw))


@pytest.mark.parametrize(
    "why",
    ["seen 10 cm away", "seen fallen onto the table", "the gripper closed on nothing"],
)
def test_perception_that_contradicts_the_account_ends_it(why: str) -> None:
    q, holding, believed = account(opening=0.02 if "closed" in why else 0.6)
    if why == "seen fallen onto the table":
        seen = resting_box([*believed.centre[:2], HALF[2]])  # dropped straight down
    else:
        seen = replace_pose(believed, believed.centre + np.array([0.10, 0.0, 0.0]), believed.yaw)
    events: list[str] = []
    scene = holding.apply(PlanningScene(q, {"peg": seen}), events.append)
    assert holding.holding("left") is None
    assert scene.objects["peg"] is seen  # perception stands
    assert len(events) == 1 and "taken as perceived" in events[0], events
    assert holding.apply(PlanningScene(q, {"peg": seen})).objects["peg"] is seen


def test_a_place_or_a_pick_by_the_other_arm_ends_the_account() -> None:
    _, holding, _ = account()
    entry = holding.held["left"][1]
    holding.picked("right", "peg", entry)  # handed over: one arm holds it
    assert holding.holding("left") is None and holding.holding("right") == "peg"
    holding.released("right")
    assert not holding.held
    with pytest.raises(ValueError, match="agreement_m"):
        HeldObjects(agreement_m=0.0, min_opening=0.08)


def test_an_untouched_object_seen_in_the_air_rests_where_it_was_seen_resting() -> None:
    """A socket no pick or skill has moved, seen 25 cm up (its mask bled onto the arm that
    hovers over it), is where it was last seen resting; one that was picked is as seen."""
    from svip.execution.executive import rest_untouched
    from svip.planning.scene import PerceivedObject, PlanningScene

    def box(z: float) -> PerceivedObject:
        centre = np.array([-0.15, 0.5, z])
        half = np.array([0.06, 0.022, 0.022])
        cloud = centre + np.array(
            [
                [dx, dy, half[2] * (1 if z > 0.1 else -1)]
                for dx in (-0.05, 0.05)
                for dy in (-0.02, 0.02)
            ]
        )
        return PerceivedObject("socket", cloud, centre, 0.0, half, height=0.044)

    q = np.zeros(14)
    resting: dict = {}
    on_table = PlanningScene(q, {"socket": box(0.022)})
    scene, floating = rest_untouched(on_table, resting, set())
    assert floating == [] and "socket" in resting
    in_the_air = PlanningScene(q, {"socket": box(0.25)})
    scene, floating = rest_untouched(in_the_air, resting, set())
    assert floating == ["socket"] and scene.objects["socket"].centre[2] == 0.022
    scene, floating = rest_untouched(in_the_air, resting, {"socket"})  # picked: as seen
    assert floating == [] and scene.objects["socket"].centre[2] == 0.25


def test_an_untouched_object_seen_only_on_the_arm_above_it_is_no_pillar() -> None:
    """A cube whose visible points are all on the arm above it (20-31 cm up, its mask bled
    there), which perception stood on the table as a 31 cm pillar (floor on the table, no known
    height yet), rests where it was seen resting; seen from above with its top face only (the
    sides hidden), it is as seen."""
    from svip.execution.executive import rest_untouched
    from svip.planning.scene import PerceivedObject, PlanningScene

    def cube(low: float, high: float) -> PerceivedObject:
        rng = np.random.default_rng(0)
        cloud = np.column_stack(
            [rng.uniform(-0.1, -0.07, 40), rng.uniform(0.47, 0.51, 40), rng.uniform(low, high, 40)]
        )
        half = np.array([0.02, 0.02, high / 2])  # perception's box, stood on the table
        centre = np.array([-0.086, 0.488, high / 2])
        return PerceivedObject("cube_2", cloud, centre, 0.0, half)

    q = np.zeros(14)
    resting: dict = {}
    scene, floating = rest_untouched(PlanningScene(q, {"cube_2": cube(0.0, 0.046)}), resting, set())
    assert floating == [] and "cube_2" in resting
    pillar = cube(0.20, 0.31)
    assert pillar.standing and pillar.floor() == 0.0  # the old rule (floors) saw no rise
    scene, floating = rest_untouched(PlanningScene(q, {"cube_2": pillar}), resting, set())
    assert floating == ["cube_2"] and scene.objects["cube_2"].top < 0.05
    top_face = cube(0.044, 0.046)
    scene, floating = rest_untouched(PlanningScene(q, {"cube_2": top_face}), resting, set())
    assert floating == [] and scene.objects["cube_2"] is top_face


def test_an_untouched_object_unseen_in_its_container_is_kept_there() -> None:
    """The first cube dropped in the bin, covered by the next ones from the camera above, is
    where it was last seen resting; one unseen on the table, or one picked since, is not."""
    from svip.execution.executive import rest_covered, rest_untouched
    from svip.planning.scene import PerceivedObject, PlanningScene
    from svip.scene_graph.settings import Region

    def cube(name: str, x: float, y: float) -> PerceivedObject:
        centre = np.array([x, y, 0.022])
        cloud = centre + np.array(
            [[dx, dy, 0.02] for dx in (-0.015, 0.015) for dy in (-0.015, 0.015)]
        )
        return PerceivedObject(name, cloud, centre, 0.0, np.array([0.02, 0.02, 0.022]))

    bin_region = Region("corner_bin", -0.34, 0.84, 0.0, 0.11, 0.08, container=True)
    q, resting = np.zeros(14), {}
    first = PlanningScene(
        q, {"cube": cube("cube", -0.34, 0.84), "cube_2": cube("cube_2", 0.1, 0.5)}
    )
    rest_untouched(first, resting, set())
    assert set(resting) == {"cube", "cube_2"}
    neither = PlanningScene(q, {})
    scene, covered = rest_covered(neither, resting, set(), [bin_region])
    assert covered == ["cube"] and set(scene.objects) == {"cube"}  # the table's cube_2 is not
    scene, covered = rest_covered(neither, resting, {"cube"}, [bin_region])  # picked since
    assert covered == [] and not scene.objects


def test_an_unmeasured_object_below_the_grasp_does_not_end_the_account() -> None:
    # A lifted socket's mask bled onto the table behind it (a fragment 11 cm below the grasp)
    # ended the account of a socket in the fingers (xy-ood 730015); perception now names such a
    # reading unmeasured (svip.perception.evidence), and it is as hidden. Measured, the same
    # reading is the object dropped.
    model = resting_box([0.1, 0.5, HALF[2]])
    poses = gripper_poses(Q)
    held = HeldObject.picked(model, 0.08, poses["left"])
    below = resting_box([0.12, 0.5, HALF[2]])
    for unmeasured, kept in ((True, True), (False, False)):
        holding = HeldObjects(0.02, 0.1)
        holding.picked("left", "peg", held)
        seen = dataclasses.replace(below, unmeasured=unmeasured)
        said = []
        out = holding.apply(PlanningScene(Q, {"peg": seen}, 0.0), said.append)
        assert (holding.holding("left") == "peg") is kept
        if kept:
            assert out.objects["peg"].centre[2] > seen.centre[2] + 0.05  # where the grasp is
            assert not said
        else:
            assert out.objects["peg"] is seen and "low" in said[0]
