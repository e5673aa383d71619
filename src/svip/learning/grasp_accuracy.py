"""Grasp accuracy of a trajectory generator P(tau_o | C_o) against demonstrations: for each
example's cloud, sampled final gripper poses against the demonstrated grasp.

An object that looks the same turned about its vertical axis (config/objects.yaml
`yaw_symmetry` n: turned by 360/n degrees; a box's half turn, a cube's quarter turns) gives a
cloud that cannot say which of those turns the demonstration grasped it in, and a grasp in any
of them holds the object alike. A sample is therefore scored in the best of its n forms, the
sample turned by k * 360/n degrees (k = 0..n-1) about the up axis through the centre of the
object's box (fit to the cloud). The best form is the one nearest the demonstrated grasp by
position error plus rotation error (radians) times the object's reach (its largest half
extent: a rotation by a small angle moves the object's far corner in the gripper by about reach
times the angle), so that position and rotation count alike; its position error (mm) and
rotation error (deg, the angle of the relative rotation) are reported. Position alone cannot
pick the form: a cube grasped at its centre is grasped at the same place in every form, and
picking among them by position scored a right grasp 90 or 180 degrees off.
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


# Forms scored for an object that looks the same at any turn (yaw_symmetry 0): every 5 degrees,
# so a sample's rotation error is at most 2.5 degrees above its error modulo the turn.
CONTINUOUS_TURNS = 72


def symmetry_turns(yaw_symmetry: int) -> int:
    """The number of turned forms a sample is scored in (yaw_symmetry >= 1, or 0: any turn)."""
    if isinstance(yaw_symmetry, bool) or not isinstance(yaw_symmetry, int) or yaw_symmetry < 0:
        raise ValueError(f"yaw_symmetry must be an integer >= 0, got {yaw_symmetry!r}")
    return CONTINUOUS_TURNS if yaw_symmetry == 0 else yaw_symmetry


def symmetric_grasp_errors(
    positions: np.ndarray,
    rotations: np.ndarray,
    demo_position: np.ndarray,
    demo_rotation: np.ndarray,
    centre: np.ndarray,
    up: np.ndarray,
    yaw_symmetry: int = 2,
    reach: float = 0.06,
) -> GraspErrors:
    """Sampled grasps (positions (N, 3), rotations (N, 3, 3)) against one demonstrated grasp,
    each in its best form (turned by k * 2 pi / n about `up` through `centre`, n from
    yaw_symmetry; best by position error + reach * rotation error in radians)."""
    if reach < 0:
        raise ValueError(f"reach must be >= 0, got {reach}")
    n = symmetry_turns(yaw_symmetry)
    dp, dr = [], []
    for k in range(n):
        turn = axis_rotation(up, 2.0 * np.pi * k / n)
        turned_p = (positions - centre) @ turn.T + centre
        dp.append(np.linalg.norm(turned_p - demo_position, axis=1))
        dr.append(rotation_angle_deg(demo_rotation, turn @ rotations))
    dp_all, dr_all = np.stack(dp), np.stack(dr)
    best = np.argmin(dp_all + reach * np.radians(dr_all), axis=0)
    cols = np.arange(len(positions))
    return GraspErrors(dp_all[best, cols], dr_all[best, cols])


def evaluate_grasps(
    model,
    clouds: np.ndarray,
    demo_positions: np.ndarray,
    demo_rotations: np.ndarray,
    samples: int,
    seed: int = 0,
    yaw_symmetry: int = 2,
    reach: float = 0.06,
) -> dict[str, float]:
    """Grasp accuracy of a TauGenerator: for each cloud (B, M, 3) (world frame, the model's
    world_up), `samples` trajectories (seed + example index), their final poses against the
    demonstrated final grasps (positions (B, 3), rotations (B, 3, 3)), each in its best form
    under the object's yaw_symmetry (see the module docstring; reach: its largest half
    extent, metres)."""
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
            yaw_symmetry,
            reach,
        )
        pos.append(errors.position_m)
        rot.append(errors.rotation_deg)
    summary = GraspErrors(np.concatenate(pos), np.concatenate(rot)).summary()
    return {"examples": len(clouds), "yaw_symmetry": int(yaw_symmetry), **summary}
