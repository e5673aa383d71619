"""The continuous 6-D rotation representation (Zhou et al., CVPR 2019) and 9-D poses.

A rotation matrix R = [r1 r2 r3] (columns) is represented by its first two columns (r1, r2),
6 numbers. Back to a matrix by Gram-Schmidt: b1 = r1/|r1|, b2 = normalize(r2 - (b1.r2) b1),
b3 = b1 x b2. The map is continuous and surjective onto SO(3), and every step commutes with a
rotation applied to the columns (R' = Q R gives columns Q r_i), which is what lets a Vector
Neuron network treat r1 and r2 as two equivariant 3-vectors.

A pose (R, t) is the 9-vector [t, r1, r2]; as 3-vectors: (..., 3, 3) with rows t, r1, r2.
Works on numpy arrays and torch tensors alike (batched over leading dimensions).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

_EPS = 1e-12


def _is_torch(x: Any) -> bool:
    return isinstance(x, torch.Tensor)


def _check_last(x: Any, shape: tuple[int, ...], what: str) -> None:
    if tuple(x.shape[-len(shape) :]) != shape:
        raise ValueError(f"{what}: expected trailing shape {shape}, got {tuple(x.shape)}")


def _normalize(v: Any) -> Any:
    if _is_torch(v):
        return v / torch.linalg.norm(v, dim=-1, keepdim=True).clamp_min(_EPS)
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), _EPS)


def _dot(a: Any, b: Any) -> Any:
    return (a * b).sum(-1, keepdims=True) if not _is_torch(a) else (a * b).sum(-1, keepdim=True)


def _cross(a: Any, b: Any) -> Any:
    return torch.linalg.cross(a, b, dim=-1) if _is_torch(a) else np.cross(a, b)


def _stack_columns(cols: list[Any]) -> Any:
    return torch.stack(cols, dim=-1) if _is_torch(cols[0]) else np.stack(cols, axis=-1)


def matrix_to_6d(rotation: Any) -> Any:
    """(..., 3, 3) rotation matrices -> (..., 6): the first column, then the second."""
    _check_last(rotation, (3, 3), "matrix_to_6d")
    r1, r2 = rotation[..., :, 0], rotation[..., :, 1]
    if _is_torch(rotation):
        return torch.cat([r1, r2], dim=-1)
    return np.concatenate([r1, r2], axis=-1)


def columns_to_matrix(r1: Any, r2: Any) -> Any:
    """Gram-Schmidt of two (..., 3) vectors into a rotation matrix (..., 3, 3)."""
    _check_last(r1, (3,), "columns_to_matrix r1")
    _check_last(r2, (3,), "columns_to_matrix r2")
    b1 = _normalize(r1)
    b2 = _normalize(r2 - _dot(b1, r2) * b1)
    b3 = _cross(b1, b2)
    return _stack_columns([b1, b2, b3])


def rotation_6d_to_matrix(d6: Any) -> Any:
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt (any 6 numbers with independent halves)."""
    _check_last(d6, (6,), "rotation_6d_to_matrix")
    return columns_to_matrix(d6[..., :3], d6[..., 3:])


def pose_to_9d(rotation: Any, translation: Any) -> Any:
    """(R (..., 3, 3), t (..., 3)) -> (..., 9) = [t, r1, r2]."""
    _check_last(translation, (3,), "pose_to_9d translation")
    d6 = matrix_to_6d(rotation)
    if _is_torch(d6):
        return torch.cat([translation, d6], dim=-1)
    return np.concatenate([translation, d6], axis=-1)


def pose_from_9d(v: Any) -> tuple[Any, Any]:
    """(..., 9) -> (R (..., 3, 3), t (..., 3))."""
    _check_last(v, (9,), "pose_from_9d")
    return rotation_6d_to_matrix(v[..., 3:]), v[..., :3]


def poses_to_vectors(rotation: Any, translation: Any) -> Any:
    """(R (..., 3, 3), t (..., 3)) -> (..., 3, 3) whose rows are the 3-vectors t, r1, r2."""
    v = pose_to_9d(rotation, translation)
    return v.reshape(*v.shape[:-1], 3, 3)


def vectors_to_poses(vectors: Any) -> tuple[Any, Any]:
    """(..., 3, 3) rows t, r1, r2 -> (R (..., 3, 3), t (..., 3)), R by Gram-Schmidt."""
    _check_last(vectors, (3, 3), "vectors_to_poses")
    return columns_to_matrix(vectors[..., 1, :], vectors[..., 2, :]), vectors[..., 0, :]
