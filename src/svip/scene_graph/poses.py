"""Poses as (7,) arrays [x, y, z, qw, qx, qy, qz] (MuJoCo's w-first quaternions), and the few
operations the scene graph needs: object frames from (centre, yaw), relative poses, resampling."""

from __future__ import annotations

import numpy as np

IDENTITY_QUAT = np.array([1.0, 0.0, 0.0, 0.0])


def check_pose(pose: np.ndarray, what: str = "pose") -> np.ndarray:
    """A (7,) finite float array with a non-zero quaternion, else a ValueError naming `what`."""
    p = np.asarray(pose, dtype=float).reshape(-1)
    if p.shape != (7,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{what}: expected 7 finite numbers [x y z qw qx qy qz], got {pose!r}")
    if np.linalg.norm(p[3:]) < 1e-9:
        raise ValueError(f"{what}: zero quaternion")
    return p


def normalize_quat(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def yaw_quat(yaw: float) -> np.ndarray:
    """Rotation about world z by `yaw`."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """v rotated by the unit quaternion q."""
    qv = np.concatenate([[0.0], v])
    return quat_mul(quat_mul(q, qv), quat_conj(q))[1:]


def make_pose(position: np.ndarray, quat: np.ndarray | None = None) -> np.ndarray:
    q = IDENTITY_QUAT if quat is None else normalize_quat(quat)
    return np.concatenate([np.asarray(position, dtype=float).reshape(3), q])


def object_pose(centre: np.ndarray, yaw: float | None) -> np.ndarray:
    """An object's frame on the table: its centre, rotated by its yaw about z (0 if unknown)."""
    return make_pose(centre, yaw_quat(0.0 if yaw is None else float(yaw)))


def relative_pose(parent: np.ndarray, child: np.ndarray) -> np.ndarray:
    """child expressed in parent's frame: inv(parent) * child."""
    q_inv = quat_conj(normalize_quat(parent[3:]))
    position = quat_rotate(q_inv, child[:3] - parent[:3])
    return make_pose(position, quat_mul(q_inv, normalize_quat(child[3:])))


def invert(pose: np.ndarray) -> np.ndarray:
    """The inverse transform of a pose."""
    return relative_pose(pose, make_pose(np.zeros(3)))


def yaw_of(quat: np.ndarray) -> float:
    """Heading about z of a rotation: the angle of its x axis in the xy plane."""
    x_axis = quat_rotate(normalize_quat(quat), np.array([1.0, 0.0, 0.0]))
    return float(np.arctan2(x_axis[1], x_axis[0]))


def compose(parent: np.ndarray, child: np.ndarray) -> np.ndarray:
    """parent * child: a pose given in parent's frame, in the world."""
    q = normalize_quat(parent[3:])
    return make_pose(parent[:3] + quat_rotate(q, child[:3]), quat_mul(q, normalize_quat(child[3:])))


def slerp(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    a, b = normalize_quat(a), normalize_quat(b)
    dot = float(np.dot(a, b))
    if dot < 0:
        b, dot = -b, -dot
    if dot > 0.9995:
        return normalize_quat(a + s * (b - a))
    theta = np.arccos(dot)
    return normalize_quat((np.sin((1 - s) * theta) * a + np.sin(s * theta) * b) / np.sin(theta))


def resample_poses(times: np.ndarray, poses: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """`n` poses uniform in time over [times[0], times[-1]] (positions linear, rotations slerp)."""
    times = np.asarray(times, dtype=float)
    if len(times) == 0:
        raise ValueError("cannot resample an empty trajectory")
    if len(times) == 1:
        return np.repeat(times, n), np.repeat(poses[:1], n, axis=0)
    grid = np.linspace(times[0], times[-1], n)
    out = np.empty((n, 7))
    for i, t in enumerate(grid):
        k = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2))
        span = times[k + 1] - times[k]
        s = 0.0 if span <= 0 else float(np.clip((t - times[k]) / span, 0.0, 1.0))
        out[i, :3] = (1 - s) * poses[k, :3] + s * poses[k + 1, :3]
        out[i, 3:] = slerp(poses[k, 3:], poses[k + 1, 3:], s)
    return grid, out


def mean_yaw(yaws: np.ndarray, period: float = np.pi) -> float:
    """Circular mean of yaw angles defined modulo `period` (pi for a box's principal axis)."""
    yaws = np.asarray(yaws, dtype=float)
    k = 2 * np.pi / period
    angle = np.arctan2(np.mean(np.sin(k * yaws)), np.mean(np.cos(k * yaws))) / k
    return float(angle)


def box_surface_points(
    centre: np.ndarray, yaw: float | None, half_extents: np.ndarray, per_m2: float
) -> np.ndarray:
    """Points on the surface of an upright box (grid per face), for objects seen only as a box."""
    h = np.asarray(half_extents, dtype=float)
    step = 1.0 / np.sqrt(max(per_m2, 1.0))
    faces = []
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        u = np.linspace(-h[others[0]], h[others[0]], max(2, int(2 * h[others[0]] / step) + 1))
        v = np.linspace(-h[others[1]], h[others[1]], max(2, int(2 * h[others[1]] / step) + 1))
        uu, vv = np.meshgrid(u, v)
        for sign in (-1.0, 1.0):
            pts = np.zeros((uu.size, 3))
            pts[:, axis] = sign * h[axis]
            pts[:, others[0]] = uu.ravel()
            pts[:, others[1]] = vv.ravel()
            faces.append(pts)
    local = np.concatenate(faces)
    c, s = np.cos(yaw or 0.0), np.sin(yaw or 0.0)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return local @ rot.T + np.asarray(centre, dtype=float)


def point_box_distance(
    point: np.ndarray, centre: np.ndarray, yaw: float | None, half_extents: np.ndarray
) -> float:
    """Distance from a point to an upright box (0 inside)."""
    c, s = np.cos(yaw or 0.0), np.sin(yaw or 0.0)
    d = np.asarray(point, dtype=float) - np.asarray(centre, dtype=float)
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
    outside = np.maximum(np.abs(local) - np.asarray(half_extents, dtype=float), 0.0)
    return float(np.linalg.norm(outside))
