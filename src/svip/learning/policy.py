"""The learned bimanual visuomotor policy pi of the contact-rich segment (Diffusion Policy
style): from proprioception and perception, an action chunk of H steps, executed receding-
horizon (the first `execute` actions, then a new chunk).

Observation: the 14 joint positions of the last `obs_history` steps, and the segmented clouds
of the manipulated objects (peg and socket) in the world frame. Perception choice: a small
shared PointNet (per-point MLP with an object one-hot, max pooling) per object, plus each
cloud's centroid, in world coordinates. World-frame geometry is what the insertion needs (where
the peg's tip is relative to the socket's opening); invariant VN features would discard exactly
that, and a depth CNN costs far more on a CPU for the same information once the clouds are
segmented.

Heads, behind one interface (`loss`, `predict_chunk`):
- "diffusion" (default): a conditional 1-D temporal U-Net denoiser over the chunk (B, 14, H),
  DDPM training, DDIM sampling with few steps. It predicts the clean chunk ("sample"
  prediction, an option of Diffusion Policy) rather than the noise: on CPU budgets of a few
  thousand steps the noise-predicting variant had not yet learned to use the observation
  (replay error of the whole action range on a 20-step toy episode after 2000 steps, where
  "sample" reaches a few percent in 600);
- "regression": a deterministic MLP from the observation features to the chunk (MSE), cheaper
  and with no sampling noise.
Actions are normalized to [-1, 1] per dimension by the training range, proprioception by mean
and standard deviation, clouds by a mean point and one common scale (buffers).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torch import nn

from svip.action_layout import ACTION_SIZE
from svip.learning.ddpm import DDPM, DiffusionConfig
from svip.learning.generators import SamplingConfig
from svip.learning.policy_data import PolicyDataset, PolicyObservation, resample_cloud
from svip.learning.policy_features import object_features, point_mlp, policy_statistics
from svip.learning.temporal_unet import ConditionalUNet1D

HEADS = ("diffusion", "regression")


def _ints(v: Any) -> tuple[int, ...]:
    return tuple(int(x) for x in v)


@dataclass(frozen=True)
class PolicyConfig:
    head: str = "diffusion"
    action_dim: int = ACTION_SIZE
    proprio_dim: int = ACTION_SIZE
    obs_history: int = 2
    horizon: int = 16
    execute: int = 8
    n_objects: int = 2
    cloud_points: int = 64
    pointnet: tuple[int, ...] = (64, 128)
    feature_dim: int = 128
    unet_channels: tuple[int, ...] = (48, 96)
    kernel: int = 5
    step_dim: int = 64
    regression_hidden: int = 512
    diffusion: DiffusionConfig = field(
        default_factory=lambda: DiffusionConfig(steps=100, clip_sample=1.0, prediction="sample")
    )
    sampling: SamplingConfig = field(default_factory=lambda: SamplingConfig("ddim", 10, 0.0))

    def __post_init__(self) -> None:
        if self.head not in HEADS:
            raise ValueError(f"unknown policy head {self.head!r}; known: {HEADS}")
        if not 1 <= self.execute <= self.horizon:
            raise ValueError(f"execute must be in 1..horizon ({self.horizon}), got {self.execute}")
        if self.obs_history < 1 or self.n_objects < 1 or self.cloud_points < 1:
            raise ValueError("obs_history, n_objects and cloud_points must be >= 1")

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> PolicyConfig:
        raw = dict(raw)
        tuples = {"pointnet", "unet_channels"}
        unknown = set(raw) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"policy config: unknown keys {sorted(unknown)}")
        out: dict[str, Any] = {}
        for k, v in raw.items():
            if k == "diffusion":
                out[k] = DiffusionConfig.from_dict(v)
            elif k == "sampling":
                out[k] = SamplingConfig.from_dict(v)
            elif k in tuples:
                out[k] = _ints(v)
            elif k == "head":
                out[k] = str(v)
            else:
                out[k] = int(v)
        return cls(**out)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["pointnet"], d["unet_channels"] = list(self.pointnet), list(self.unet_channels)
        d["diffusion"], d["sampling"] = self.diffusion.to_dict(), self.sampling.to_dict()
        return d


class CloudEncoder(nn.Module):
    """Shared PointNet over each object's cloud (normalized, world frame) + its centroid."""

    def __init__(self, n_objects: int, widths: tuple[int, ...], out_dim: int) -> None:
        super().__init__()
        self.point_mlp, width = point_mlp(n_objects, widths)
        self.out = nn.Sequential(nn.Linear(n_objects * (width + 3), out_dim), nn.Mish())
        self.register_buffer("one_hot", torch.eye(n_objects), persistent=False)

    def forward(self, clouds: torch.Tensor) -> torch.Tensor:
        feats = object_features(self.point_mlp, self.one_hot, clouds)
        return self.out(feats.reshape(clouds.shape[0], -1))


class BimanualPolicy(nn.Module):
    kind = "policy"

    def __init__(self, config: PolicyConfig | None = None) -> None:
        super().__init__()
        self.config = config or PolicyConfig()
        c = self.config
        self.cloud_encoder = CloudEncoder(c.n_objects, c.pointnet, c.feature_dim)
        cond_dim = c.feature_dim + c.obs_history * c.proprio_dim
        if c.head == "diffusion":
            self.head = ConditionalUNet1D(
                c.action_dim, cond_dim, c.unet_channels, c.kernel, c.step_dim
            )
        else:
            h = c.regression_hidden
            self.head = nn.Sequential(
                nn.Linear(cond_dim, h), nn.Mish(), nn.Linear(h, h), nn.Mish(),
                nn.Linear(h, c.horizon * c.action_dim),
            )  # fmt: skip
        self.diffusion = DDPM(c.diffusion)
        self.register_buffer("action_low", -torch.ones(c.action_dim))
        self.register_buffer("action_high", torch.ones(c.action_dim))
        self.register_buffer("proprio_mean", torch.zeros(c.proprio_dim))
        self.register_buffer("proprio_std", torch.ones(c.proprio_dim))
        self.register_buffer("cloud_mean", torch.zeros(3))
        self.register_buffer("cloud_std", torch.ones(()))

    def config_dict(self) -> dict[str, Any]:
        return self.config.to_dict()

    @classmethod
    def from_config_dict(cls, raw: dict[str, Any]) -> BimanualPolicy:
        return cls(PolicyConfig.from_dict(raw))

    # -- normalization ------------------------------------------------------------------
    @torch.no_grad()
    def fit_normalization(self, data: PolicyDataset, min_range: float = 1e-2) -> None:
        for name, value in policy_statistics(data, min_range).items():
            getattr(self, name).copy_(value)

    def normalize_actions(self, a: torch.Tensor) -> torch.Tensor:
        return 2 * (a - self.action_low) / (self.action_high - self.action_low) - 1

    def denormalize_actions(self, x: torch.Tensor) -> torch.Tensor:
        return (x + 1) / 2 * (self.action_high - self.action_low) + self.action_low

    # -- model --------------------------------------------------------------------------
    def _check(self, obs: PolicyObservation) -> None:
        c = self.config
        b = obs.proprio.shape[0]
        if obs.proprio.shape != (b, c.obs_history, c.proprio_dim):
            raise ValueError(
                f"proprio must be (B, {c.obs_history}, {c.proprio_dim}), "
                f"got {tuple(obs.proprio.shape)}"
            )
        if obs.clouds.dim() != 4 or obs.clouds.shape[0] != b or obs.clouds.shape[1] != c.n_objects:
            raise ValueError(
                f"clouds must be (B, {c.n_objects}, N, 3), got {tuple(obs.clouds.shape)}"
            )
        if not (torch.isfinite(obs.proprio).all() and torch.isfinite(obs.clouds).all()):
            raise ValueError("observation contains NaN or inf")

    def encode(self, obs: PolicyObservation) -> torch.Tensor:
        self._check(obs)
        dtype = self.proprio_mean.dtype
        clouds = (obs.clouds.to(dtype) - self.cloud_mean) / self.cloud_std
        prop = (obs.proprio.to(dtype) - self.proprio_mean) / self.proprio_std
        return torch.cat([self.cloud_encoder(clouds), prop.flatten(1)], dim=-1)

    def loss(
        self,
        obs: PolicyObservation,
        actions: torch.Tensor,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """actions: target chunks (B, H, action_dim) in physical units."""
        c = self.config
        if actions.shape[1:] != (c.horizon, c.action_dim):
            raise ValueError(f"action chunks must be (B, {c.horizon}, {c.action_dim})")
        cond = self.encode(obs)
        target = self.normalize_actions(actions.to(cond.dtype))
        if c.head == "regression":
            pred = self.head(cond).reshape(-1, c.horizon, c.action_dim)
            return nn.functional.mse_loss(pred, target)
        return self.diffusion.loss(self.head, target.transpose(1, 2), cond, generator)

    @torch.no_grad()
    def predict_chunk(
        self,
        obs: PolicyObservation,
        generator: torch.Generator | None = None,
        sampling: SamplingConfig | None = None,
    ) -> torch.Tensor:
        """Action chunks (B, H, action_dim) in physical units."""
        c = self.config
        cond = self.encode(obs)
        if c.head == "regression":
            x = self.head(cond).reshape(-1, c.horizon, c.action_dim)
        else:
            s = sampling or c.sampling
            shape = (cond.shape[0], c.action_dim, c.horizon)
            x = self.diffusion.sample(
                self.head, shape, cond, generator, s.steps, s.method, s.eta, dtype=cond.dtype
            ).transpose(1, 2)
        return self.denormalize_actions(x.clamp(-1, 1))


class PolicyRunner:
    """Runs the policy at the control rate: keeps the proprioception history and the queue of
    actions still to execute; each call returns the next action (a new chunk is predicted
    when the queue is empty, and its first `execute` actions are queued)."""

    def __init__(
        self,
        policy: BimanualPolicy,
        seed: int = 0,
        execute: int | None = None,
        sampling: SamplingConfig | None = None,
    ) -> None:
        self.policy = policy.eval()
        c = policy.config
        self.execute = c.execute if execute is None else int(execute)
        if not 1 <= self.execute <= c.horizon:
            raise ValueError(f"execute must be in 1..{c.horizon}, got {self.execute}")
        self.sampling = sampling
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        """Forget the history and queued actions (start of a new execution)."""
        if seed is not None:
            self.seed = int(seed)
        self.generator = torch.Generator().manual_seed(self.seed)
        self.rng = np.random.default_rng(self.seed)
        self.history: deque[np.ndarray] = deque(maxlen=self.policy.config.obs_history)
        self.queue: deque[np.ndarray] = deque()
        self.chunks = 0

    def _clouds(self, clouds: Sequence[np.ndarray]) -> np.ndarray:
        c = self.policy.config
        if len(clouds) != c.n_objects:
            raise ValueError(f"expected {c.n_objects} object clouds, got {len(clouds)}")
        return np.stack([resample_cloud(p, c.cloud_points, self.rng) for p in clouds])

    def step(self, proprio: np.ndarray, clouds: Sequence[np.ndarray]) -> np.ndarray:
        """The next action (action_dim,) for the current joint positions and object clouds
        (one (M_i, 3) world-frame array per object; resampled here)."""
        c = self.policy.config
        proprio = np.asarray(proprio, dtype=np.float32).reshape(-1)
        if proprio.shape != (c.proprio_dim,) or not np.all(np.isfinite(proprio)):
            raise ValueError(f"proprio must be {c.proprio_dim} finite numbers, got {proprio.shape}")
        if not self.history:
            self.history.extend([proprio] * c.obs_history)
        else:
            self.history.append(proprio)
        if not self.queue:
            obs = PolicyObservation(
                torch.from_numpy(np.stack(self.history))[None],
                torch.from_numpy(self._clouds(clouds))[None],
            )
            chunk = self.policy.predict_chunk(obs, self.generator, self.sampling)[0].numpy()
            self.queue.extend(chunk[: self.execute])
            self.chunks += 1
        return self.queue.popleft().astype(np.float64)
