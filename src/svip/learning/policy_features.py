"""What the SViP policy and the end-to-end baselines share: the training data's normalization
statistics and the per-object PointNet features of segmented clouds."""

from __future__ import annotations

import torch
from torch import nn

from svip.learning.policy_data import PolicyDataset


@torch.no_grad()
def policy_statistics(data: PolicyDataset, min_range: float = 1e-2) -> dict[str, torch.Tensor]:
    """Actions to [-1, 1] per dimension by their range (padded to at least `min_range`),
    joints by mean and standard deviation, clouds by a mean point and one common scale: the
    values of the buffers action_low, action_high, proprio_mean, proprio_std, cloud_mean,
    cloud_std."""
    acts = data.actions.reshape(-1, data.actions.shape[-1])
    low, high = acts.min(0).values, acts.max(0).values
    pad = torch.clamp(min_range - (high - low), min=0) / 2
    prop = data.proprio.reshape(-1, data.proprio.shape[-1])
    pts = data.clouds.reshape(-1, 3)
    centred = pts - pts.mean(0)
    return {
        "action_low": low - pad,
        "action_high": high + pad,
        "proprio_mean": prop.mean(0),
        "proprio_std": prop.std(0).clamp_min(1e-3),
        "cloud_mean": pts.mean(0),
        "cloud_std": centred.pow(2).sum(-1).mean().sqrt().clamp_min(1e-3),
    }


def point_mlp(n_objects: int, widths: tuple[int, ...]) -> tuple[nn.Sequential, int]:
    """The shared per-point MLP (a point and its object's one-hot in; no activation before
    the max pool) and its output width."""
    layers: list[nn.Module] = []
    prev = 3 + n_objects
    for w in widths:
        layers += [nn.Linear(prev, w), nn.Mish()]
        prev = w
    return nn.Sequential(*layers[:-1]), prev


def object_features(mlp: nn.Module, one_hot: torch.Tensor, clouds: torch.Tensor) -> torch.Tensor:
    """clouds (B, m, N, 3), normalized -> (B, m, W + 3): each object's max-pooled point
    features and its centroid."""
    b, m, n, _ = clouds.shape
    tag = one_hot.to(clouds.dtype)[None, :, None, :].expand(b, m, n, m)
    feats = mlp(torch.cat([clouds, tag], dim=-1)).amax(2)
    return torch.cat([feats, clouds.mean(2)], dim=-1)
