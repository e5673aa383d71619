"""Collision queries for the two arms against the table, the perceived objects and each other."""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import mujoco
import numpy as np

from svip.cell.cell_config import ARMS, CellConfig
from svip.collision.robot import RobotGeometry
from svip.collision.shapes import Shape


@dataclass
class _Attachment:
    name: str
    geometry: fcl.CollisionGeometry
    offset_position: np.ndarray  # object pose in the gripper body's frame
    offset_rotation: np.ndarray
    obj: fcl.CollisionObject
    up: np.ndarray  # the object's axis that pointed up when it was attached (object frame)


def _table_box(model: mujoco.MjModel) -> fcl.CollisionObject:
    """The table as a box whose top face is the table top (z = 0 in world)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    g = model.geom("table").id
    mesh = model.geom_dataid[g]
    verts = model.mesh_vert[
        model.mesh_vertadr[mesh] : model.mesh_vertadr[mesh] + model.mesh_vertnum[mesh]
    ]
    world = verts @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
    lo, hi = world.min(axis=0), world.max(axis=0)
    centre, size = (lo + hi) / 2, hi - lo
    return fcl.CollisionObject(fcl.Box(*size), fcl.Transform(np.eye(3), centre))


def _manager(objects: list[fcl.CollisionObject]) -> fcl.DynamicAABBTreeCollisionManager:
    manager = fcl.DynamicAABBTreeCollisionManager()
    if objects:
        manager.registerObjects(objects)
    manager.setup()
    return manager


def _collide(a: fcl.DynamicAABBTreeCollisionManager, b) -> bool:
    data = fcl.CollisionData()
    a.collide(b, data, fcl.defaultCollisionCallback)
    return bool(data.result.is_collision)


class CollisionWorld:
    """The arms (real meshes), the table, named obstacles and objects held by a gripper.

    Configurations use the action layout (14 numbers). `padding` inflates obstacles.
    """

    def __init__(self, model: mujoco.MjModel, cfg: CellConfig | None = None, padding: float = 0.0):
        self.robot = RobotGeometry(model, cfg)
        self.cfg = self.robot.cfg
        self.padding = padding
        self.table = _table_box(model)
        self.obstacles: dict[str, Shape] = {}
        self._obstacle_objects: dict[str, fcl.CollisionObject] = {}
        self.attachments: dict[str, _Attachment] = {}
        self._arm_objects = {
            arm: [
                o
                for o, link in zip(self.robot.objects, self.robot.links, strict=True)
                if link.arm == arm
            ]
            for arm in ARMS
        }
        self._arm_managers = {arm: _manager(objs) for arm, objs in self._arm_objects.items()}

    # -- scene ------------------------------------------------------------------------------
    def set_obstacle(self, name: str, shape: Shape) -> None:
        self.obstacles[name] = shape
        self._obstacle_objects[name] = shape.collision_object(self.padding)

    def remove_obstacle(self, name: str) -> None:
        self.obstacles.pop(name, None)
        self._obstacle_objects.pop(name, None)

    def attach(self, arm: str, name: str, q: np.ndarray) -> None:
        """Attach obstacle `name` to `arm`'s gripper at its current relative pose for q; it then
        moves with the gripper and no longer counts as an obstacle."""
        shape = self.obstacles[name]
        self.robot.set_configuration(q)
        body_pos, body_rot = self.robot.body_pose(self.cfg.gripper_body(arm))
        offset_rot = body_rot.T @ shape.rotation
        offset_pos = body_rot.T @ (shape.position - body_pos)
        geometry = shape.geometry(self.padding)
        obj = fcl.CollisionObject(geometry, fcl.Transform())
        up = shape.rotation.T @ np.array([0.0, 0.0, 1.0])
        self.attachments[arm] = _Attachment(name, geometry, offset_pos, offset_rot, obj, up)
        self.remove_obstacle(name)

    def detach(self, arm: str) -> None:
        self.attachments.pop(arm, None)

    # -- queries ----------------------------------------------------------------------------
    def held_tilt(self, arm: str, q: np.ndarray) -> float:
        """Angle (rad) by which what `arm` holds is tilted at q from its attitude when it was
        attached (the axis that pointed up then, against world up); 0 when it holds nothing."""
        att = self.attachments.get(arm)
        if att is None:
            return 0.0
        self.robot.set_configuration(q)
        _, rot = self.robot.body_pose(self.cfg.gripper_body(arm))
        up = rot @ att.offset_rotation @ att.up
        return float(np.arccos(np.clip(up[2], -1.0, 1.0)))

    def _pose(self, q: np.ndarray) -> None:
        self.robot.set_configuration(q)
        for arm in ARMS:
            self._arm_managers[arm].update()
            att = self.attachments.get(arm)
            if att is not None:
                pos, rot = self.robot.body_pose(self.cfg.gripper_body(arm))
                att.obj.setTransform(
                    fcl.Transform(rot @ att.offset_rotation, pos + rot @ att.offset_position)
                )

    def in_collision(self, q: np.ndarray, ignore: tuple[str, ...] = ()) -> bool:
        """True when the arms at q touch the table, an obstacle not in `ignore`, or each other;
        held objects are checked too ("table" in `ignore` lets a held object touch the table)."""
        self._pose(q)
        world = [self.table] + [o for n, o in self._obstacle_objects.items() if n not in ignore]
        world_manager = _manager(world)
        for arm in ARMS:
            if _collide(self._arm_managers[arm], world_manager):
                return True
        if _collide(self._arm_managers["left"], self._arm_managers["right"]):
            return True
        held_world = [o for o in world if o is not self.table or "table" not in ignore]
        return self._held_touch(held_world)

    def arms_touch(self, q: np.ndarray) -> bool:
        """Whether the two arms at q, or what they hold, touch each other."""
        if self.links_touch(q):
            return True
        return self._held_touch([])

    def links_touch(self, q: np.ndarray) -> bool:
        """Whether the two arms' own links at q touch each other (what they hold left out)."""
        self._pose(q)
        return _collide(self._arm_managers["left"], self._arm_managers["right"])

    def _held_touch(self, world: list[fcl.CollisionObject]) -> bool:
        """Whether a held object (as last posed) touches `world`, the other arm or what the
        other arm holds."""
        for arm, att in self.attachments.items():
            other = "right" if arm == "left" else "left"
            targets = world + self._arm_objects[other]
            targets += [a.obj for a2, a in self.attachments.items() if a2 != arm]
            if _collide(_manager([att.obj]), _manager(targets)):
                return True
        return False

    def clear_of(self, q: np.ndarray, name: str, clearance: float, arm: str) -> bool:
        """Whether `arm` at q (with what it holds) keeps `clearance` from obstacle `name`:
        no contact with the obstacle grown by it (a collision query, far cheaper than a mesh
        distance; grown boxes keep their corners, so it errs towards 'not clear')."""
        if name not in self.obstacles:
            raise ValueError(f"unknown obstacle {name!r}; known: {sorted(self.obstacles)}")
        probe = _manager([self.obstacles[name].collision_object(self.padding + clearance)])
        self._pose(q)
        if _collide(self._arm_managers[arm], probe):
            return False
        held = self.attachments.get(arm)
        return held is None or not _collide(_manager([held.obj]), probe)

    def distance(self, q: np.ndarray, name: str) -> float:
        """Closest distance (m) between the arms at q (held objects included) and obstacle
        `name`; 0 when they touch or overlap."""
        if name not in self._obstacle_objects:
            raise ValueError(f"unknown obstacle {name!r}; known: {sorted(self._obstacle_objects)}")
        self._pose(q)
        target = self._obstacle_objects[name]
        best = np.inf
        movers = self.robot.objects + [a.obj for a in self.attachments.values()]
        request = fcl.DistanceRequest()
        for obj in movers:
            result = fcl.DistanceResult()
            d = fcl.distance(obj, target, request, result)
            best = min(best, d if d > 1e-9 else 0.0)  # FCL gives <= 0 (or ~1e-320) on overlap
            if best == 0.0:
                break
        return float(best)
