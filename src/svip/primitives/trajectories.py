"""Joint trajectories (6 joints + gripper, for the bridge) of the motion primitives.

- transit / transfer: an OMPL joint path, timed within the velocity limits, gripper held;
- pick: along an object-centric approach trajectory tau_o (gripper poses in the world, from the
  generator and the object's perceived cloud) by IK, then close, then lift straight up;
- place: along the approach moved to the placement, open, back off along the gripper's axis.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from svip.cell.kinematics import ArmKinematics, Pose, arm_kinematics
from svip.control import JointTrajectory


class PrimitiveError(ValueError):
    """A primitive cannot be built (unreachable pose, a jump between IK solutions, ...)."""


def timed(
    path: np.ndarray,
    gripper: float | np.ndarray,
    velocity_limits: np.ndarray,
    speed: float = 0.5,
    min_segment_s: float = 0.02,
) -> JointTrajectory:
    """A 7-dof trajectory through a 6-joint path (K, 6), each joint at most speed * its limit;
    `gripper` is one value held, or one per waypoint."""
    path = np.asarray(path, dtype=np.float64)
    if path.ndim != 2 or path.shape[1] != 6 or len(path) < 1:
        raise ValueError(f"path must have shape (K, 6), got {path.shape}")
    g = np.broadcast_to(np.asarray(gripper, dtype=np.float64), (len(path),))
    full = np.column_stack([path, g])
    limits = np.r_[np.asarray(velocity_limits, dtype=np.float64) * speed, 2.5]
    if len(full) == 1:
        full = np.vstack([full, full])
    return JointTrajectory.from_path(full, limits, min_segment_s)


def cartesian_path(
    kin: ArmKinematics, poses: Sequence[Pose], q_start: np.ndarray, max_jump: float = 0.35
) -> np.ndarray:
    """IK of each pose in turn, warm-started from the previous solution: (len(poses), 6).

    Raises PrimitiveError when a pose is unreachable or consecutive solutions jump by more than
    max_jump rad in a joint (the arm would swing instead of following the path)."""
    q = np.asarray(q_start, dtype=np.float64)
    out = []
    for k, pose in enumerate(poses):
        result = kin.ik(pose, q, restarts=0 if k else None)
        if not result.success:
            raise PrimitiveError(
                f"{kin.arm}: pose {k} of the path unreachable ({result.position_error * 1e3:.1f} mm"
                f", {np.degrees(result.rotation_error):.1f} deg)"
            )
        if k and np.max(np.abs(result.q - q)) > max_jump:
            raise PrimitiveError(f"{kin.arm}: IK jumps {np.max(np.abs(result.q - q)):.2f} rad")
        q = result.q
        out.append(q)
    return np.array(out)


def _wrist_turn(kin: ArmKinematics, q: np.ndarray, turn: float) -> list[np.ndarray]:
    """Joint positions from q that turn the wrist's last joint by `turn` rad, whichever way
    stays inside its range (0.05 rad apart); PrimitiveError when neither does."""
    for signed in (turn, -turn):
        if kin.lower[-1] <= q[-1] + signed <= kin.upper[-1]:
            out = []
            for a in np.linspace(0.0, signed, max(2, int(np.ceil(abs(signed) / 0.05)) + 1)):
                step = np.array(q, dtype=np.float64)
                step[-1] += a
                out.append(step)
            return out
    raise PrimitiveError(f"place: the wrist cannot turn {math.degrees(turn):.0f} deg either way")


def _straight(start: Pose, end: Pose, spacing: float = 0.01) -> list[Pose]:
    """Poses from start to end in a straight line (rotation of `end`), `spacing` m apart."""
    n = max(2, int(np.ceil(np.linalg.norm(end.position - start.position) / spacing)) + 1)
    return [
        Pose(start.position + (end.position - start.position) * s, end.rotation)
        for s in np.linspace(0.0, 1.0, n)
    ]


def _densify(poses: Sequence[Pose], spacing: float = 0.01) -> list[Pose]:
    out = [poses[0]]
    for a, b in itertools.pairwise(poses):
        out += _straight(a, b, spacing)[1:]
    return out


def _move_actuate_move(
    first: np.ndarray,
    second: np.ndarray,
    grip_from: float,
    grip_to: float,
    actuate_s: float,
    velocity_limits: np.ndarray,
    speed: float,
    settle_s: float = 0.0,
) -> JointTrajectory:
    """Follow the joint path `first` with the gripper at grip_from, move the gripper to
    grip_to in place over actuate_s, hold still for settle_s (the fingers follow their command
    with a lag), then follow `second` (starting where `first` ends)."""
    first_part = timed(first, grip_from, velocity_limits, speed)
    n = max(2, round(actuate_s / 0.02))
    m = round(settle_s / 0.02)
    actuate_times = first_part.duration + np.linspace(0.02, actuate_s + 0.02 * m, n + m)
    grip = np.r_[np.linspace(grip_from, grip_to, n), np.full(m, grip_to)]
    actuate = np.column_stack([np.repeat(first[-1:], n + m, 0), grip])
    second_part = timed(np.vstack([first[-1:], second]), grip_to, velocity_limits, speed)
    times = np.concatenate(
        [first_part.times, actuate_times, actuate_times[-1] + second_part.times[1:]]
    )
    positions = np.vstack([first_part.positions, actuate, second_part.positions[1:]])
    return JointTrajectory(times, positions)


def pick_trajectory(
    arm: str,
    approach: Sequence[Pose],
    q_start: np.ndarray,
    velocity_limits: np.ndarray,
    lift_height: float = 0.08,
    close_s: float = 0.4,
    speed: float = 0.3,
) -> tuple[JointTrajectory, np.ndarray]:
    """Follow `approach` (pre-grasp ... grasp pose) with the gripper open, close, lift.

    Returns the trajectory and the final 6 joint positions. q_start must be the arm's
    configuration at the first pose (the transit ends there)."""
    if len(approach) < 1:
        raise PrimitiveError("pick: empty approach trajectory")
    kin = arm_kinematics(arm)
    down = cartesian_path(kin, _densify(list(approach)), q_start)
    grasp = approach[-1]
    up = Pose(grasp.position + np.array([0.0, 0.0, lift_height]), grasp.rotation)
    lift = cartesian_path(kin, _straight(grasp, up)[1:], down[-1])
    trajectory = _move_actuate_move(down, lift, 1.0, 0.0, close_s, velocity_limits, speed)
    return trajectory, lift[-1] if len(lift) else down[-1]


def place_trajectory(
    arm: str,
    approach: Sequence[Pose],
    q_start: np.ndarray,
    velocity_limits: np.ndarray,
    retreat: float = 0.08,
    open_s: float = 0.3,
    speed: float = 0.3,
    settle_s: float = 0.4,
    tip_turn: float = 0.0,
) -> tuple[JointTrajectory, np.ndarray]:
    """Follow `approach` (the grasp's approach moved to the placement: its last pose is the
    gripper where the object rests) holding the object, open, and back off straight along the
    gripper's own axis by `retreat` (up from a grasp from above, out sideways from a side grasp:
    the open fingers leave an upright pole without sweeping it over). q_start: the arm at the
    first pose; the gripper opens over open_s and the arm waits settle_s more before it backs
    off (fingers still closing on the object would drag it along). `tip_turn` (rad): before
    backing off, the open gripper turns this far about its own axis instead (a drop from fingers
    that close vertically: the object stays on the lower finger until it is tipped off). Returns
    the trajectory and the final 6 joint positions."""
    if len(approach) < 1:
        raise PrimitiveError("place: empty approach trajectory")
    kin = arm_kinematics(arm)
    down = cartesian_path(kin, _densify(list(approach)), q_start)
    release, q_release = approach[-1], down[-1]
    if tip_turn:
        # the wrist's last joint turns the open gripper about its own axis; the object has
        # fallen off then, and the arm leaves by a planned motion (no straight back-off from
        # a turned wrist: its IK flipped the wrist half a turn)
        away = np.stack(_wrist_turn(kin, q_release, tip_turn)[1:])
    else:
        back = Pose(release.position - retreat * release.rotation[:, 0], release.rotation)
        away = cartesian_path(kin, _straight(release, back)[1:], q_release)
    trajectory = _move_actuate_move(down, away, 0.0, 1.0, open_s, velocity_limits, speed, settle_s)
    return trajectory, away[-1]


def level_turn_poses(
    gripper: Pose, release: np.ndarray, lift: float, turns: int = 13
) -> list[Pose]:
    """The gripper's poses that set a leaning object down level: from `gripper` to `lift`
    above `release` (the gripper's 4x4 pose at the level set-down), turning as it goes
    (a slerp in `turns` steps: the turn is the object's whole lean, more than a carry may tilt
    it, so it is made in the air), then straight down to `release`. For place_trajectory."""
    from scipy.spatial.transform import Rotation, Slerp

    release = np.asarray(release, dtype=np.float64)
    above = release.copy()
    above[2, 3] += lift
    turn = Slerp([0.0, 1.0], Rotation.from_matrix([gripper.rotation, above[:3, :3]]))
    steps = np.linspace(0.0, 1.0, turns)
    poses = [
        Pose(gripper.position + f * (above[:3, 3] - gripper.position), R)
        for f, R in zip(steps, turn(steps).as_matrix(), strict=True)
    ]
    poses += [
        Pose(release[:3, 3] + f * (above[:3, 3] - release[:3, 3]), release[:3, :3])
        for f in (0.5, 0.0)
    ]
    return poses


def back_off_trajectory(
    arm: str,
    q_start: np.ndarray,
    velocity_limits: np.ndarray,
    distance: float = 0.08,
    speed: float = 0.3,
) -> JointTrajectory:
    """The open gripper backs off straight along its own axis by `distance` (m) from the arm
    at q_start (6): the way out of a contact the arm ended in (a failed skill's fingers beside
    the other gripper), which a motion planner cannot start from."""
    kin = arm_kinematics(arm)
    here = kin.fk(np.asarray(q_start, dtype=np.float64))
    back = Pose(here.position - distance * here.rotation[:, 0], here.rotation)
    path = cartesian_path(kin, _straight(here, back), q_start)
    return timed(path, 1.0, velocity_limits, speed)


def axis_approach_path(arm: str, q_goal: np.ndarray, distance: float) -> np.ndarray:
    """The joint path (K, 6) that ends at q_goal after its last `distance` (m) straight along
    the gripper's own axis, from the pose backed off that far (the first row). The way into a
    goal whose open fingers enclose what the other gripper holds (a handoff's taker): the
    demonstrated taker comes in along its axis, and a path ending in any other direction sweeps
    a finger into the held object. PrimitiveError when the backed-off poses have no IK."""
    kin = arm_kinematics(arm)
    q_goal = np.asarray(q_goal, dtype=np.float64)
    goal = kin.fk(q_goal)
    back = Pose(goal.position - distance * goal.rotation[:, 0], goal.rotation)
    path = cartesian_path(kin, _straight(goal, back), q_goal)[::-1].copy()
    path[-1] = q_goal  # the IK of the goal pose from the goal itself: the goal, to IK's tolerance
    return path


def joined_carry(
    q_start: dict[str, np.ndarray], shift: np.ndarray, spacing: float = 0.01
) -> dict[str, np.ndarray]:
    """Both arms' joint paths (each (K, 6), the same K) that move both gripper centres by the
    same `shift` (m, world), their rotations kept: two arms carrying the two parts of a joined
    pair (the inserted peg and socket) as one rigid body, first level over the target, then
    straight down onto it (a pair that came down on the way would be dragged over the table,
    and the scene graph monitor took the first support it rested near for the one it rests
    on). Waypoint k of one arm goes with waypoint k of the other (run them on one clock:
    joined_timing)."""
    shift = np.asarray(shift, dtype=np.float64).reshape(3)
    paths = {}
    for arm, q in q_start.items():
        kin = arm_kinematics(arm)
        here = kin.fk(np.asarray(q, dtype=np.float64))
        over = Pose(here.position + np.r_[shift[:2], 0.0], here.rotation)
        there = Pose(here.position + shift, here.rotation)
        paths[arm] = cartesian_path(kin, _densify([here, over, there], spacing), q)
    return paths


def joined_timing(
    paths: dict[str, np.ndarray],
    gripper: float,
    velocity_limits: np.ndarray,
    speed: float = 0.5,
) -> dict[str, JointTrajectory]:
    """One trajectory per arm on a common clock: every segment takes as long as the slower
    arm needs for it (each joint at most speed * its limit), so that the grippers keep their
    distance (timed alone, each arm would reach its waypoints at its own times and the pair
    held between them be pulled apart)."""
    arms = list(paths)
    joined = np.hstack([paths[a] for a in arms])
    limits = np.tile(np.asarray(velocity_limits, dtype=np.float64) * speed, len(arms))
    timing = JointTrajectory.from_path(joined, limits)
    out = {}
    for k, arm in enumerate(arms):
        positions = np.column_stack([joined[:, 6 * k : 6 * k + 6], np.full(len(joined), gripper)])
        out[arm] = JointTrajectory(timing.times, positions)
    return out
