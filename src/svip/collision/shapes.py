"""Primitive collision shapes, and shapes fitted to perceived object clouds."""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np


@dataclass(frozen=True)
class Shape:
    """A box (half extents), cylinder (radius, half height) or sphere (radius) at a world pose."""

    kind: str
    size: tuple[float, ...]
    position: np.ndarray
    rotation: np.ndarray  # (3, 3)

    def __post_init__(self) -> None:
        expected = {"box": 3, "cylinder": 2, "sphere": 1}
        if self.kind not in expected:
            raise ValueError(f"shape kind must be one of {sorted(expected)}, got {self.kind!r}")
        if len(self.size) != expected[self.kind] or min(self.size) <= 0:
            raise ValueError(f"{self.kind}: needs {expected[self.kind]} positive sizes")

    def geometry(self, padding: float = 0.0) -> fcl.CollisionGeometry:
        s = [v + padding for v in self.size]
        if self.kind == "box":
            return fcl.Box(2 * s[0], 2 * s[1], 2 * s[2])
        if self.kind == "cylinder":
            return fcl.Cylinder(s[0], 2 * s[1])
        return fcl.Sphere(s[0])

    def collision_object(self, padding: float = 0.0) -> fcl.CollisionObject:
        return fcl.CollisionObject(
            self.geometry(padding), fcl.Transform(self.rotation, self.position)
        )

    @property
    def feature(self) -> np.ndarray:
        """Shape feature nu used by the feasibility validator: [box?, cyl?, 3 sizes] (5,)."""
        sizes = list(self.size) + [0.0] * (3 - len(self.size))
        return np.array([self.kind == "box", self.kind == "cylinder", *sizes], dtype=np.float64)


def _yaw_rotation(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _check_cloud(cloud: np.ndarray, what: str) -> np.ndarray:
    cloud = np.asarray(cloud, dtype=np.float64)
    if cloud.ndim != 2 or cloud.shape[1] != 3:
        raise ValueError(f"{what}: cloud must have shape (N, 3), got {cloud.shape}")
    cloud = cloud[np.all(np.isfinite(cloud), axis=1)]
    if len(cloud) < 5:
        raise ValueError(f"{what}: cloud has {len(cloud)} finite points, need at least 5")
    return cloud


def fit_box(cloud: np.ndarray, table_z: float = 0.0, margin: float = 0.005) -> Shape:
    """An upright box around a cloud: yaw from the principal axis in xy, extending down to the
    table (a top camera sees only the upper faces)."""
    cloud = _check_cloud(cloud, "fit_box")
    xy = cloud[:, :2] - cloud[:, :2].mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov(xy.T) + 1e-12 * np.eye(2))
    major = vecs[:, -1]
    yaw = float(np.arctan2(major[1], major[0]))
    rot = _yaw_rotation(yaw)
    local = (cloud - [0, 0, 0]) @ rot  # world -> box axes (rotation only)
    lo, hi = local.min(axis=0), local.max(axis=0)
    lo[2] = min(lo[2], table_z)
    centre_local = (lo + hi) / 2
    half = (hi - lo) / 2 + margin
    return Shape("box", tuple(float(h) for h in half), rot @ centre_local, rot)


def fit_cylinder(cloud: np.ndarray, table_z: float = 0.0, margin: float = 0.005) -> Shape:
    """An upright cylinder around a cloud (for poles), down to the table."""
    cloud = _check_cloud(cloud, "fit_cylinder")
    centre_xy = (cloud[:, :2].min(axis=0) + cloud[:, :2].max(axis=0)) / 2
    radius = float(np.max(np.linalg.norm(cloud[:, :2] - centre_xy, axis=1))) + margin
    z_lo, z_hi = min(float(cloud[:, 2].min()), table_z), float(cloud[:, 2].max())
    position = np.array([centre_xy[0], centre_xy[1], (z_lo + z_hi) / 2])
    return Shape("cylinder", (radius, (z_hi - z_lo) / 2 + margin), position, np.eye(3))
