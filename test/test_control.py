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
