"""One transformer token per object cloud (ACT's image-feature tokens, for segmented clouds):
a shared PointNet (per-point MLP on the normalized point and the object's one-hot, max pooled)
with the cloud's centroid, projected to the model width. The same encoder as the SViP
policy's CloudEncoder (svip.learning.policy), kept per object instead of concatenated."""

from __future__ import annotations

import torch
from torch import nn

from svip.learning.policy_features import object_features, point_mlp


class CloudTokens(nn.Module):
    def __init__(self, n_objects: int, widths: tuple[int, ...], d_model: int) -> None:
        super().__init__()
        self.point_mlp, width = point_mlp(n_objects, widths)
        self.out = nn.Linear(width + 3, d_model)
        self.n_objects = n_objects
        self.register_buffer("one_hot", torch.eye(n_objects), persistent=False)

    def forward(self, clouds: torch.Tensor) -> torch.Tensor:
        """clouds (B, n_objects, N, 3), normalized -> tokens (B, n_objects, d_model)."""
        if clouds.shape[1] != self.n_objects:
            raise ValueError(f"expected {self.n_objects} object clouds, got {clouds.shape[1]}")
        return self.out(object_features(self.point_mlp, self.one_hot, clouds))
