"""The unconditional MLP noise predictor eps_theta(q, k) for the bimanual switching
configurations q = <q_pre, q_eff> (by default 24 numbers: the 6 arm joints of left and right at
the start, then at the end of the skill).

The data normalization (per-dimension mean and standard deviation) lives in buffers, so it is
saved with the weights; the network works in normalized units.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import torch
from torch import nn

from svip.learning.embeddings import step_mlp


@dataclass(frozen=True)
class ScoreMLPConfig:
    dim: int = 24
    hidden: int = 128
    blocks: int = 3
    step_dim: int = 64

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> ScoreMLPConfig:
        return cls(**{k: int(v) for k, v in raw.items()})

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class _ResidualBlock(nn.Module):
    def __init__(self, hidden: int) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(hidden)
        self.inner = nn.Linear(hidden, hidden)
        self.step = nn.Linear(hidden, hidden)
        self.outer = nn.Linear(hidden, hidden)

    def forward(self, h: torch.Tensor, emb: torch.Tensor) -> torch.Tensor:
        z = nn.functional.mish(self.inner(self.norm(h)) + self.step(emb))
        return h + self.outer(z)


class ScoreMLP(nn.Module):
    """eps_theta(x_k, k) for normalized x of size config.dim; `cond` is ignored."""

    def __init__(self, config: ScoreMLPConfig | None = None) -> None:
        super().__init__()
        self.config = config or ScoreMLPConfig()
        c = self.config
        self.step_encoder = step_mlp(c.step_dim, c.hidden)
        self.inp = nn.Linear(c.dim, c.hidden)
        self.blocks = nn.ModuleList(_ResidualBlock(c.hidden) for _ in range(c.blocks))
        self.out_norm = nn.LayerNorm(c.hidden)
        self.out = nn.Linear(c.hidden, c.dim)
        self.register_buffer("data_mean", torch.zeros(c.dim))
        self.register_buffer("data_std", torch.ones(c.dim))

    def forward(self, x: torch.Tensor, k: torch.Tensor, cond: Any = None) -> torch.Tensor:
        if x.dim() != 2 or x.shape[1] != self.config.dim:
            raise ValueError(f"ScoreMLP: expected (B, {self.config.dim}), got {tuple(x.shape)}")
        emb = self.step_encoder(k)
        h = self.inp(x)
        for block in self.blocks:
            h = block(h, emb)
        return self.out(nn.functional.mish(self.out_norm(h)))

    # -- normalization ------------------------------------------------------------------
    def fit_normalization(self, data: torch.Tensor, min_std: float = 1e-3) -> None:
        """Store the mean and standard deviation of training data (N, dim)."""
        if data.dim() != 2 or data.shape[1] != self.config.dim or data.shape[0] < 2:
            raise ValueError(f"normalization data must be (N>=2, {self.config.dim})")
        if not torch.isfinite(data).all():
            raise ValueError("normalization data contains NaN or inf")
        self.data_mean.copy_(data.mean(0))
        self.data_std.copy_(data.std(0).clamp_min(min_std))

    def normalize(self, q: torch.Tensor) -> torch.Tensor:
        return (q - self.data_mean) / self.data_std

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.data_std + self.data_mean
