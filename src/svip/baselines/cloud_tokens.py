"""One transformer token per object cloud (ACT's image-feature tokens, for segmented clouds):
a shared PointNet (per-point MLP on the normalized point and the object's one-hot, max pooled)
with the cloud's centroid, projected to the model width. The same encoder as the SViP
policy's CloudEncoder (svip.learning.policy), kept per object instead of concatenated."""

from __future__ import annotations

import torch
from torch import nn


class CloudTokens(nn.Module):
    def __init__(self, n_objects: int, widths: tuple[int, ...], d_model: int) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        prev = 3 + n_objects
        for w in widths:
            layers += [nn.Linear(prev, w), nn.Mish()]
            prev = w
        self.point_mlp = nn.Sequential(*layers[:-1])  # no activation before the max pool
        self.out = nn.Linear(prev + 3, d_model)
        self.n_objects = n_objects
        self.register_buffer("one_hot", torch.eye(n_objects), persistent=False)

    def forward(self, clouds: torch.Tensor) -> torch.Tensor:
        """clouds (B, n_objects, N, 3), normalized -> tokens (B, n_objects, d_model)."""
        b, m, n, _ = clouds.shape
        if m != self.n_objects:
            raise ValueError(f"expected {self.n_objects} object clouds, got {m}")
        tag = self.one_hot.to(clouds.dtype)[None, :, None, :].expand(b, m, n, m)
        feats = self.point_mlp(torch.cat([clouds, tag], dim=-1)).amax(2)
        return self.out(torch.cat([feats, clouds.mean(2)], dim=-1))
