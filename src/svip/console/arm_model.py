"""The arms as the cell's meshes, posed by forward kinematics of the 14-number joint layout.

Each link of each vx300s arm is one mesh in its body's frame (the MJCF's mesh geoms of that
body, placed by their geom poses); `link_poses(q)` gives every link's world pose for joint
positions q (svip.action_layout: six joints and a gripper 0..1 per arm). The fingers follow
the gripper value as the cell's finger actuators do (cell.yaml gripper closed..open, the
right finger mirrored). The table top is a static mesh of the same model."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from svip.action_layout import ACTION_SIZE, ARM_JOINTS, ARMS, GRIPPER
from svip.cell.cell_config import cell_config
from svip.cell.layout import arm_layout
from svip.cell.scene import build_model


@dataclass(frozen=True)
class LinkMesh:
    """One rigid part: triangles (vertices (N, 3) float32 m, faces (M, 3) uint32) in the part's
    own frame, and its colour (RGB 0..255)."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    colour: tuple[int, int, int]


def _geom_mesh(model: mujoco.MjModel, geom: int) -> tuple[np.ndarray, np.ndarray]:
    """A mesh geom's triangles in its body's frame."""
    mesh = int(model.geom_dataid[geom])
    v0, nv = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
    f0, nf = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, model.geom_quat[geom])
    vertices = model.mesh_vert[v0 : v0 + nv] @ rotation.reshape(3, 3).T + model.geom_pos[geom]
    return vertices.astype(np.float32), model.mesh_face[f0 : f0 + nf].astype(np.uint32)


def _colour(rgba: np.ndarray) -> tuple[int, int, int]:
    r, g, b = (round(255 * float(c)) for c in rgba[:3])
    return (r, g, b)


class ArmModel:
    """Offers the arms' link meshes (`links`), the table's (`table`), and the world pose of
    every link at a joint configuration (`link_poses`), from the cell's MJCF."""

    def __init__(self) -> None:
        self.model = build_model()
        self.data = mujoco.MjData(self.model)
        cfg = cell_config()
        self.layouts = {arm: arm_layout(self.model, cfg, arm) for arm in ARMS}
        self.gripper_closed, self.gripper_open = cfg.gripper_closed, cfg.gripper_open
        prefixes = tuple(cfg.arm_prefix[arm] for arm in ARMS)
        parts: dict[int, list[tuple[np.ndarray, np.ndarray, tuple[int, int, int]]]] = {}
        table = None
        for geom in range(self.model.ngeom):
            if self.model.geom_type[geom] != mujoco.mjtGeom.mjGEOM_MESH:
                continue
            body = int(self.model.geom_bodyid[geom])
            name = self.model.body(body).name
            if name.split("/")[0] in prefixes:
                parts.setdefault(body, []).append(
                    (*_geom_mesh(self.model, geom), _colour(self.model.geom_rgba[geom]))
                )
            elif self.model.geom(geom).name == cfg.contacts.table:
                table = self._world_mesh(geom)
        self.link_bodies = tuple(sorted(parts))
        self.links = tuple(self._merged(self.model.body(b).name, parts[b]) for b in parts)
        self.table = table

    def _world_mesh(self, geom: int) -> LinkMesh:
        """A fixed geom's triangles in the world frame (its body does not move)."""
        mujoco.mj_kinematics(self.model, self.data)
        mesh = int(self.model.geom_dataid[geom])
        v0, nv = int(self.model.mesh_vertadr[mesh]), int(self.model.mesh_vertnum[mesh])
        f0, nf = int(self.model.mesh_faceadr[mesh]), int(self.model.mesh_facenum[mesh])
        rotation = self.data.geom_xmat[geom].reshape(3, 3)
        vertices = self.model.mesh_vert[v0 : v0 + nv] @ rotation.T + self.data.geom_xpos[geom]
        faces = self.model.mesh_face[f0 : f0 + nf].astype(np.uint32)
        colour = _colour(self.model.geom_rgba[geom])
        return LinkMesh(self.model.geom(geom).name, vertices.astype(np.float32), faces, colour)

    @staticmethod
    def _merged(name: str, pieces: list) -> LinkMesh:
        vertices, faces, offset = [], [], 0
        for v, f, _ in pieces:
            vertices.append(v)
            faces.append(f + offset)
            offset += len(v)
        return LinkMesh(name, np.vstack(vertices), np.vstack(faces), pieces[0][2])

    def finger_position(self, gripper: float) -> float:
        """The left finger joint's position for a gripper value 0 (closed) .. 1 (open)."""
        g = float(np.clip(gripper, 0.0, 1.0))
        return self.gripper_closed + g * (self.gripper_open - self.gripper_closed)

    def link_poses(self, q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Link name -> (position (3,), quaternion w, x, y, z) in the world at joints q (14)."""
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (ACTION_SIZE,) or not np.all(np.isfinite(q)):
            raise ValueError(f"joint positions must be {ACTION_SIZE} finite numbers, got {q.shape}")
        for arm, layout in self.layouts.items():
            self.data.qpos[layout.qpos_adr] = q[ARM_JOINTS[arm]]
            finger = self.finger_position(q[GRIPPER[arm]])
            self.data.qpos[layout.finger_qpos_adr] = (finger, -finger)
        mujoco.mj_kinematics(self.model, self.data)
        return {
            self.model.body(b).name: (self.data.xpos[b].copy(), self.data.xquat[b].copy())
            for b in self.link_bodies
        }
