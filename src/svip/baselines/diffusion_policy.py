"""Diffusion Policy (Chi et al. 2023) as the end-to-end baseline: SViP's BimanualPolicy with its
diffusion head (svip.learning.policy: a PointNet over each object cloud and 2 steps of joints
condition a 1-D temporal U-Net that denoises a chunk of actions; DDPM training, DDIM sampling,
receding-horizon execution), trained on whole episodes instead of the insertion segment."""

from __future__ import annotations

from typing import Any

from svip.learning.policy import BimanualPolicy, PolicyConfig


def dp_config(model: dict[str, Any]) -> PolicyConfig:
    """The `dp.model` section of baselines.yaml; its head must be the diffusion head."""
    config = PolicyConfig.from_dict(model)
    if config.head != "diffusion":
        raise ValueError(f"dp: Diffusion Policy needs the diffusion head, got {config.head!r}")
    return config


def build_dp(model: dict[str, Any]) -> BimanualPolicy:
    return BimanualPolicy(dp_config(model))
