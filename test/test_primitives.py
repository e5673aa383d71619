"""Motion primitives executed on the simulated cell (object poses from the simulator are used
here only as ground truth to aim the primitives; the planner aims them from perception)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from svip.cell.bridge import CellBridge
from svip.cell.kinematics import Pose, arm_kinematics, top_down_rotation
from svip.collision import CollisionWorld
from svip.planning.motion import MotionPlanner
from svip.primitives import PrimitiveError, cartesian_path, pick_trajectory, place_trajectory, timed
from svip.primitives.trajectories import back_off_trajectory


def run(bridge: CellBridge, arm: str, trajectory) -> None:
    bridge.submit_trajectory(arm, trajectory)
    while bridge.busy():
        bridge.step()


def peg_pose(bridge: CellBridge) -> tuple[np.ndarray, float]:
    state = bridge.cell.object_state("peg")
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, state.quaternion)
    return state.position, float(np.arctan2(R[3], R[0]))


@pytest.mark.parametrize("seed", [2, 5])
def test_transit_pick_place_moves_the_peg(seed: int) -> None:
    bridge = CellBridge("xyh-ood", seed)
    velocity = bridge.cell.velocity_limits
    position, yaw = peg_pose(bridge)
    # the right arm faces -x: of the two top-down grasps across the peg, take the one nearer pi
    rot = top_down_rotation(yaw if abs(np.cos(yaw)) < 1e-9 or np.cos(yaw) < 0 else yaw + np.pi)
    grasp = Pose(np.array([position[0], position[1], 0.018]), rot)
    pre = Pose(grasp.position + np.array([0.0, 0.0, 0.08]), rot)
    q_pre = arm_kinematics("right").ik(pre, bridge.cell.arm_qpos("right"))
    assert q_pre.success
    planner = MotionPlanner(CollisionWorld(bridge.cell.model))
    goal = bridge.cell.qpos()
    goal[7:13] = q_pre.q
    motion = planner.plan("right", bridge.cell.qpos(), goal)
    assert motion.success
    run(bridge, "right", timed(motion.path, 1.0, velocity))
    pick, _ = pick_trajectory("right", [pre, grasp], bridge.cell.arm_qpos("right"), velocity)
    run(bridge, "right", pick)
    lifted = bridge.cell.object_state("peg").position
    assert lifted[2] > 0.06, "the peg was lifted with the gripper"
    target = Pose(np.array([0.12, 0.45, 0.09]), top_down_rotation(np.pi))
    to_place = arm_kinematics("right").ik(target, bridge.cell.arm_qpos("right"))
    assert to_place.success
    path = np.stack([bridge.cell.arm_qpos("right"), to_place.q])
    run(bridge, "right", timed(path, 0.0, velocity))
    down = Pose(np.array([0.12, 0.45, 0.025]), target.rotation)
    place, _ = place_trajectory("right", [target, down], bridge.cell.arm_qpos("right"), velocity)
    run(bridge, "right", place)
    for _ in range(25):
        bridge.step()
    final = bridge.cell.object_state("peg").position
    assert np.hypot(final[0] - 0.12, final[1] - 0.45) < 0.02 and final[2] < 0.03


def test_unreachable_path_is_an_error() -> None:
    kin = arm_kinematics("left")
    far = [Pose(np.array([0.9, 0.5, 0.05]), top_down_rotation(0.0))]
    with pytest.raises(PrimitiveError, match="unreachable"):
        cartesian_path(kin, far, kin.start_q)


def test_a_trajectory_is_checked_at_once_and_may_not_last_for_ever() -> None:
    """Every tick of a trajectory is checked before it is accepted: a 600 s hold at once, one
    of 2^31 s refused by its length (it asked for 800 GiB of ticks), nothing moved."""
    import time

    from svip.cell.bridge import MAX_TRAJECTORY_S
    from svip.control import JointTrajectory

    bridge = CellBridge("id", 0)
    q = bridge.cell.arm_qpos("right")
    started = time.perf_counter()
    bridge.submit_trajectory("right", JointTrajectory([0.0, MAX_TRAJECTORY_S], [q, q]))
    assert time.perf_counter() - started < 1.0 and bridge.busy() == ["right"]
    bridge.reset("id", 0)
    with pytest.raises(ValueError, match="longer than 600 s"):
        bridge.submit_trajectory("right", JointTrajectory([0.0, 2.0**31 - 1], [q, q]))
    assert not bridge.busy() and bridge.cell.step_count == 0


def test_a_tipped_release_turns_the_wrist_before_backing_off() -> None:
    """A drop from fingers that close vertically turns the open gripper a quarter about its own
    axis (the wrist's last joint), whichever way stays in its range, then backs off along the
    turned axis; without the turn the release is as before."""
    kin = arm_kinematics("left")
    above = Pose(np.array([-0.05, 0.55, 0.15]), top_down_rotation(0.0))
    release = Pose(np.array([-0.05, 0.55, 0.10]), above.rotation)
    q0 = kin.ik(above, kin.start_q).q
    velocity = np.full(6, 3.0)
    q_release = kin.ik(release, q0).q
    _, q_plain = place_trajectory("left", [above, release], q0, velocity)
    _, q_tipped = place_trajectory("left", [above, release], q0, velocity, tip_turn=np.pi / 2)
    # the turn is the wrist's last joint alone, a quarter either way
    assert abs(abs(q_tipped[5] - q_release[5]) - np.pi / 2) < 0.05
    assert np.allclose(q_tipped[:5], q_release[:5], atol=0.02)
    # without the turn it backs off up (a grasp from above); after the turn it stays where it
    # let go (the executive's next motion is planned)
    assert kin.fk(q_plain).position[2] > release.position[2] + 0.05
    assert np.linalg.norm(kin.fk(q_tipped).position - release.position) < 0.01


def test_an_open_gripper_backs_off_along_its_own_axis() -> None:
    """The way out of a contact (the handoff taker's fingers at the giver's): the gripper
    moves straight back along its axis by the distance asked, its attitude kept, open."""
    kin = arm_kinematics("left")
    q = np.array([0.0, -0.18, 1.01, -0.02, -0.75, 1.28])  # the left gripper at the handover
    trajectory = back_off_trajectory("left", q, np.full(6, 3.0), distance=0.08, speed=0.5)
    start, end = kin.fk(trajectory.positions[0, :6]), kin.fk(trajectory.positions[-1, :6])
    axis = start.rotation[:, 0]
    moved = end.position - start.position
    assert np.linalg.norm(moved) == pytest.approx(0.08, abs=2e-3)
    assert float(np.dot(moved, axis)) == pytest.approx(-0.08, abs=2e-3)  # backwards, straight
    assert np.allclose(end.rotation, start.rotation, atol=1e-2)
    assert np.all(trajectory.positions[:, 6] == 1.0)  # the gripper stays open
