"""The collision-prediction data set of the feasibility validator (paper Section III-C):
rows (q, p, nu, delta) where q is a skill's start configuration, p and nu an obstacle's
position and shape feature, and delta the closest distance between the robot (arms' meshes
and the objects they hold) and the obstacle over the skill's trajectory, by python-fcl on
svip.collision.CollisionWorld.

delta for a trajectory is min_t world.distance(q_t, obstacle) over every `stride`-th step (and
the last one). It is computed exactly but faster than calling world.distance at every step:
each mover (arm link or held object) has a bounding sphere, so |c_m(t) - c_obs| - r_m - r_obs
is a lower bound of its distance at step t; pairs are visited by increasing bound and the
search stops when the bound reaches the best distance found (branch and bound).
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

from svip.collision import CollisionWorld, Shape
from svip.learning.training import progress_enabled

ObstacleSource = Callable[[np.random.Generator], Shape]


@dataclass(frozen=True)
class HeldObject:
    """An object held by `arm` during the skill, as a shape at the trajectory's first pose."""

    arm: str
    shape: Shape


@dataclass(frozen=True)
class SkillTrajectory:
    """The joint configurations (T, 14) of one execution of the bimanual segment; q[0] is the
    start configuration the validator is asked about."""

    q: np.ndarray
    held: tuple[HeldObject, ...] = ()

    def __post_init__(self) -> None:
        q = np.asarray(self.q, dtype=np.float64)
        if q.ndim != 2 or q.shape[0] < 1 or q.shape[1] != 14:
            raise ValueError(f"skill trajectory must be (T >= 1, 14), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError("skill trajectory contains NaN or inf")
        object.__setattr__(self, "q", q)


@dataclass(frozen=True)
class ObstacleSamplerConfig:
    """Obstacles standing on the table (z = half height), uniformly in an xy rectangle."""

    kinds: tuple[str, ...] = ("cylinder", "box")
    x: tuple[float, float] = (-0.25, 0.25)
    y: tuple[float, float] = (0.3, 0.75)
    cylinder_radius: tuple[float, float] = (0.01, 0.03)
    cylinder_half_height: tuple[float, float] = (0.05, 0.2)
    box_half_xy: tuple[float, float] = (0.01, 0.05)
    box_half_z: tuple[float, float] = (0.02, 0.15)

    def __post_init__(self) -> None:
        bad = set(self.kinds) - {"cylinder", "box"}
        if not self.kinds or bad:
            raise ValueError(f"obstacle kinds must be among cylinder, box; got {self.kinds}")

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> ObstacleSamplerConfig:
        out: dict[str, Any] = {}
        for key, value in raw.items():
            if key not in cls.__dataclass_fields__:
                raise ValueError(f"obstacle sampler config: unknown key {key!r}")
            if key == "kinds":
                out[key] = tuple(str(v) for v in value)
            else:
                lo, hi = (float(v) for v in value)
                if lo > hi:
                    raise ValueError(f"obstacle sampler config {key}: lower bound above upper")
                out[key] = (lo, hi)
        return cls(**out)


class ObstacleSampler:
    """Draws upright cylinders (poles) and yawed boxes on the table."""

    def __init__(self, config: ObstacleSamplerConfig | None = None) -> None:
        self.config = config or ObstacleSamplerConfig()

    def __call__(self, rng: np.random.Generator) -> Shape:
        c = self.config
        kind = c.kinds[int(rng.integers(len(c.kinds)))]
        x, y = rng.uniform(*c.x), rng.uniform(*c.y)
        if kind == "cylinder":
            r, h = rng.uniform(*c.cylinder_radius), rng.uniform(*c.cylinder_half_height)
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

    def inputs(self, q_dim: int = 14) -> np.ndarray:
        """Rows [q, p, nu]; q_dim 12 keeps the six joints of each arm."""
        q = self.q if q_dim == 14 else np.concatenate([self.q[:, 0:6], self.q[:, 7:13]], axis=1)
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
        world.attach(held.arm, name, traj.q[0])


def build_validator_dataset(
    world: CollisionWorld,
    trajectories: Sequence[SkillTrajectory],
    sample_obstacle: ObstacleSource,
    obstacles_per_trajectory: int,
    stride: int = 5,
    seed: int = 0,
    progress: bool | None = None,
) -> ValidatorDataset:
    """obstacles_per_trajectory sampled obstacles for each trajectory, each with its delta.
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
            for _ in range(obstacles_per_trajectory):
                shape = sample_obstacle(rng)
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
