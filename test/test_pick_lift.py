"""A pick's lift, judged from the object's points before and after it
(svip.execution.executive.lifted): a view with the arm over the object, its mask bled onto the
arm, is no measure of where the object rested. And the transfer's check that the object is in
the gripper: a reading perception did not measure (Perception.unmeasured) decides nothing."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from svip.cell.kinematics import gripper_poses
from svip.execution.executive import (
    Executive,
    ExecutiveSettings,
    StepFailed,
    declared_half_height,
    lifted,
)
from svip.planning.scene import PerceivedObject, PlanningScene

HALF = np.array([0.06, 0.022, 0.022])  # the socket's declared box
RISE = 0.04  # half the executive's 8 cm lift


def socket(top_z: float, extra: np.ndarray | None = None) -> PerceivedObject:
    """The socket's top face at `top_z` as a camera above sees it, and `extra` points."""
    xs, ys = np.meshgrid(np.linspace(-0.06, 0.06, 13), np.linspace(-0.022, 0.022, 5))
    cloud = np.column_stack([xs.ravel() - 0.28, ys.ravel() + 0.44, np.full(xs.size, top_z)])
    if extra is not None:
        cloud = np.vstack([cloud, extra])
    return PerceivedObject("socket", cloud, np.array([-0.28, 0.44, 0.022]), 0.0, HALF.copy())


def bled_onto_the_arm(z: float, n: int) -> np.ndarray:
    """n points of the arm over the socket, at height z, that its mask bled onto."""
    xy = np.linspace([-0.30, 0.43], [-0.26, 0.45], n)
    return np.column_stack([xy, np.full(n, z)])


def test_the_declared_heights_are_the_shapes() -> None:
    assert 2 * declared_half_height("socket") == pytest.approx(0.044)
    assert 2 * declared_half_height("pole") > 0.2  # a cylinder's


def test_a_lift_counts_from_the_resting_top_not_from_the_arm_the_mask_bled_onto() -> None:
    # before: the socket resting (its top at 4.4 cm) and twice as many points of the arm
    # hovering over it at 20 cm (the bled view); after: the socket 8 cm up in the fingers,
    # with some of the fingers at 21 cm
    before = socket(0.044, bled_onto_the_arm(0.20, 130))
    after = socket(0.124, bled_onto_the_arm(0.21, 20))
    assert before.resting
    assert float(np.median(after.cloud[:, 2]) - np.median(before.cloud[:, 2])) < RISE
    assert lifted(before, after, RISE, 2 * HALF[2])


def test_a_socket_left_on_the_table_is_not_lifted_whatever_its_views() -> None:
    before = socket(0.044, bled_onto_the_arm(0.20, 130))
    stayed = socket(0.046, bled_onto_the_arm(0.12, 10))  # the closed fingers just above it
    assert not lifted(before, stayed, RISE, 2 * HALF[2])
    assert not lifted(socket(0.044), socket(0.046), RISE, 2 * HALF[2])
    assert lifted(socket(0.044), socket(0.124), RISE, 2 * HALF[2])
    assert lifted(None, socket(0.124), RISE, 2 * HALF[2])
    assert not lifted(None, socket(0.044), RISE, 2 * HALF[2])


def test_the_transfer_check_takes_no_verdict_from_an_unmeasured_reading() -> None:
    # the socket in the left fingers, no held account; perception reads it 9 cm beside and
    # below the gripper, on the table (a fragment of its mask bled there, xy-ood 730015)
    q = np.array([0, -0.96, 1.16, 0, -0.3, 0, 0.6, 0, -0.96, 1.16, 0, -0.3, 0, 0.6])
    grip = gripper_poses(q)["left"].position
    shift = np.array([grip[0] + 0.09 + 0.28, grip[1] - 0.44, 0.0])
    centre = np.array([grip[0] + 0.09, grip[1], 0.007])
    on_table = PerceivedObject("socket", socket(0.014).cloud + shift, centre, 0.0, HALF.copy())
    executive = Executive.__new__(Executive)  # the check reads the settings alone
    executive.settings = ExecutiveSettings.load()
    with pytest.raises(StepFailed, match="not in the left gripper"):
        executive._check_in_hand("left", "socket", PlanningScene(q, {"socket": on_table}, 0.0))
    unmeasured = dataclasses.replace(on_table, unmeasured=True)
    executive._check_in_hand("left", "socket", PlanningScene(q, {"socket": unmeasured}, 0.0))
