"""Grasp accuracy of a trajectory generator P(tau_o | C_o) against demonstrations: for each
example's cloud, sampled final gripper poses against the demonstrated grasp.

The objects (box-shaped peg and socket) look the same turned by pi about their vertical axis,
so a cloud cannot say which end the demonstration grasped, and the planner tries every sample
turned that way as well (svip.planning.streams). A sample is therefore scored in the better of
its two forms, the sample itself and the sample turned by pi about the up axis through the
centre of the object's box (fit to the cloud): the form with the smaller position error, whose
position error (mm) and rotation error (deg, the angle of the relative rotation) are reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from svip.collision.shapes import fit_box


@dataclass(frozen=True)
class GraspErrors:
    position_m: np.ndarray  # (N,)
    rotation_deg: np.ndarray  # (N,)

    def summary(self) -> dict[str, float]:
        p, r = self.position_m * 1000.0, self.rotation_deg
        return {
            "samples": len(p),
            "position_mm_mean": float(np.mean(p)),
            "position_mm_median": float(np.median(p)),
            "rotation_deg_mean": float(np.mean(r)),
            "rotation_deg_median": float(np.median(r)),
        }


def axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues: the rotation by `angle` about the unit vector along `axis`."""
    u = np.asarray(axis, dtype=np.float64)
    u = u / np.linalg.norm(u)
    k = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def rotation_angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles (deg) of the relative rotations a^T b of rotation stacks (..., 3, 3)."""
    trace = np.einsum("...ji,...ji->...", a, b)
    return np.degrees(np.arccos(np.clip((trace - 1) / 2, -1.0, 1.0)))


def symmetric_grasp_errors(
    positions: np.ndarray,
    rotations: np.ndarray,
    demo_position: np.ndarray,
    demo_rotation: np.ndarray,
    centre: np.ndarray,
    up: np.ndarray,
) -> GraspErrors:
    """Sampled grasps (positions (N, 3), rotations (N, 3, 3)) against one demonstrated grasp,
    each in its better form (itself or turned by pi about `up` through `centre`)."""
    turn = axis_rotation(up, np.pi)
    turned_p = (positions - centre) @ turn.T + centre
    turned_r = turn @ rotations
    forms = [(positions, rotations), (turned_p, turned_r)]
    dp = np.stack([np.linalg.norm(p - demo_position, axis=1) for p, _ in forms])
    dr = np.stack([rotation_angle_deg(demo_rotation, r) for _, r in forms])
    best = np.argmin(dp, axis=0)
    cols = np.arange(len(positions))
    return GraspErrors(dp[best, cols], dr[best, cols])


def evaluate_grasps(
    model,
    clouds: np.ndarray,
    demo_positions: np.ndarray,
    demo_rotations: np.ndarray,
    samples: int,
    seed: int = 0,
) -> dict[str, float]:
    """Grasp accuracy of a TauGenerator: for each cloud (B, M, 3) (world frame, the model's
    world_up), `samples` trajectories (seed + example index), their final poses against the
    demonstrated final grasps (positions (B, 3), rotations (B, 3, 3))."""
    if not len(clouds) == len(demo_positions) == len(demo_rotations) or not len(clouds):
        raise ValueError("grasp evaluation needs as many clouds as demonstrated grasps (>= 1)")
    up = np.asarray(model.config.world_up, dtype=np.float64)
    pos, rot = [], []
    for i, cloud in enumerate(clouds):
        g = torch.Generator().manual_seed(int(seed) + i)
        traj = model.sample(torch.as_tensor(cloud, dtype=torch.float32), samples, g)
        errors = symmetric_grasp_errors(
            traj.positions[:, -1].double().numpy(),
            traj.rotations[:, -1].double().numpy(),
            demo_positions[i],
            demo_rotations[i],
            fit_box(np.asarray(cloud, dtype=np.float64)).position,
            up,
        )
        pos.append(errors.position_m)
        rot.append(errors.rotation_deg)
    summary = GraspErrors(np.concatenate(pos), np.concatenate(rot)).summary()
    return {"examples": len(clouds), **summary}
