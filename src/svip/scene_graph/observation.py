"""What perception gives at one time step: the only input of the scene graph builder."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from svip.action_layout import ACTION_SIZE, ARM_BLOCK_SIZE, ARM_DOF


def _point_or_none(value: object, what: str) -> np.ndarray | None:
    """(3,) finite array; None or all-NaN mean 'not seen'; anything else is a ValueError."""
    if value is None:
        return None
    p = np.asarray(value, dtype=float).reshape(-1)
    if p.shape != (3,):
        raise ValueError(f"{what}: expected 3 numbers, got shape {np.shape(value)}")
    if np.all(np.isnan(p)):
        return None
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{what}: partly NaN or inf: {p}")
    return p


@dataclass(frozen=True)
class Observation:
    """One time step of perception output.

    time: seconds. object_centres: p_O per object (None / NaN = not seen this step).
    gripper_centres: p_H per arm. gripper_openings: 0 (closed) .. 1 (open) per arm (None = unknown).
    joint_positions: (14,) left 6 joints + gripper, right 6 joints + gripper (svip.action_layout).
    object_clouds: (N, 3) world points per object. object_yaw / object_half_extents: the box
    perception fitted (yaw of the principal axis about z; half extents along it, across it, z).
    gripper_quats: optional (4,) w-first orientation of each gripper-centre frame (from forward
    kinematics of the joint positions); without it grasp poses carry the identity rotation.
    """

    time: float
    object_centres: dict[str, np.ndarray | None]
    gripper_centres: dict[str, np.ndarray | None]
    gripper_openings: dict[str, float | None]
    joint_positions: np.ndarray
    object_clouds: dict[str, np.ndarray] = field(default_factory=dict)
    object_yaw: dict[str, float | None] = field(default_factory=dict)
    object_half_extents: dict[str, np.ndarray | None] = field(default_factory=dict)
    gripper_quats: dict[str, np.ndarray | None] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not np.isfinite(self.time):
            raise ValueError(f"observation time must be finite, got {self.time}")
        q = np.asarray(self.joint_positions, dtype=float).reshape(-1)
        if q.shape != (ACTION_SIZE,):
            raise ValueError(f"joint_positions: expected {ACTION_SIZE} numbers, got {q.shape[0]}")
        if not np.all(np.isfinite(q)):
            raise ValueError(f"joint_positions at t={self.time}: NaN or inf")
        object.__setattr__(self, "joint_positions", q)
        object.__setattr__(
            self,
            "object_centres",
            {k: _point_or_none(v, f"object centre '{k}'") for k, v in self.object_centres.items()},
        )
        object.__setattr__(
            self,
            "gripper_centres",
            {
                k: _point_or_none(v, f"gripper centre '{k}'")
                for k, v in self.gripper_centres.items()
            },
        )
        object.__setattr__(
            self, "object_clouds", {k: self._cloud(k, v) for k, v in self.object_clouds.items()}
        )
        object.__setattr__(
            self,
            "gripper_openings",
            {k: self._opening(k, v) for k, v in self.gripper_openings.items()},
        )
        object.__setattr__(
            self,
            "object_half_extents",
            {k: self._half_extents(k, v) for k, v in self.object_half_extents.items()},
        )
        object.__setattr__(
            self,
            "object_yaw",
            {
                k: (None if v is None or not np.isfinite(v) else float(v))
                for k, v in self.object_yaw.items()
            },
        )
        object.__setattr__(
            self, "gripper_quats", {k: self._quat(k, v) for k, v in self.gripper_quats.items()}
        )

    @staticmethod
    def _cloud(name: str, cloud: object) -> np.ndarray:
        c = np.asarray(cloud, dtype=float)
        if c.size == 0:
            return np.zeros((0, 3))
        if c.ndim != 2 or c.shape[1] != 3:
            raise ValueError(f"object cloud '{name}': expected (N, 3), got {c.shape}")
        if not np.all(np.isfinite(c)):
            raise ValueError(f"object cloud '{name}': NaN or inf points")
        return c

    @staticmethod
    def _opening(arm: str, value: float | None) -> float | None:
        if value is None or np.isnan(value):
            return None
        if not np.isfinite(value):
            raise ValueError(f"gripper opening '{arm}': not finite ({value})")
        return float(value)

    @staticmethod
    def _half_extents(name: str, value: object) -> np.ndarray | None:
        if value is None:
            return None
        h = np.asarray(value, dtype=float).reshape(-1)
        if h.shape != (3,):
            raise ValueError(f"half extents '{name}': expected 3 numbers, got {h.shape}")
        if np.any(np.isnan(h)):
            return None
        if np.any(h < 0) or not np.all(np.isfinite(h)):
            raise ValueError(f"half extents '{name}': must be finite and >= 0, got {h}")
        return h

    @staticmethod
    def _quat(arm: str, value: object) -> np.ndarray | None:
        if value is None:
            return None
        q = np.asarray(value, dtype=float).reshape(-1)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
            raise ValueError(f"gripper quaternion '{arm}': expected 4 finite numbers, got {value}")
        return q / np.linalg.norm(q)

    def arm_joints(
        self, arm_index: int, joints_per_arm: int = ARM_BLOCK_SIZE, arm_joints: int = ARM_DOF
    ) -> np.ndarray:
        """The arm joints (without the gripper) of the arm at `arm_index` (0 left, 1 right)."""
        start = arm_index * joints_per_arm
        return self.joint_positions[start : start + arm_joints].copy()

    def both_arm_joints(
        self, joints_per_arm: int = ARM_BLOCK_SIZE, arm_joints: int = ARM_DOF
    ) -> np.ndarray:
        """(12,) left arm joints then right arm joints, grippers left out."""
        return np.concatenate([self.arm_joints(i, joints_per_arm, arm_joints) for i in (0, 1)])

    def object_names(self) -> tuple[str, ...]:
        names = set(self.object_centres) | set(self.object_clouds)
        return tuple(sorted(names))
