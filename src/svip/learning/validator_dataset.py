"""The collision-prediction data set of the feasibility validator (paper Section III-C):
rows (q, p, nu, delta) where q is a skill's start configuration as the planner queries it (the
q generator's q_pre, the start of T_mid, where the arms meet holding the skill's objects), p
and nu an obstacle's position and shape feature, and delta the closest distance between the
robot (arms' meshes and the objects they hold) and the obstacle over the whole skill, by
python-fcl on svip.collision.CollisionWorld.

The skill's trajectory from a start the demonstrations never had: the recorded joints of the
demonstration whose start is nearest (in joint space, each joint scaled by the demonstrations'
spread) from that start to the episode's end, each arm joint shifted by the same offset, start
minus the demonstration's start (`moved_to`); the grippers and what they hold as recorded (the
held objects ride on their grippers, attached where the recording measured them). The rule and
its reason: the policy, started near a demonstration's start, reproduces that demonstration's
motion from where it stands (it was trained on these motions and commands joint positions),
and the q generator's starts lie close to demonstrated ones (100 samples of the shipped one
against the 50 demonstrations: offset norm over the 12 joints median 0.0017 rad, at most 0.0097;
each gripper moved by 0.3 mm median, 1.4 mm at most), where shifting the joints moves each
arm's path as a whole; the nearest demonstration keeps the offset, and so the error of this
model of the motion, smallest.

delta for a trajectory is min_t world.distance(q_t, obstacle) over every `stride`-th step (and
the last one). It is computed exactly but faster than calling world.distance at every step:
each mover (arm link or held object) has a bounding sphere, so |c_m(t) - c_obs| - r_m - r_obs
is a lower bound of its distance at step t; pairs are visited by increasing bound and the
search stops when the bound reaches the best distance found (branch and bound).

Obstacles: a share of them is placed beside the robot's path (within `near_radius` in the table
plane of a point the arms or held objects pass), the rest anywhere in the table area, so that
delta is well covered on both sides of the planner's safety margin.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import fcl
import mujoco
import numpy as np
from tqdm import tqdm

from svip.action_layout import ACTION_SIZE, ARM_JOINT_COUNT, ARM_JOINT_INDICES
from svip.collision import CollisionWorld, Shape
from svip.learning.training import progress_enabled

# sample_obstacle(rng, near): near (K, 3) are points the robot passes during the skill
ObstacleSource = Callable[[np.random.Generator, np.ndarray], Shape]


@dataclass(frozen=True)
class HeldObject:
    """An object held by `arm` during the skill, as a shape at the trajectory's first pose."""

    arm: str
    shape: Shape


@dataclass(frozen=True)
class SkillTrajectory:
    """The joint configurations (T, 14) of one execution of the bimanual skill; q[0] is the
    start configuration the validator is asked about. The held shapes were measured with the
    robot at `held_q` (default q[0]) and are attached to their grippers there."""

    q: np.ndarray
    held: tuple[HeldObject, ...] = ()
    held_q: np.ndarray | None = None

    def __post_init__(self) -> None:
        q = np.asarray(self.q, dtype=np.float64)
        if q.ndim != 2 or q.shape[0] < 1 or q.shape[1] != ACTION_SIZE:
            raise ValueError(f"skill trajectory must be (T >= 1, {ACTION_SIZE}), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError("skill trajectory contains NaN or inf")
        held_q = q[0] if self.held_q is None else np.asarray(self.held_q, dtype=np.float64)
        if held_q.shape != (ACTION_SIZE,) or not np.all(np.isfinite(held_q)):
            raise ValueError(f"held_q must be {ACTION_SIZE} finite numbers, got {held_q.shape}")
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "held_q", held_q)

    def moved_to(self, start: np.ndarray) -> SkillTrajectory:
        """This trajectory moved to start at `start` (12 arm joints, left 6 then right 6):
        every arm joint shifted by start - q[0]; grippers and held objects as recorded."""
        start = np.asarray(start, dtype=np.float64).reshape(-1)
        if start.shape != (ARM_JOINT_COUNT,) or not np.all(np.isfinite(start)):
            raise ValueError(
                f"a skill start must be {ARM_JOINT_COUNT} finite arm joints, got {start.shape}"
            )
        offset = np.zeros(ACTION_SIZE)
        offset[ARM_JOINT_INDICES] = start - self.q[0, ARM_JOINT_INDICES]
        return SkillTrajectory(self.q + offset, self.held, self.held_q)


def nearest_trajectories(starts: np.ndarray, trajectories: Sequence[SkillTrajectory]) -> np.ndarray:
    """For each start (N, 12), the index of the trajectory whose start is nearest, each joint
    scaled by the spread of the trajectories' starts."""
    starts = np.atleast_2d(np.asarray(starts, dtype=np.float64))
    if starts.shape[1] != ARM_JOINT_COUNT:
        raise ValueError(f"skill starts must be (N, {ARM_JOINT_COUNT}), got {starts.shape}")
    if not trajectories:
        raise ValueError("no skill trajectories given")
    own = np.stack([t.q[0, ARM_JOINT_INDICES] for t in trajectories])
    scale = own.std(0) if len(own) > 1 else np.ones(ARM_JOINT_COUNT)
    scale = np.where(scale < 1e-6, 1.0, scale)
    gaps = np.linalg.norm((starts[:, None, :] - own[None]) / scale, axis=-1)
    return np.argmin(gaps, axis=1)


def moved_trajectories(
    starts: np.ndarray, trajectories: Sequence[SkillTrajectory]
) -> list[SkillTrajectory]:
    """Each start's skill trajectory: the nearest demonstrated one moved to it."""
    nearest = nearest_trajectories(starts, trajectories)
    return [
        trajectories[i].moved_to(s) for s, i in zip(np.atleast_2d(starts), nearest, strict=True)
    ]


@dataclass(frozen=True)
class ObstacleSamplerConfig:
    """Obstacles standing on the table (z = half height): `near_fraction` of them within
    `near_radius` in the table plane of a point the robot passes (the caller gives these
    points), the others (and all when no points are given) uniformly in an xy rectangle.
    Kinds: `pole` (an upright cylinder the size of the unsafe setup's pole as perception fits
    it), `cylinder` and `box` (the other objects' shapes and more)."""

    kinds: tuple[str, ...] = ("cylinder", "box")
    x: tuple[float, float] = (-0.25, 0.25)
    y: tuple[float, float] = (0.3, 0.75)
    pole_radius: tuple[float, float] = (0.02, 0.03)
    pole_half_height: tuple[float, float] = (0.14, 0.17)
    cylinder_radius: tuple[float, float] = (0.01, 0.03)
    cylinder_half_height: tuple[float, float] = (0.05, 0.2)
    box_half_xy: tuple[float, float] = (0.01, 0.05)
    box_half_z: tuple[float, float] = (0.02, 0.15)
    near_fraction: float = 0.0
    near_radius: float = 0.1

    def __post_init__(self) -> None:
        bad = set(self.kinds) - set(OBSTACLE_KINDS)
        if not self.kinds or bad:
            raise ValueError(
                f"obstacle kinds must be among {', '.join(OBSTACLE_KINDS)}; got {self.kinds}"
            )
        if not 0.0 <= self.near_fraction <= 1.0:
            raise ValueError(f"near_fraction must be in [0, 1], got {self.near_fraction}")
        if not self.near_radius > 0.0:
            raise ValueError(f"near_radius must be positive, got {self.near_radius}")

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> ObstacleSamplerConfig:
        out: dict[str, Any] = {}
        for key, value in raw.items():
            if key not in cls.__dataclass_fields__:
                raise ValueError(f"obstacle sampler config: unknown key {key!r}")
            if key == "kinds":
                out[key] = tuple(str(v) for v in value)
            elif key in ("near_fraction", "near_radius"):
                out[key] = float(value)
            else:
                lo, hi = (float(v) for v in value)
                if lo > hi:
                    raise ValueError(f"obstacle sampler config {key}: lower bound above upper")
                out[key] = (lo, hi)
        return cls(**out)


OBSTACLE_KINDS = ("pole", "cylinder", "box")


class ObstacleSampler:
    """Draws upright cylinders (poles) and yawed boxes on the table."""

    def __init__(self, config: ObstacleSamplerConfig | None = None) -> None:
        self.config = config or ObstacleSamplerConfig()

    def __call__(self, rng: np.random.Generator, near: np.ndarray | None = None) -> Shape:
        """One obstacle; `near` (K, 3): points the robot passes, for the near share."""
        c = self.config
        kind = c.kinds[int(rng.integers(len(c.kinds)))]
        if near is not None:  # only points over the table area the obstacles stand on
            near = np.asarray(near).reshape(-1, 3)
            inside = (near[:, 0] >= c.x[0]) & (near[:, 0] <= c.x[1])
            near = near[inside & (near[:, 1] >= c.y[0]) & (near[:, 1] <= c.y[1])]
        if (
            c.near_fraction > 0
            and near is not None
            and len(near)
            and rng.uniform() < c.near_fraction
        ):
            anchor = near[int(rng.integers(len(near)))]
            angle, r = rng.uniform(-np.pi, np.pi), c.near_radius * np.sqrt(rng.uniform())
            x, y = anchor[0] + r * np.cos(angle), anchor[1] + r * np.sin(angle)
        else:
            x, y = rng.uniform(*c.x), rng.uniform(*c.y)
        if kind in ("pole", "cylinder"):
            radii, heights = (
                (c.pole_radius, c.pole_half_height)
                if kind == "pole"
                else (c.cylinder_radius, c.cylinder_half_height)
            )
            r, h = rng.uniform(*radii), rng.uniform(*heights)
            return Shape("cylinder", (r, h), np.array([x, y, h]), np.eye(3))
        hx, hy = rng.uniform(*c.box_half_xy, size=2)
        hz = rng.uniform(*c.box_half_z)
        yaw = rng.uniform(-np.pi, np.pi)
        rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        return Shape("box", (hx, hy, hz), np.array([x, y, hz]), rot)


def geometry_radius(geometry: fcl.CollisionGeometry) -> float:
    """Radius of a sphere about the geometry's origin that contains a centred primitive."""
    if isinstance(geometry, fcl.Box):
        return float(np.linalg.norm(np.asarray(geometry.side)) / 2)
    if isinstance(geometry, fcl.Cylinder):
        return float(np.hypot(geometry.radius, geometry.lz / 2))
    if isinstance(geometry, fcl.Sphere):
        return float(geometry.radius)
    if isinstance(geometry, fcl.Capsule):
        return float(geometry.radius + geometry.lz / 2)
    raise ValueError(f"no bounding radius for {type(geometry).__name__}")


def shape_radius(shape: Shape, padding: float = 0.0) -> float:
    return geometry_radius(shape.geometry(padding))


def _link_radius(model: mujoco.MjModel, geom_id: int) -> float:
    if model.geom_type[geom_id] == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = model.geom_dataid[geom_id]
        v0, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        return float(np.linalg.norm(model.mesh_vert[v0 : v0 + nv], axis=1).max())
    return float(model.geom_rbound[geom_id])


@dataclass
class _Movers:
    """Every mover's pose at each kept step: rotations (S, M, 3, 3), centres (S, M, 3)."""

    geometries: list[fcl.CollisionGeometry]
    radii: np.ndarray  # (M,)
    rotations: np.ndarray
    centres: np.ndarray
    objects: list[fcl.CollisionObject] = field(default_factory=list)


class SweptDistance:
    """min over a trajectory's steps of the robot-obstacle distance of a CollisionWorld (same
    value as min_t world.distance(q_t, obstacle); held objects from world.attachments)."""

    def __init__(self, world: CollisionWorld) -> None:
        self.world = world
        model = world.robot.model
        self._link_radii = [_link_radius(model, link.geom_id) for link in world.robot.links]

    def prepare(self, q: np.ndarray, stride: int = 1) -> _Movers:
        steps = kept_steps(len(q), stride)
        robot, world = self.world.robot, self.world
        atts = list(world.attachments.items())
        geoms = [link.geometry for link in robot.links] + [a.geometry for _, a in atts]
        radii = np.array(self._link_radii + [geometry_radius(a.geometry) for _, a in atts])
        rots = np.empty((len(steps), len(geoms), 3, 3))
        centres = np.empty((len(steps), len(geoms), 3))
        for s, t in enumerate(steps):
            robot.set_configuration(q[t])
            for m, link in enumerate(robot.links):
                rots[s, m] = robot.data.geom_xmat[link.geom_id].reshape(3, 3)
                centres[s, m] = robot.data.geom_xpos[link.geom_id]
            for j, (arm, att) in enumerate(atts):
                pos, rot = robot.body_pose(world.cfg.gripper_body(arm))
                rots[s, len(robot.links) + j] = rot @ att.offset_rotation
                centres[s, len(robot.links) + j] = pos + rot @ att.offset_position
        objects = [fcl.CollisionObject(g, fcl.Transform()) for g in geoms]
        return _Movers(geoms, radii, rots, centres, objects)

    def distance(self, movers: _Movers, shape: Shape) -> float:
        target = shape.collision_object(self.world.padding)
        r_obs = shape_radius(shape, self.world.padding)
        gaps = np.linalg.norm(movers.centres - shape.position, axis=-1) - movers.radii - r_obs
        order = np.argsort(gaps, axis=None)
        flat = gaps.reshape(-1)
        n_movers = movers.radii.shape[0]
        best = np.inf
        request = fcl.DistanceRequest()
        for idx in order:
            if flat[idx] >= best:
                break
            s, m = divmod(int(idx), n_movers)
            obj = movers.objects[m]
            obj.setTransform(fcl.Transform(movers.rotations[s, m], movers.centres[s, m]))
            d = fcl.distance(obj, target, request, fcl.DistanceResult())
            best = min(best, d if d > 1e-9 else 0.0)
            if best == 0.0:
                break
        return float(best)


def kept_steps(length: int, stride: int) -> list[int]:
    """Every stride-th step of a trajectory, always with the last one."""
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    steps = list(range(0, length, stride))
    if steps[-1] != length - 1:
        steps.append(length - 1)
    return steps


@dataclass
class ValidatorDataset:
    q: np.ndarray  # (N, 14) start configurations
    positions: np.ndarray  # (N, 3)
    features: np.ndarray  # (N, 5)
    delta: np.ndarray  # (N,) metres
    trajectory: np.ndarray  # (N,) index of the skill trajectory of each row
    build_seconds: float = 0.0

    def __len__(self) -> int:
        return len(self.delta)

    def inputs(self, q_dim: int = ACTION_SIZE) -> np.ndarray:
        """Rows [q, p, nu]; q_dim 12 keeps the six joints of each arm."""
        q = self.q if q_dim == ACTION_SIZE else self.q[:, ARM_JOINT_INDICES]
        return np.concatenate([q, self.positions, self.features], axis=1)

    def subset(self, mask: np.ndarray) -> ValidatorDataset:
        return ValidatorDataset(
            self.q[mask], self.positions[mask], self.features[mask], self.delta[mask],
            self.trajectory[mask], self.build_seconds,
        )  # fmt: skip

    def split_by_trajectory(
        self, held_out_fraction: float, seed: int = 0
    ) -> tuple[ValidatorDataset, ValidatorDataset]:
        """Train / held-out split by whole trajectories (no start configuration in both)."""
        ids = np.unique(self.trajectory)
        rng = np.random.default_rng(seed)
        n_out = max(1, round(held_out_fraction * len(ids)))
        if n_out >= len(ids):
            raise ValueError(f"cannot hold out {n_out} of {len(ids)} trajectories")
        out = rng.choice(ids, size=n_out, replace=False)
        mask = np.isin(self.trajectory, out)
        return self.subset(~mask), self.subset(mask)


def _attach_held(world: CollisionWorld, traj: SkillTrajectory) -> None:
    for arm in list(world.attachments):
        world.detach(arm)
    for held in traj.held:
        name = f"held/{held.arm}"
        world.set_obstacle(name, held.shape)
        world.attach(held.arm, name, traj.held_q)


def build_validator_dataset(
    world: CollisionWorld,
    trajectories: Sequence[SkillTrajectory],
    sample_obstacle: ObstacleSource,
    obstacles_per_trajectory: int,
    stride: int = 5,
    seed: int = 0,
    progress: bool | None = None,
) -> ValidatorDataset:
    """obstacles_per_trajectory sampled obstacles for each trajectory (given the centres of its
    movers at every kept step, for obstacles beside its path), each with its delta.
    The world's other obstacles are left as they are (they do not enter delta); held objects
    are attached per trajectory and detached at the end."""
    if not trajectories:
        raise ValueError("no skill trajectories given")
    if obstacles_per_trajectory < 1:
        raise ValueError("obstacles_per_trajectory must be >= 1")
    rng = np.random.default_rng(seed)
    swept = SweptDistance(world)
    rows: list[tuple[np.ndarray, Shape, float, int]] = []
    start = time.perf_counter()
    show = progress_enabled() if progress is None else progress
    total = len(trajectories) * obstacles_per_trajectory
    with tqdm(total=total, desc="validator data", disable=not show) as bar:
        for i, traj in enumerate(trajectories):
            _attach_held(world, traj)
            movers = swept.prepare(traj.q, stride)
            near = movers.centres.reshape(-1, 3)
            for _ in range(obstacles_per_trajectory):
                shape = sample_obstacle(rng, near)
                rows.append((traj.q[0], shape, swept.distance(movers, shape), i))
                bar.update(1)
    for arm in list(world.attachments):
        world.detach(arm)
    return ValidatorDataset(
        q=np.stack([r[0] for r in rows]),
        positions=np.stack([r[1].position for r in rows]),
        features=np.stack([r[1].feature for r in rows]),
        delta=np.array([r[2] for r in rows]),
        trajectory=np.array([r[3] for r in rows]),
        build_seconds=time.perf_counter() - start,
    )
