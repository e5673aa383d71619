"""A conditional 1-D temporal U-Net noise predictor for action chunks (the Diffusion Policy
architecture, Chi et al. 2023, written from the paper's description): residual blocks of
Conv1d - GroupNorm - Mish whose features are scaled and shifted (FiLM) by the conditioning
(diffusion-step embedding and observation features), strided-convolution downsampling,
transposed-convolution upsampling and skip connections."""

from __future__ import annotations

import torch
from torch import nn

from svip.learning.embeddings import step_mlp


def _groups(channels: int) -> int:
    for g in (8, 4, 2):
        if channels % g == 0:
            return g
    return 1


class ConvBlock(nn.Sequential):
    def __init__(self, c_in: int, c_out: int, kernel: int) -> None:
        super().__init__(
            nn.Conv1d(c_in, c_out, kernel, padding=kernel // 2),
            nn.GroupNorm(_groups(c_out), c_out),
            nn.Mish(),
        )


class FiLMResBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int, cond_dim: int, kernel: int) -> None:
        super().__init__()
        self.block1 = ConvBlock(c_in, c_out, kernel)
        self.block2 = ConvBlock(c_out, c_out, kernel)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * c_out))
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        h = self.block1(x)
        scale, shift = self.film(cond).unsqueeze(-1).chunk(2, dim=1)
        h = self.block2(h * (1 + scale) + shift)
        return h + self.skip(x)


class ConditionalUNet1D(nn.Module):
    """eps_theta(x_k, k, cond): x (B, C, H) with H divisible by 2^(levels-1); cond (B, D)."""

    def __init__(
        self,
        in_channels: int,
        cond_dim: int,
        channels: tuple[int, ...] = (64, 128),
        kernel: int = 5,
        step_dim: int = 64,
    ) -> None:
        super().__init__()
        self.levels = len(channels)
        self.step_encoder = step_mlp(step_dim, step_dim)
        c_dim = cond_dim + step_dim
        self.down = nn.ModuleList()
        self.downsample = nn.ModuleList()
        prev = in_channels
        for i, ch in enumerate(channels):
            self.down.append(FiLMResBlock(prev, ch, c_dim, kernel))
            last = i + 1 == len(channels)
            self.downsample.append(nn.Identity() if last else nn.Conv1d(ch, ch, 3, 2, 1))
            prev = ch
        self.mid = FiLMResBlock(prev, prev, c_dim, kernel)
        self.up = nn.ModuleList()
        self.upsample = nn.ModuleList()
        for ch in reversed(channels[:-1]):
            self.upsample.append(nn.ConvTranspose1d(prev, prev, 4, 2, 1))
            self.up.append(FiLMResBlock(prev + ch, ch, c_dim, kernel))
            prev = ch
        self.out = nn.Sequential(ConvBlock(prev, prev, kernel), nn.Conv1d(prev, in_channels, 1))

    def forward(self, x: torch.Tensor, k: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        if x.shape[-1] % (2 ** (self.levels - 1)):
            raise ValueError(f"horizon {x.shape[-1]} not divisible by {2 ** (self.levels - 1)}")
        c = torch.cat([self.step_encoder(k), cond], dim=-1)
        skips = []
        for block, down in zip(self.down, self.downsample, strict=True):
            x = block(x, c)
            skips.append(x)
            x = down(x)
        x = self.mid(x, c)
        skips.pop()
        for up, block in zip(self.upsample, self.up, strict=True):
            x = block(torch.cat([up(x), skips.pop()], dim=1), c)
        return self.out(x)
