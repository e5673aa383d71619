"""Trajectories and the bridge's command multiplexer."""

from __future__ import annotations

import numpy as np
import pytest

from svip.control import CommandMux, JointTrajectory


def test_trajectory_interpolates_and_holds_the_ends() -> None:
    traj = JointTrajectory([0.0, 1.0], [[0.0] * 6, [1.0] * 6])
    np.testing.assert_allclose(traj.sample(0.25), 0.25)
    np.testing.assert_allclose(traj.sample(5.0), 1.0)
    np.testing.assert_allclose(traj.sample(-1.0), 0.0)


@pytest.mark.parametrize(
    ("times", "positions", "message"),
    [
        ([0.0, 0.0], [[0] * 6, [1] * 6], "strictly increase"),
        ([0.0], [[np.nan] * 6], "NaN"),
        ([0.0, 1.0], [[0] * 6], "positions of shape"),
        ([], np.zeros((0, 6)), "no waypoints"),
    ],
)
def test_bad_trajectories_are_rejected(times, positions, message) -> None:
    with pytest.raises(ValueError, match=message):
        JointTrajectory(times, positions)


def test_from_path_respects_velocity_limits() -> None:
    path = np.array([[0.0, 0.0], [1.0, 0.1], [1.0, 2.1]])
    traj = JointTrajectory.from_path(path, max_velocity=[2.0, 1.0])
    speeds = np.abs(np.diff(traj.positions, axis=0)) / np.diff(traj.times)[:, None]
    assert np.all(speeds <= np.array([2.0, 1.0]) + 1e-9)
    assert traj.duration == pytest.approx(0.5 + 2.0)


def test_mux_trajectory_covers_one_arm_and_action_cancels_it() -> None:
    mux = CommandMux(np.zeros(14))
    mux.set_trajectory("right", JointTrajectory([0.0, 1.0], [[0] * 7, [1] * 7]), start_time=10.0)
    target = mux.target(10.5)
    np.testing.assert_allclose(target[7:], 0.5)
    np.testing.assert_allclose(target[:7], 0.0)
    assert mux.busy(10.5) == ["right"]
    np.testing.assert_allclose(mux.target(12.0)[7:], 1.0)
    assert mux.busy(12.0) == []
    mux.set_trajectory("left", JointTrajectory([0.0, 1.0], [[0] * 6, [1] * 6]), start_time=0.0)
    mux.set_action(np.full(14, 0.3))
    np.testing.assert_allclose(mux.target(0.5), 0.3)
    with pytest.raises(ValueError, match="14 finite"):
        mux.set_action(np.zeros(13))
    with pytest.raises(ValueError, match="arm must be"):
        mux.set_trajectory("middle", JointTrajectory([0.0], [[0] * 6]), 0.0)


def test_hold_brings_a_stopped_policys_command_onto_the_joints() -> None:
    from svip.execution.cell import hold_trajectories

    q = np.array([0.0, -0.9, 1.1, 0.0, -0.3, 0.0, 1.0] * 2)
    command = q.copy()
    command[8] += 0.2  # the right arm was pushed toward a target it did not reach
    command[13] = 0.4  # the right gripper's command is kept
    limits = np.full(6, 1.0)  # per arm joint
    out = hold_trajectories(command, q, limits, speed=0.5)
    assert [arm for arm, _ in out] == ["right"]
    trajectory = out[0][1]
    assert np.allclose(trajectory.positions[0][:6], command[7:13])
    assert np.allclose(trajectory.positions[-1][:6], q[7:13])
    assert trajectory.duration >= 0.2 / 0.5 - 1e-9  # within half the velocity limit
    assert hold_trajectories(q, q, limits) == []


def test_hold_stops_at_a_joint_range_the_arm_was_pushed_past() -> None:
    """Measured joints past a range (a contact pushed the arm there) are held at the range's
    end: a hold onto them is a trajectory the cell's limits refuse."""
    from svip.control.limits import CommandLimits
    from svip.execution.cell import hold_trajectories

    # the vx300s ranges of the gym-aloha MJCF (wrist_angle -1.8675 .. 2.23402)
    low = np.array([-3.14158, -1.85005, -1.76278, -3.14158, -1.8675, -3.14158])
    high = np.array([3.14158, 1.25664, 1.6057, 3.14158, 2.23402, 3.14158])
    lower, upper = {"left": low, "right": low}, {"left": high, "right": high}
    names = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate")
    checks = CommandLimits(names, lower, upper, np.full(6, 3.14159), 0.02, 1e-6)
    q = np.array([0.0, -0.9, 1.1, 0.0, -0.3, 0.0, 1.0] * 2)
    command = q.copy()
    q[11] = upper["right"][4] + 0.1  # the right wrist_angle, past its upper end
    limits = np.full(6, 3.0)
    ((arm, unclipped),) = hold_trajectories(command, q, limits)
    with pytest.raises(ValueError, match="wrist_angle leaves its joint range"):
        checks.checked_trajectory(arm, unclipped, command[7:13])
    ((arm, held),) = hold_trajectories(command, q, limits, ranges=(lower, upper))
    assert arm == "right"
    assert held.positions[-1][4] == pytest.approx(upper["right"][4])
    checks.checked_trajectory(arm, held, command[7:13])  # accepted
