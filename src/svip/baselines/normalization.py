"""Normalization of a policy's inputs and outputs by the training data's statistics, as the
SViP policy does it (svip.learning.policy.BimanualPolicy): actions to [-1, 1] per dimension by
their range, joints by mean and standard deviation, clouds by a mean point and one common
scale. The statistics are buffers, saved with the weights."""

from __future__ import annotations

import torch
from torch import nn

from svip.learning.policy_data import PolicyDataset
from svip.learning.policy_features import policy_statistics


class Normalization(nn.Module):
    def __init__(self, action_dim: int, proprio_dim: int) -> None:
        super().__init__()
        self.register_buffer("action_low", -torch.ones(action_dim))
        self.register_buffer("action_high", torch.ones(action_dim))
        self.register_buffer("proprio_mean", torch.zeros(proprio_dim))
        self.register_buffer("proprio_std", torch.ones(proprio_dim))
        self.register_buffer("cloud_mean", torch.zeros(3))
        self.register_buffer("cloud_std", torch.ones(()))

    @torch.no_grad()
    def fit(self, data: PolicyDataset, min_range: float = 1e-2) -> None:
        for name, value in policy_statistics(data, min_range).items():
            getattr(self, name).copy_(value)

    def actions(self, a: torch.Tensor) -> torch.Tensor:
        return 2 * (a - self.action_low) / (self.action_high - self.action_low) - 1

    def unactions(self, x: torch.Tensor) -> torch.Tensor:
        return (x + 1) / 2 * (self.action_high - self.action_low) + self.action_low

    def proprio(self, p: torch.Tensor) -> torch.Tensor:
        return (p - self.proprio_mean) / self.proprio_std

    def clouds(self, c: torch.Tensor) -> torch.Tensor:
        return (c - self.cloud_mean) / self.cloud_std
