"""ACT, Action Chunking with Transformers (Zhao et al. 2023), sized for a CPU, over the
observation SViP's policy takes: the current 14 joint positions and the segmented object clouds.

A conditional VAE. Its decoder (the policy): tokens of the style variable z, the joints and
one per object cloud (svip.baselines.cloud_tokens) with learned position embeddings pass a
transformer encoder; `chunk` learned queries cross-attend to them in a transformer decoder and
become the chunk's actions (normalized to [-1, 1]). At training time the CVAE encoder (a
transformer over [CLS, joints, the demonstrated chunk]) infers z's mean and log-variance from
the CLS output; the loss is L1 on the actions plus kl_weight * KL(q(z) || N(0, I)). At test
time z = 0 (the prior's mean), as ACT. Pre-norm transformer layers (more stable than DETR's
post-norm at this size and these few steps).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from svip.action_layout import ACTION_SIZE
from svip.baselines.cloud_tokens import CloudTokens
from svip.baselines.normalization import Normalization
from svip.learning.policy_data import PolicyDataset, PolicyObservation


@dataclass(frozen=True)
class ACTConfig:
    action_dim: int = ACTION_SIZE
    proprio_dim: int = ACTION_SIZE
    n_objects: int = 2
    cloud_points: int = 64
    pointnet: tuple[int, ...] = (64, 128)
    chunk: int = 50
    d_model: int = 128
    heads: int = 4
    encoder_layers: int = 2
    decoder_layers: int = 2
    cvae_layers: int = 2
    feedforward: int = 512
    dropout: float = 0.1
    latent_dim: int = 32
    kl_weight: float = 10.0
    temporal_ensemble: bool = True
    ensemble_k: float = 0.01
    execute: int = 25

    def __post_init__(self) -> None:
        if self.d_model % self.heads:
            raise ValueError(f"d_model ({self.d_model}) must be a multiple of heads ({self.heads})")
        if not 1 <= self.execute <= self.chunk:
            raise ValueError(f"execute must be in 1..chunk ({self.chunk}), got {self.execute}")
        if min(self.chunk, self.n_objects, self.cloud_points, self.latent_dim) < 1:
            raise ValueError("chunk, n_objects, cloud_points and latent_dim must be >= 1")
        if self.kl_weight < 0 or self.ensemble_k < 0 or not 0 <= self.dropout < 1:
            raise ValueError("kl_weight and ensemble_k must be >= 0, dropout in [0, 1)")

    # the interface PolicyDataset windows need (svip.learning.policy_data)
    @property
    def obs_history(self) -> int:
        return 1

    @property
    def horizon(self) -> int:
        return self.chunk

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> ACTConfig:
        unknown = set(raw) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"act config: unknown keys {sorted(unknown)}")
        types = {f: type(getattr(cls, f)) for f in cls.__dataclass_fields__ if f != "pointnet"}
        out: dict[str, Any] = {}
        for k, v in raw.items():
            if k == "pointnet":
                out[k] = tuple(int(x) for x in v)
            elif types[k] is bool:
                if not isinstance(v, bool):
                    raise ValueError(f"act config: {k} must be true or false, got {v!r}")
                out[k] = v
            else:
                out[k] = types[k](v)
        return cls(**out)

    def to_dict(self) -> dict[str, Any]:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["pointnet"] = list(self.pointnet)
        return d


def _encoder(c: ACTConfig, layers: int) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(
        c.d_model, c.heads, c.feedforward, c.dropout, batch_first=True, norm_first=True
    )
    return nn.TransformerEncoder(
        layer, layers, norm=nn.LayerNorm(c.d_model), enable_nested_tensor=False
    )


def _embedding(*shape: int) -> nn.Parameter:
    return nn.Parameter(torch.randn(*shape) * 0.02)


class ACTPolicy(nn.Module):
    kind = "act"

    def __init__(self, config: ACTConfig | None = None) -> None:
        super().__init__()
        self.config = c = config or ACTConfig()
        d = c.d_model
        self.norm = Normalization(c.action_dim, c.proprio_dim)
        # the policy (CVAE decoder)
        self.cloud_tokens = CloudTokens(c.n_objects, c.pointnet, d)
        self.proprio_in = nn.Linear(c.proprio_dim, d)
        self.latent_in = nn.Linear(c.latent_dim, d)
        self.obs_pos = _embedding(1, 2 + c.n_objects, d)
        self.encoder = _encoder(c, c.encoder_layers)
        self.queries = _embedding(1, c.chunk, d)
        layer = nn.TransformerDecoderLayer(
            d, c.heads, c.feedforward, c.dropout, batch_first=True, norm_first=True
        )
        self.decoder = nn.TransformerDecoder(layer, c.decoder_layers, norm=nn.LayerNorm(d))
        self.action_out = nn.Linear(d, c.action_dim)
        # the CVAE encoder (training only)
        self.cvae_cls = _embedding(1, 1, d)
        self.cvae_proprio = nn.Linear(c.proprio_dim, d)
        self.cvae_action = nn.Linear(c.action_dim, d)
        self.cvae_pos = _embedding(1, 2 + c.chunk, d)
        self.cvae_encoder = _encoder(c, c.cvae_layers)
        self.latent_out = nn.Linear(d, 2 * c.latent_dim)
        self.last_terms: dict[str, float] = {}

    def config_dict(self) -> dict[str, Any]:
        return self.config.to_dict()

    @classmethod
    def from_config_dict(cls, raw: dict[str, Any]) -> ACTPolicy:
        return cls(ACTConfig.from_dict(raw))

    def fit_normalization(self, data: PolicyDataset) -> None:
        self.norm.fit(data)

    # -- model --------------------------------------------------------------------------
    def _inputs(self, obs: PolicyObservation) -> tuple[torch.Tensor, torch.Tensor]:
        c = self.config
        b = obs.proprio.shape[0]
        if obs.proprio.dim() != 3 or obs.proprio.shape[2] != c.proprio_dim:
            raise ValueError(f"proprio must be (B, T, {c.proprio_dim}), got {obs.proprio.shape}")
        if obs.clouds.dim() != 4 or obs.clouds.shape[:2] != (b, c.n_objects):
            raise ValueError(f"clouds must be (B, {c.n_objects}, N, 3), got {obs.clouds.shape}")
        if not (torch.isfinite(obs.proprio).all() and torch.isfinite(obs.clouds).all()):
            raise ValueError("observation contains NaN or inf")
        dtype = self.norm.proprio_mean.dtype
        prop = self.norm.proprio(obs.proprio[:, -1].to(dtype))  # ACT: the current joints
        return prop, self.norm.clouds(obs.clouds.to(dtype))

    def posterior(
        self, prop: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and log-variance of z from the joints and a normalized chunk (B, chunk, a)."""
        b = prop.shape[0]
        tokens = torch.cat(
            [
                self.cvae_cls.expand(b, -1, -1),
                self.cvae_proprio(prop)[:, None],
                self.cvae_action(actions),
            ],
            dim=1,
        )
        out = self.cvae_encoder(tokens + self.cvae_pos)[:, 0]
        mu, logvar = self.latent_out(out).chunk(2, dim=-1)
        return mu, logvar.clamp(-10, 10)

    def decode(self, prop: torch.Tensor, clouds: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Normalized actions (B, chunk, a) for normalized joints, clouds and z."""
        b = prop.shape[0]
        tokens = torch.cat(
            [self.latent_in(z)[:, None], self.proprio_in(prop)[:, None], self.cloud_tokens(clouds)],
            dim=1,
        )
        memory = self.encoder(tokens + self.obs_pos)
        return self.action_out(self.decoder(self.queries.expand(b, -1, -1), memory))

    def loss(
        self,
        obs: PolicyObservation,
        actions: torch.Tensor,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """actions: target chunks (B, chunk, action_dim) in physical units."""
        c = self.config
        if actions.shape[1:] != (c.chunk, c.action_dim):
            raise ValueError(f"action chunks must be (B, {c.chunk}, {c.action_dim})")
        prop, clouds = self._inputs(obs)
        target = self.norm.actions(actions.to(prop.dtype))
        mu, logvar = self.posterior(prop, target)
        eps = torch.randn(mu.shape, generator=generator, dtype=mu.dtype)
        z = mu + (0.5 * logvar).exp() * eps
        l1 = (self.decode(prop, clouds, z) - target).abs().mean()
        kl = (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp())).sum(-1).mean()
        self.last_terms = {"l1": float(l1.detach()), "kl": float(kl.detach())}
        return l1 + c.kl_weight * kl

    @torch.no_grad()
    def predict_chunk(self, obs: PolicyObservation, generator=None, sampling=None) -> torch.Tensor:
        """Action chunks (B, chunk, action_dim) in physical units (z = 0)."""
        prop, clouds = self._inputs(obs)
        z = torch.zeros(prop.shape[0], self.config.latent_dim, dtype=prop.dtype)
        return self.norm.unactions(self.decode(prop, clouds, z).clamp(-1, 1))
