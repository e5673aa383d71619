"""Forward and inverse kinematics of the vx300s arms' gripper-centre frames, from the model.

The gripper-centre frame is the site added by svip.cell.scene to each gripper_link (cell.yaml
`gripper`): x points out of the gripper between the fingers, y is the fingers' closing axis.
IK solves for a 6-D pose of that frame: damped least squares on MuJoCo's site Jacobian, joint
positions clamped to the model's ranges, first from a given guess, then from random restarts.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from functools import cache

import mujoco
import numpy as np

from svip.action_layout import ACTION_SIZE, ARM_JOINTS
from svip.cell.cell_config import ARMS, cell_config
from svip.cell.layout import ArmLayout, arm_layout
from svip.cell.scene import build_model
from svip.config import load_yaml, require


@dataclass(frozen=True)
class Pose:
    """A frame in the world: position (3,) and rotation matrix (3, 3) (columns = axes)."""

    position: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        p = np.asarray(self.position, dtype=float).reshape(-1)
        r = np.asarray(self.rotation, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"position must be 3 finite numbers, got {self.position!r}")
        if r.shape != (3, 3) or not np.allclose(r @ r.T, np.eye(3), atol=1e-6):
            raise ValueError("rotation must be a 3x3 rotation matrix")
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "rotation", r)

    @classmethod
    def from_quaternion(cls, position: np.ndarray, quaternion: np.ndarray) -> Pose:
        """From a (w, x, y, z) quaternion."""
        mat = np.zeros(9)
        quat = np.asarray(quaternion, dtype=float)
        mujoco.mju_quat2Mat(mat, quat / np.linalg.norm(quat))
        return cls(position, mat.reshape(3, 3))

    @property
    def matrix(self) -> np.ndarray:
        """The frame as a 4x4 homogeneous transform."""
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.rotation, self.position
        return T

    @property
    def quaternion(self) -> np.ndarray:
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, self.rotation.reshape(-1))
        return quat


@dataclass(frozen=True)
class IKResult:
    """The answer of an IK query. `reason` is 'ok', 'unreachable' or 'invalid target'."""

    success: bool
    q: np.ndarray
    position_error: float  # m
    rotation_error: float  # rad
    reason: str


@dataclass(frozen=True)
class IKSettings:
    position_tolerance: float
    rotation_tolerance: float  # rad
    converge_position: float
    converge_rotation: float
    damping: float
    max_step: float
    max_iterations: int
    restarts: int
    reachable_restarts: int
    seed: int

    @classmethod
    def from_config(cls) -> IKSettings:
        raw = require(load_yaml("cell.yaml"), "kinematics", "cell.yaml")
        w = "cell.yaml kinematics"
        return cls(
            position_tolerance=float(require(raw, "position_tolerance", w)),
            rotation_tolerance=math.radians(float(require(raw, "rotation_tolerance_deg", w))),
            converge_position=float(require(raw, "converge_position", w)),
            converge_rotation=float(require(raw, "converge_rotation", w)),
            damping=float(require(raw, "damping", w)),
            max_step=float(require(raw, "max_step", w)),
            max_iterations=int(require(raw, "max_iterations", w)),
            restarts=int(require(raw, "restarts", w)),
            reachable_restarts=int(require(raw, "reachable_restarts", w)),
            seed=int(require(raw, "seed", w)),
        )


def rotation_error_vector(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """World-frame rotation vector (axis * angle) that turns `current` into `target`."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, (target @ current.T).reshape(-1))
    vel = np.zeros(3)
    mujoco.mju_quat2Vel(vel, quat, 1.0)
    return vel


def top_down_rotation(yaw: float) -> np.ndarray:
    """Gripper pointing straight down, fingers closing across the horizontal axis at `yaw`.

    Gripper x = world -z; gripper y = the object's y axis (-sin yaw, cos yaw, 0); gripper z =
    the object's x axis (cos yaw, sin yaw, 0).
    """
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[0.0, -s, c], [0.0, c, s], [-1.0, 0.0, 0.0]])


class ArmKinematics:
    """FK and IK of one arm's gripper-centre site, on a private MjData of the base scene."""

    def __init__(self, arm: str, settings: IKSettings | None = None) -> None:
        if arm not in ARMS:
            raise ValueError(f"unknown arm {arm!r}; arms: {', '.join(ARMS)}")
        self.arm = arm
        self.settings = settings or IKSettings.from_config()
        self.model = build_model()
        self.data = mujoco.MjData(self.model)
        self.layout: ArmLayout = arm_layout(self.model, cell_config(), arm)
        self.lower = self.layout.lower
        self.upper = self.layout.upper
        # Joints whose range is a full turn (waist, forearm roll, wrist rotate) wrap around
        # instead of stopping at the range end.
        self.wraps = (self.upper - self.lower) >= 2 * math.pi - 1e-4
        self.start_q = np.asarray(cell_config().start_arm)
        self._jacp = np.zeros((3, self.model.nv))
        self._jacr = np.zeros((3, self.model.nv))
        self.shoulder = self._shoulder_position()
        self.reach = self._max_reach()

    # --- forward kinematics ------------------------------------------------------------------
    def _set(self, q: np.ndarray) -> None:
        self.data.qpos[self.layout.qpos_adr] = q
        mujoco.mj_kinematics(self.model, self.data)

    def fk(self, q: np.ndarray) -> Pose:
        """World pose of the gripper-centre frame at joint positions q (6,)."""
        q = self._checked_q(q)
        self._set(q)
        return self._site_pose()

    def _site_pose(self) -> Pose:
        sid = self.layout.site_id
        return Pose(self.data.site_xpos[sid].copy(), self.data.site_xmat[sid].reshape(3, 3).copy())

    def _checked_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise ValueError(f"joint positions must be 6 finite numbers, got shape {q.shape}")
        return q

    def _shoulder_position(self) -> np.ndarray:
        self._set(self.start_q)
        return self.data.xanchor[self.layout.joint_ids[1]].copy()

    def _max_reach(self) -> float:
        """Upper bound on the shoulder-to-site distance: the sum of the chain's link lengths."""
        self._set(self.start_q)
        points = [self.data.xanchor[j] for j in self.layout.joint_ids[1:]]
        points.append(self.data.site_xpos[self.layout.site_id])
        return float(sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(points)))

    # --- inverse kinematics ------------------------------------------------------------------
    def _errors(self, target: Pose, position_only: bool) -> np.ndarray:
        sid = self.layout.site_id
        e_pos = target.position - self.data.site_xpos[sid]
        if position_only:
            return e_pos
        e_rot = rotation_error_vector(target.rotation, self.data.site_xmat[sid].reshape(3, 3))
        return np.concatenate([e_pos, e_rot])

    def _jacobian(self, position_only: bool) -> np.ndarray:
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.layout.site_id)
        cols = self.layout.dof_adr
        if position_only:
            return self._jacp[:, cols]
        return np.vstack([self._jacp[:, cols], self._jacr[:, cols]])

    def _converged(self, err: np.ndarray) -> bool:
        s = self.settings
        if np.linalg.norm(err[:3]) > s.converge_position:
            return False
        return err.size == 3 or np.linalg.norm(err[3:]) <= s.converge_rotation

    def _solve_from(self, target: Pose, q0: np.ndarray, position_only: bool) -> np.ndarray:
        s = self.settings
        q = np.clip(q0, self.lower, self.upper)
        lam2 = s.damping**2
        for _ in range(s.max_iterations):
            self._set(q)
            err = self._errors(target, position_only)
            if self._converged(err):
                break
            jac = self._jacobian(position_only)
            dq = jac.T @ np.linalg.solve(jac @ jac.T + lam2 * np.eye(jac.shape[0]), err)
            biggest = np.max(np.abs(dq))
            if biggest > s.max_step:
                dq *= s.max_step / biggest
            q = self._into_limits(q + dq)
        self._set(q)
        return q

    def _nearest_turn(self, q: np.ndarray, guess: np.ndarray) -> np.ndarray:
        """q with each full-turn joint moved by whole turns to lie nearest `guess`."""
        turns = np.round((guess - q) / (2 * math.pi))
        moved = q + 2 * math.pi * turns
        inside = (moved >= self.lower) & (moved <= self.upper)
        return np.where(self.wraps & inside, moved, q)

    def _into_limits(self, q: np.ndarray) -> np.ndarray:
        wrapped = self.lower + np.mod(q - self.lower, 2 * math.pi)
        q = np.where(self.wraps & ((q < self.lower) | (q > self.upper)), wrapped, q)
        return np.clip(q, self.lower, self.upper)

    def _result(self, target: Pose, q: np.ndarray, position_only: bool) -> IKResult:
        self._set(q)
        err = self._errors(target, position_only=False)
        pos_err = float(np.linalg.norm(err[:3]))
        rot_err = float(np.linalg.norm(err[3:]))
        s = self.settings
        ok = pos_err <= s.position_tolerance and (position_only or rot_err <= s.rotation_tolerance)
        return IKResult(ok, q.copy(), pos_err, rot_err, "ok" if ok else "unreachable")

    def ik(
        self,
        target: Pose,
        q_init: np.ndarray | None = None,
        *,
        restarts: int | None = None,
        position_only: bool = False,
    ) -> IKResult:
        """Joint positions that put the gripper-centre frame at `target` (within limits).

        Tries q_init (default: the start pose) first, then `restarts` random configurations
        (seeded, so the answer is reproducible). With position_only the rotation is free.
        The result with the smallest error is returned; success means within 1 mm / 0.5 deg.
        """
        guess = self.start_q if q_init is None else self._checked_q(q_init)
        n_restarts = self.settings.restarts if restarts is None else int(restarts)
        if np.linalg.norm(target.position - self.shoulder) > self.reach:
            q = self._solve_from(target, guess, position_only)
            return self._result(target, q, position_only)
        rng = np.random.default_rng(self.settings.seed)
        heading = self._heading(target.position)
        best: IKResult | None = None
        for attempt in range(n_restarts + 1):
            q0 = guess if attempt == 0 else self._restart(rng, heading, attempt)
            q = self._nearest_turn(self._solve_from(target, q0, position_only), guess)
            result = self._result(target, q, position_only)
            if result.success:
                return self._unflipped(target, result, position_only)
            if best is None or _worse(best, result):
                best = result
        assert best is not None
        return best

    def _unflipped(self, target: Pose, result: IKResult, position_only: bool) -> IKResult:
        """The same gripper pose with the forearm roll within +-pi/2 when the wrist allows it.

        The wrist repeats itself: (roll, angle, rotate) and (roll -+ pi, -angle, rotate +- pi)
        give the same gripper frame. A flipped forearm (roll near +-pi) sits at the joint limit,
        where following a path soon needs a whole turn; the unflipped twin does not.
        """
        q = result.q
        if abs(q[3]) <= math.pi / 2:
            return result
        twin = q.copy()
        twin[3] = q[3] - math.copysign(math.pi, q[3])
        twin[4] = -q[4]
        twin[5] = (q[5] + 2 * math.pi) % (2 * math.pi) - math.pi
        if np.any(twin < self.lower) or np.any(twin > self.upper):
            return result
        other = self._result(target, twin, position_only)
        return other if other.success else result

    def _heading(self, position: np.ndarray) -> float:
        """Waist angle that points the arm at `position` (in the arm's base frame)."""
        base = self.layout.base_body_id
        self._set(self.start_q)
        local = self.data.xmat[base].reshape(3, 3).T @ (position - self.data.xpos[base])
        return math.atan2(local[1], local[0])

    def _restart(self, rng: np.random.Generator, heading: float, attempt: int) -> np.ndarray:
        """A random configuration; every other one faces the target (or directly away)."""
        q = rng.uniform(self.lower, self.upper)
        if attempt % 2 == 1:
            flip = math.pi if attempt % 4 == 3 else 0.0
            q[0] = heading + flip + rng.normal(0.0, 0.2)
            if flip:  # facing away: lean back over the shoulder
                q[1] = rng.uniform(self.lower[1], self.lower[1] + 0.6)
        return self._into_limits(q)

    def is_reachable(
        self,
        position: np.ndarray,
        rotation: np.ndarray | None = None,
        q_init: np.ndarray | None = None,
    ) -> bool:
        """Whether the gripper centre can be at `position` (with `rotation` if given).

        Cheap: a reach-sphere bound first, then IK with few restarts.
        """
        position = np.asarray(position, dtype=float)
        if np.linalg.norm(position - self.shoulder) > self.reach:
            return False
        target = Pose(position, np.eye(3) if rotation is None else rotation)
        result = self.ik(
            target,
            q_init,
            restarts=self.settings.reachable_restarts,
            position_only=rotation is None,
        )
        return result.success


def _worse(best: IKResult, candidate: IKResult) -> bool:
    """True when `candidate` is closer to the target than `best` (metres + radians * 0.1)."""
    score = lambda r: r.position_error + 0.1 * r.rotation_error  # noqa: E731
    return score(candidate) < score(best)


@cache
def arm_kinematics(arm: str) -> ArmKinematics:
    """A shared ArmKinematics per arm (not thread-safe: one private MjData each)."""
    return ArmKinematics(arm)


def fk(arm: str, q: np.ndarray) -> Pose:
    return arm_kinematics(arm).fk(q)


def gripper_poses(q: np.ndarray) -> dict[str, Pose]:
    """Both grippers' centre frames at the cell's 14 joint positions (the action layout)."""
    q = np.asarray(q, dtype=float).reshape(-1)
    if q.shape != (ACTION_SIZE,):
        raise ValueError(f"cell joint positions must be {ACTION_SIZE} numbers, got {q.shape}")
    return {arm: fk(arm, q[ARM_JOINTS[arm]]) for arm in ARMS}


def ik(arm: str, target: Pose, q_init: np.ndarray | None = None, **kwargs: object) -> IKResult:
    return arm_kinematics(arm).ik(target, q_init, **kwargs)  # type: ignore[arg-type]


def is_reachable(
    arm: str,
    position: np.ndarray,
    rotation: np.ndarray | None = None,
    q_init: np.ndarray | None = None,
) -> bool:
    """Whether `arm`'s gripper centre can reach `position` (and `rotation` if given)."""
    return arm_kinematics(arm).is_reachable(position, rotation, q_init)


def tilted_rotation(rotation: np.ndarray, tilt: float, direction: float) -> np.ndarray:
    """`rotation` turned by `tilt` about the horizontal axis that tips a downward gripper x
    axis toward the horizontal heading `direction` (radians about world z)."""
    axis = np.array([math.sin(direction), -math.cos(direction), 0.0])
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, axis, tilt)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3) @ rotation


def grasp_rotations(yaw: float, max_tilt: float, steps: int = 2, directions: int = 8):
    """Gripper rotations of grasps from above across an object at `yaw`: straight down, and
    tilted up to `max_tilt` toward `directions` headings; both finger orders (yaw, yaw + pi)."""
    for flip in (0.0, math.pi):
        down = top_down_rotation(yaw + flip)
        yield down
        for i in range(1, steps + 1):
            for j in range(directions):
                yield tilted_rotation(down, max_tilt * i / steps, 2 * math.pi * j / directions)


def can_grasp_from_above(arm: str, position: np.ndarray, yaw: float, max_tilt: float) -> bool:
    """Whether `arm` reaches some grasp from above (gripper within `max_tilt` of straight
    down) at `position` across an object lying at `yaw`."""
    return any(is_reachable(arm, position, r) for r in grasp_rotations(yaw, max_tilt))
