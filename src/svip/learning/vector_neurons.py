"""Vector Neuron layers (Deng et al., "Vector Neurons: A General Framework for SO(3)-Equivariant
Networks", ICCV 2021), written from the paper's equations.

A VN feature is a list of C 3-vectors per element: tensors (B, C, 3, ...) where dimension 2
holds the coordinates and any trailing dimensions index points, neighbours or time steps. A
rotation R acts on dimension 2 only: (R x)[b, c, :, ...] = R @ x[b, c, :, ...]. Every layer
here commutes with that action (f(R x) = R f(x)), or is invariant (f(R x) = f(x)):

- VNLinear: x -> W x, a channel mix with no bias (a bias vector would not rotate).
- VNLeakyReLU: with a learned direction k = U x, keeps q = x where <q, k> >= 0 and removes
  the component of q along k elsewhere; the leaky version blends with q by `negative_slope`.
- VNLayerNorm: divides each element's vectors by the RMS of their norms (an invariant), times
  a learned per-channel gain.
- VNMaxPool: per channel, keeps the element whose vector has the largest projection on a
  learned direction; vn_mean_pool averages.
- VNInvariant: projects the features on three learned equivariant vectors, giving C * 3
  rotation-invariant scalars.
- VNConv1d: a temporal convolution over the last dimension with no bias (channels mixed by
  scalars, so equivariant).
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional

EPS = 1e-6


def _check_vn(x: torch.Tensor, channels: int, what: str) -> None:
    if x.dim() < 3 or x.shape[2] != 3 or x.shape[1] != channels:
        raise ValueError(f"{what}: expected (B, {channels}, 3, ...), got {tuple(x.shape)}")


def rotate(x: torch.Tensor, rotation: torch.Tensor) -> torch.Tensor:
    """Apply a rotation (3, 3) or per-batch rotations (B, 3, 3) to VN features (B, C, 3, ...)."""
    rotation = rotation.to(x.dtype)
    if rotation.dim() == 2:
        return torch.einsum("ij,bcj...->bci...", rotation, x)
    return torch.einsum("bij,bcj...->bci...", rotation, x)


def channel_mix(weight: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """(O, C) weights times VN features (B, C, 3, ...) -> (B, O, 3, ...)."""
    return torch.einsum("oc,bc...->bo...", weight, x)


def _init_weight(c_out: int, c_in: int) -> nn.Parameter:
    bound = 1.0 / math.sqrt(c_in)
    return nn.Parameter(torch.empty(c_out, c_in).uniform_(-bound, bound))


class VNLinear(nn.Module):
    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.c_in, self.c_out = c_in, c_out
        self.weight = _init_weight(c_out, c_in)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        _check_vn(x, self.c_in, "VNLinear")
        return channel_mix(self.weight, x)


class VNLeakyReLU(nn.Module):
    """VN nonlinearity; `shared_direction` uses one learned direction for all channels."""

    def __init__(self, channels: int, negative_slope: float = 0.2, shared_direction: bool = False):
        super().__init__()
        self.channels = channels
        self.negative_slope = negative_slope
        self.direction = _init_weight(1 if shared_direction else channels, channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        _check_vn(x, self.channels, "VNLeakyReLU")
        k = channel_mix(self.direction, x)
        dot = (x * k).sum(2, keepdim=True)
        k_sq = (k * k).sum(2, keepdim=True)
        inward = torch.clamp(dot, max=0.0) / (k_sq + EPS)
        return x - (1 - self.negative_slope) * inward * k


class VNLinearLeakyReLU(nn.Module):
    def __init__(self, c_in: int, c_out: int, negative_slope: float = 0.2) -> None:
        super().__init__()
        self.linear = VNLinear(c_in, c_out)
        self.act = VNLeakyReLU(c_out, negative_slope)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.linear(x))


class VNLayerNorm(nn.Module):
    """Scale each element's C vectors to unit RMS norm, then a per-channel gain."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.channels = channels
        self.gain = nn.Parameter(torch.ones(channels))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        _check_vn(x, self.channels, "VNLayerNorm")
        rms = ((x * x).sum(2, keepdim=True).mean(1, keepdim=True) + EPS).sqrt()
        gain = self.gain.reshape(1, -1, *([1] * (x.dim() - 2)))
        return x / rms * gain


def vn_mean_pool(x: torch.Tensor, dim: int = -1) -> torch.Tensor:
    """Average over a trailing (element) dimension of VN features."""
    if dim in (1, 2, -x.dim() + 1, -x.dim() + 2):
        raise ValueError("vn_mean_pool: pool over an element dimension, not channels or xyz")
    return x.mean(dim)


class VNMaxPool(nn.Module):
    """Per channel, the element (last dimension) with the largest projection on k = W x."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.channels = channels
        self.direction = _init_weight(channels, channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        _check_vn(x, self.channels, "VNMaxPool")
        k = channel_mix(self.direction, x)
        score = (x * k).sum(2)  # (B, C, ..., N), invariant
        idx = score.argmax(-1, keepdim=True)  # (B, C, ..., 1)
        idx = idx.unsqueeze(2).expand(*x.shape[:-1], 1)
        return torch.gather(x, -1, idx).squeeze(-1)


class VNInvariant(nn.Module):
    """Rotation-invariant scalars (B, 3 * C, ...): inner products of the C input vectors with
    three vectors predicted equivariantly from them (a learned, input-dependent frame)."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.channels = channels
        hidden = max(channels // 2, 3)
        self.frame = nn.Sequential(VNLinearLeakyReLU(channels, hidden), VNLinear(hidden, 3))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        _check_vn(x, self.channels, "VNInvariant")
        z = self.frame(x)  # (B, 3, 3, ...)
        inv = torch.einsum("bcd...,bjd...->bcj...", x, z)  # (B, C, 3, ...)
        return inv.reshape(x.shape[0], 3 * self.channels, *x.shape[3:])


class VNConv1d(nn.Module):
    """Temporal convolution of VN features (B, C, 3, H) -> (B, O, 3, H'), without bias."""

    def __init__(self, c_in: int, c_out: int, kernel: int = 3, stride: int = 1) -> None:
        super().__init__()
        if kernel % 2 == 0:
            raise ValueError(f"VNConv1d: kernel size must be odd, got {kernel}")
        self.c_in, self.c_out, self.stride, self.padding = c_in, c_out, stride, kernel // 2
        bound = 1.0 / math.sqrt(c_in * kernel)
        self.weight = nn.Parameter(torch.empty(c_out, c_in, kernel).uniform_(-bound, bound))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() != 4:
            raise ValueError(f"VNConv1d: expected (B, C, 3, H), got {tuple(x.shape)}")
        _check_vn(x, self.c_in, "VNConv1d")
        b, c, _, h = x.shape
        flat = x.permute(0, 2, 1, 3).reshape(b * 3, c, h)
        y = functional.conv1d(flat, self.weight, stride=self.stride, padding=self.padding)
        return y.reshape(b, 3, self.c_out, -1).permute(0, 2, 1, 3)
