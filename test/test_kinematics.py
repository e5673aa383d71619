"""FK/IK of the gripper-centre frames: round trips, limits, unreachable answers."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from svip.cell.env import InsertionCell
from svip.cell.kinematics import (
    Pose,
    arm_kinematics,
    can_grasp_from_above,
    is_reachable,
    rotation_error_vector,
    top_down_rotation,
)

ARMS = ("left", "right")
MARGIN = 0.1  # rad inside the joint limits: configurations strictly inside the workspace


def random_configurations(arm: str, n: int, seed: int) -> np.ndarray:
    k = arm_kinematics(arm)
    rng = np.random.default_rng(seed)
    return rng.uniform(k.lower + MARGIN, k.upper - MARGIN, size=(n, 6))


@pytest.mark.parametrize("arm", ARMS)
def test_fk_matches_the_cell(arm: str) -> None:
    cell = InsertionCell()
    cell.reset("id", 0)
    q = np.array([0.3, -0.5, 0.6, 0.4, 0.2, -0.7])
    cell.data.qpos[cell.arms[arm].qpos_adr] = q
    mujoco.mj_forward(cell.model, cell.data)
    pose = arm_kinematics(arm).fk(q)
    np.testing.assert_allclose(pose.position, cell.gripper_centre(arm), atol=1e-12)


@pytest.mark.parametrize("arm", ARMS)
def test_gripper_centre_is_between_the_fingers(arm: str) -> None:
    cell = InsertionCell()
    cell.reset("id", 0)
    prefix = cell.cfg.arm_prefix[arm]
    left = cell.data.xpos[cell.model.body(f"{prefix}/left_finger_link").id]
    right = cell.data.xpos[cell.model.body(f"{prefix}/right_finger_link").id]
    site = cell.gripper_centre(arm)
    rot = cell.data.site_xmat[cell.arms[arm].site_id].reshape(3, 3)
    # In the site frame the two finger bodies are mirror images across y = 0.
    local_left, local_right = rot.T @ (left - site), rot.T @ (right - site)
    assert local_left[1] == pytest.approx(-local_right[1], abs=1e-9)
    assert local_left[1] > 0.02


@pytest.mark.parametrize("arm", ARMS)
def test_ik_round_trips_random_reachable_poses(arm: str) -> None:
    k = arm_kinematics(arm)
    failures = []
    for q in random_configurations(arm, 60, seed=11 if arm == "left" else 12):
        target = k.fk(q)
        result = k.ik(target)
        assert result.reason in ("ok", "unreachable")
        if not result.success:
            failures.append(q)
            continue
        assert np.all(result.q >= k.lower) and np.all(result.q <= k.upper)
        # Check independently of the solver's own error numbers.
        reached = k.fk(result.q)
        assert np.linalg.norm(reached.position - target.position) < 1e-3
        angle = np.linalg.norm(rotation_error_vector(target.rotation, reached.rotation))
        assert math.degrees(angle) < 0.5
        assert result.position_error < 1e-3 and math.degrees(result.rotation_error) < 0.5
    assert failures == []


@pytest.mark.parametrize("arm", ARMS)
def test_ik_from_a_nearby_guess_stays_near_it(arm: str) -> None:
    k = arm_kinematics(arm)
    q = np.array([0.2, -0.3, 0.5, 0.1, 0.9, -0.2])
    result = k.ik(k.fk(q), q + 0.05)
    assert result.success
    np.testing.assert_allclose(result.q, q, atol=1e-3)


@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.parametrize(
    "position", [[0.0, 3.0, 0.2], [0.0, 0.5, 1.5], [2.0, 0.5, 0.05]], ids=["far", "high", "wide"]
)
def test_far_poses_are_unreachable(arm: str, position: list[float]) -> None:
    result = arm_kinematics(arm).ik(Pose(np.array(position), top_down_rotation(0.0)))
    assert not result.success
    assert result.reason == "unreachable"
    assert result.position_error > 0.1
    assert not is_reachable(arm, np.array(position))


def test_beyond_the_reach_of_one_arm_within_that_of_the_other() -> None:
    # On the table at the right edge: the right arm grasps it from above, the left cannot.
    position = np.array([0.28, 0.5, 0.03])
    assert can_grasp_from_above("right", position, 0.0, math.radians(30))
    assert not can_grasp_from_above("left", position, 0.0, math.radians(30))
    assert not is_reachable("left", position, top_down_rotation(0.0))


def test_id_grasps_are_reachable() -> None:
    for x, arm in ((-0.15, "left"), (0.15, "right")):
        for y in (0.4, 0.5, 0.6):
            assert is_reachable(arm, np.array([x, y, 0.03]), top_down_rotation(0.0)) or (
                is_reachable(arm, np.array([x, y, 0.03]), top_down_rotation(math.pi))
            )


def test_orientation_only_matters_when_given() -> None:
    # Straight up above the shoulder at full stretch: the position is reachable, pointing down
    # there is not.
    k = arm_kinematics("left")
    position = k.shoulder + np.array([0.0, 0.0, 0.75])
    assert is_reachable("left", position)
    assert not is_reachable("left", position, top_down_rotation(0.0))


def test_bad_inputs() -> None:
    k = arm_kinematics("left")
    with pytest.raises(ValueError, match="6 finite numbers"):
        k.fk(np.zeros(5))
    with pytest.raises(ValueError, match="position"):
        Pose(np.array([0.0, math.nan, 0.0]))
    with pytest.raises(ValueError, match="rotation"):
        Pose(np.zeros(3), np.ones((3, 3)))
    with pytest.raises(ValueError, match="unknown arm"):
        from svip.cell.kinematics import ArmKinematics

        ArmKinematics("middle")


def test_pose_quaternion_round_trip() -> None:
    rot = top_down_rotation(0.4)
    pose = Pose.from_quaternion(np.zeros(3), Pose(np.zeros(3), rot).quaternion)
    np.testing.assert_allclose(pose.rotation, rot, atol=1e-12)
