"""The arms' collision geometry: one FCL mesh per collision geom of each arm, posed by forward
kinematics of the MuJoCo model for a 14-number configuration."""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import mujoco
import numpy as np

from svip.action_layout import ACTION_SIZE, ARM_JOINTS, ARMS, GRIPPER
from svip.cell.cell_config import CellConfig, cell_config


@dataclass(frozen=True)
class LinkGeom:
    arm: str
    name: str
    geom_id: int
    body_id: int
    geometry: fcl.CollisionGeometry


# Built BVH meshes by content (vertices and faces): every planning call makes new collision
# worlds from a freshly built model, and building the arms' 40 meshes is most of that cost.
# A built BVHModel is never changed afterwards, so collision objects may share it.
_MESHES: dict[tuple[bytes, bytes], fcl.BVHModel] = {}


def _mesh_geometry(model: mujoco.MjModel, geom_id: int) -> fcl.CollisionGeometry:
    mesh = model.geom_dataid[geom_id]
    v0, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    f0, nf = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
    verts = np.asarray(model.mesh_vert[v0 : v0 + nv], dtype=np.float64)
    faces = np.asarray(model.mesh_face[f0 : f0 + nf], dtype=np.int64)
    key = (verts.tobytes(), faces.tobytes())
    if key not in _MESHES:
        bvh = fcl.BVHModel()
        bvh.beginModel(len(verts), len(faces))
        bvh.addSubModel(verts, faces)
        bvh.endModel()
        _MESHES[key] = bvh
    return _MESHES[key]


def _primitive_geometry(model: mujoco.MjModel, geom_id: int) -> fcl.CollisionGeometry:
    kind, size = model.geom_type[geom_id], model.geom_size[geom_id]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return fcl.Box(*(2 * size))
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return fcl.Cylinder(size[0], 2 * size[1])
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return fcl.Sphere(size[0])
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return fcl.Capsule(size[0], 2 * size[1])
    raise ValueError(f"geom {model.geom(geom_id).name}: unsupported type {kind}")


class RobotGeometry:
    """Poses the arms' collision geoms for a configuration in the action layout
    [left 6, left gripper 0..1, right 6, right gripper 0..1]."""

    def __init__(self, model: mujoco.MjModel, cfg: CellConfig | None = None) -> None:
        self.cfg = cfg or cell_config()
        self.model = model
        self.data = mujoco.MjData(model)
        self.links: list[LinkGeom] = []
        self._qpos_index: list[int] = []
        for arm in ARMS:
            prefix = self.cfg.arm_prefix[arm] + "/"
            for g in range(model.ngeom):
                name = model.geom(g).name
                if not name.startswith(prefix) or model.geom_contype[g] == 0:
                    continue
                make = (
                    _mesh_geometry
                    if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
                    else _primitive_geometry
                )
                self.links.append(LinkGeom(arm, name, g, int(model.geom_bodyid[g]), make(model, g)))
            joints = [self.cfg.joint_name(arm, j) for j in self.cfg.arm_joints]
            joints += [self.cfg.joint_name(arm, j) for j in self.cfg.finger_joints]
            self._qpos_index += [int(model.jnt_qposadr[model.joint(j).id]) for j in joints]
        self.objects = [fcl.CollisionObject(link.geometry, fcl.Transform()) for link in self.links]

    def finger_positions(self, gripper: float) -> tuple[float, float]:
        g = float(np.clip(gripper, 0.0, 1.0))
        left = self.cfg.gripper_closed + g * (self.cfg.gripper_open - self.cfg.gripper_closed)
        return left, -left

    def set_configuration(self, q: np.ndarray) -> None:
        """Pose every link for q (14 numbers); the objects of self.objects are updated."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (ACTION_SIZE,) or not np.all(np.isfinite(q)):
            raise ValueError(
                f"configuration: expected {ACTION_SIZE} finite numbers, got shape {q.shape}"
            )
        values = [  # the order of _qpos_index: each arm's joints, then its two fingers
            v
            for arm in ARMS
            for v in (*q[ARM_JOINTS[arm]], *self.finger_positions(q[GRIPPER[arm]]))
        ]
        self.data.qpos[self._qpos_index] = values
        mujoco.mj_kinematics(self.model, self.data)
        for link, obj in zip(self.links, self.objects, strict=True):
            rot = self.data.geom_xmat[link.geom_id].reshape(3, 3)
            obj.setTransform(fcl.Transform(rot, self.data.geom_xpos[link.geom_id]))

    def body_pose(self, body: str) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of a body for the last configuration set."""
        b = self.model.body(body).id
        return self.data.xpos[b].copy(), self.data.xmat[b].reshape(3, 3).copy()
