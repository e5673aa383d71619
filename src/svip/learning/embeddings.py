"""Sinusoidal embedding of the diffusion step (Vaswani et al. 2017 positional encoding)."""

from __future__ import annotations

import math

import torch
from torch import nn


class SinusoidalEmbedding(nn.Module):
    """k (B,) -> (B, dim): [sin(k w_i), cos(k w_i)], w_i geometric from 1 to 1/max_period."""

    def __init__(self, dim: int, max_period: float = 10000.0) -> None:
        super().__init__()
        if dim < 2 or dim % 2:
            raise ValueError(f"step embedding size must be an even number >= 2, got {dim}")
        half = dim // 2
        freqs = torch.exp(-math.log(max_period) * torch.arange(half, dtype=torch.float32) / half)
        self.register_buffer("freqs", freqs, persistent=False)
        self.dim = dim

    def forward(self, k: torch.Tensor) -> torch.Tensor:
        """The embedding in the module's dtype (it follows .float() / .double())."""
        arg = k.to(self.freqs.dtype).reshape(-1, 1) * self.freqs.reshape(1, -1)
        return torch.cat([torch.sin(arg), torch.cos(arg)], dim=-1)


def step_mlp(dim: int, hidden: int) -> nn.Sequential:
    """Sinusoidal embedding followed by a two-layer MLP, the usual diffusion-step encoder."""
    return nn.Sequential(
        SinusoidalEmbedding(dim), nn.Linear(dim, hidden), nn.Mish(), nn.Linear(hidden, hidden)
    )
