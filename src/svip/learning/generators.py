"""The switching-condition generators phi of a skill (paper Section III-B), each a DDPM:

- QGenerator: P(q), q = <q_pre, q_eff>, unconditional (ScoreMLP);
- TauGenerator: P(tau_o | C_o), the object-centric trajectory given the object's cloud and
  the world-up direction (TrajectoryDenoiser: VN encoder + VN U-Net), SE(3)-equivariant under
  a rigid transform of the cloud and the up direction together.

Both keep their data normalization in buffers and take physical units in and out. Samples are
reproducible from a torch.Generator. Both are nn.Modules with `kind`, `config_dict()` and
`from_config_dict()` so that svip.learning.checkpoint can save and rebuild them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import torch
from torch import nn

from svip.learning.ddpm import DDPM, METHODS, DiffusionConfig
from svip.learning.pointcloud_encoder import check_clouds, subsample_points
from svip.learning.score_mlp import ScoreMLP, ScoreMLPConfig
from svip.learning.vn_unet import (
    TrajectoryDenoiser,
    TrajectoryModelConfig,
    rotation_noise,
    trajectory_to_vn,
    vn_to_trajectory,
)


@dataclass(frozen=True)
class SamplingConfig:
    method: str = "ddim"
    steps: int | None = 20  # None: all diffusion steps
    eta: float = 1.0  # 1: stochastic DDIM (closest to ancestral), 0: deterministic

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"unknown sampling method {self.method!r}; known: {METHODS}")

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> SamplingConfig:
        steps = raw.get("steps", cls.steps)
        return cls(
            method=str(raw.get("method", cls.method)),
            steps=None if steps is None else int(steps),
            eta=float(raw.get("eta", cls.eta)),
        )

    def to_dict(self) -> dict[str, Any]:
        return {"method": self.method, "steps": self.steps, "eta": self.eta}


class PoseTrajectories(NamedTuple):
    positions: torch.Tensor  # (B, H, 3)
    rotations: torch.Tensor  # (B, H, 3, 3)


def _check_finite(x: torch.Tensor, what: str) -> None:
    if not torch.isfinite(x).all():
        raise ValueError(f"{what} contains NaN or inf")


@dataclass(frozen=True)
class QGeneratorConfig:
    model: ScoreMLPConfig = field(default_factory=ScoreMLPConfig)
    diffusion: DiffusionConfig = field(default_factory=lambda: DiffusionConfig(clip_sample=4.0))
    sampling: SamplingConfig = field(default_factory=SamplingConfig)

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> QGeneratorConfig:
        return cls(
            ScoreMLPConfig.from_dict(raw.get("model", {})),
            DiffusionConfig.from_dict(raw.get("diffusion", {})),
            SamplingConfig.from_dict(raw.get("sampling", {})),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.model.to_dict(),
            "diffusion": self.diffusion.to_dict(),
            "sampling": self.sampling.to_dict(),
        }


class QGenerator(nn.Module):
    kind = "q_generator"

    def __init__(self, config: QGeneratorConfig | None = None) -> None:
        super().__init__()
        self.config = config or QGeneratorConfig()
        self.net = ScoreMLP(self.config.model)
        self.diffusion = DDPM(self.config.diffusion)

    @property
    def dim(self) -> int:
        return self.config.model.dim

    def config_dict(self) -> dict[str, Any]:
        return self.config.to_dict()

    @classmethod
    def from_config_dict(cls, raw: dict[str, Any]) -> QGenerator:
        return cls(QGeneratorConfig.from_dict(raw))

    def check_q(self, q: torch.Tensor) -> None:
        if q.dim() != 2 or q.shape[1] != self.dim:
            raise ValueError(f"q batch must be (B, {self.dim}), got {tuple(q.shape)}")
        _check_finite(q, "q batch")

    def fit_normalization(self, q: torch.Tensor) -> None:
        self.check_q(q)
        self.net.fit_normalization(q)

    def loss(self, q: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        self.check_q(q)
        return self.diffusion.loss(self.net, self.net.normalize(q), None, generator)

    def clip_x0(self, x0: torch.Tensor) -> torch.Tensor:
        """The elementwise clip of predicted x_0 (normalized units) from the config, if any."""
        c = self.config.diffusion.clip_sample
        return x0 if c is None else x0.clamp(-c, c)

    @torch.no_grad()
    def sample(
        self,
        n: int,
        generator: torch.Generator | None = None,
        sampling: SamplingConfig | None = None,
    ) -> torch.Tensor:
        """n samples of q (n, dim) in physical units."""
        if n < 1:
            raise ValueError(f"number of samples must be >= 1, got {n}")
        s = sampling or self.config.sampling
        dtype = self.net.data_mean.dtype
        x = self.diffusion.sample(
            self.net, (n, self.dim), None, generator, s.steps, s.method, s.eta,
            dtype=dtype, x0_transform=self.clip_x0,
        )  # fmt: skip
        return self.net.denormalize(x)


@dataclass(frozen=True)
class TauGeneratorConfig:
    """The network predicts x_0 by default (diffusion.prediction "sample"; the noise estimate
    follows exactly, see DDPM.to_eps): with a few thousand CPU steps on a toy grasp data set it
    was several times more accurate than the noise-predicting variant.

    clip_norm: predicted x_0 vectors (normalized units: positions over the position scale,
    rotation columns of norm 1) are shortened to at most this norm, an equivariant clip;
    elementwise clip_sample is refused (it would break equivariance).

    world_up: the up direction (against gravity) of the frame the clouds and trajectories are
    given in (the cell's world: +z); the encoder's up input unless a call passes another."""

    model: TrajectoryModelConfig = field(default_factory=TrajectoryModelConfig)
    diffusion: DiffusionConfig = field(default_factory=lambda: DiffusionConfig(prediction="sample"))
    sampling: SamplingConfig = field(default_factory=SamplingConfig)
    clip_norm: float | None = 4.0
    cloud_points: int | None = 64  # points per cloud (a random subset); None: all of them
    world_up: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        if len(self.world_up) != 3 or not any(abs(float(v)) > 0 for v in self.world_up):
            raise ValueError(
                f"tau generator: world_up must be a non-zero 3-vector, got {self.world_up}"
            )
        if self.cloud_points is not None and self.cloud_points <= self.model.encoder.knn:
            knn = self.model.encoder.knn
            raise ValueError(f"tau generator: cloud_points must exceed knn ({knn})")
        if self.diffusion.clip_sample is not None:
            raise ValueError(
                "tau generator: clip_sample must be null (clipping breaks equivariance)"
            )
        if self.clip_norm is not None and not self.clip_norm > 0:
            raise ValueError(
                f"tau generator: clip_norm must be positive or null, got {self.clip_norm}"
            )

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> TauGeneratorConfig:
        clip = raw.get("clip_norm", cls.clip_norm)
        points = raw.get("cloud_points", cls.cloud_points)
        return cls(
            TrajectoryModelConfig.from_dict(raw.get("model", {})),
            DiffusionConfig.from_dict(raw.get("diffusion", {})),
            SamplingConfig.from_dict(raw.get("sampling", {})),
            None if clip is None else float(clip),
            None if points is None else int(points),
            tuple(float(v) for v in raw.get("world_up", cls.world_up)),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.model.to_dict(),
            "diffusion": self.diffusion.to_dict(),
            "sampling": self.sampling.to_dict(),
            "clip_norm": self.clip_norm,
            "cloud_points": self.cloud_points,
            "world_up": list(self.world_up),
        }


class TauGenerator(nn.Module):
    """P(tau_o | C_o). Clouds (N, 3) or (B, N, 3), trajectories and the up direction share
    one frame; `up` (3,) (or (B, 3) in training) defaults to the config's world_up."""

    kind = "tau_generator"

    def __init__(self, config: TauGeneratorConfig | None = None) -> None:
        super().__init__()
        self.config = config or TauGeneratorConfig()
        self.net = TrajectoryDenoiser(self.config.model)
        self.diffusion = DDPM(self.config.diffusion)

    @property
    def horizon(self) -> int:
        return self.config.model.horizon

    def config_dict(self) -> dict[str, Any]:
        return self.config.to_dict()

    @classmethod
    def from_config_dict(cls, raw: dict[str, Any]) -> TauGenerator:
        return cls(TauGeneratorConfig.from_dict(raw))

    def _check(self, clouds: torch.Tensor, traj: PoseTrajectories) -> None:
        check_clouds(clouds, self.config.model.encoder.knn + 1)
        b, h = clouds.shape[0], self.horizon
        if traj.positions.shape != (b, h, 3) or traj.rotations.shape != (b, h, 3, 3):
            raise ValueError(
                f"trajectories must be positions ({b}, {h}, 3) and rotations ({b}, {h}, 3, 3), "
                f"got {tuple(traj.positions.shape)} and {tuple(traj.rotations.shape)}"
            )
        _check_finite(traj.positions, "trajectory positions")
        _check_finite(traj.rotations, "trajectory rotations")

    def fit_normalization(self, clouds: torch.Tensor, traj: PoseTrajectories) -> None:
        self._check(clouds, traj)
        self.net.fit_normalization(clouds, traj.positions)

    @property
    def uses_up(self) -> bool:
        return bool(self.config.model.encoder.up)

    def up_vector(self, up: Any, dtype: torch.dtype) -> torch.Tensor | None:
        """The encoder's up input: `up` or the config's world_up (None for an encoder without
        the up input, which refuses an explicit one)."""
        if not self.uses_up:
            if up is not None:
                raise ValueError("this tau generator was trained without the up input")
            return None
        raw = self.config.world_up if up is None else up
        return torch.as_tensor(raw, dtype=dtype)

    def encode(self, clouds: torch.Tensor, up: Any = None):
        """EncodedCloud of a cloud batch (B, N, 3) with the up direction."""
        return self.net.encode(clouds, self.up_vector(up, clouds.dtype))

    def to_vn(self, clouds: torch.Tensor, traj: PoseTrajectories) -> torch.Tensor:
        centroid = clouds.mean(1)
        return trajectory_to_vn(traj.positions, traj.rotations, centroid, self.net.position_scale)

    def loss(
        self,
        clouds: torch.Tensor,
        traj: PoseTrajectories,
        generator: torch.Generator | None = None,
        up: Any = None,
    ) -> torch.Tensor:
        self._check(clouds, traj)
        enc = self.encode(clouds, up)
        return self.diffusion.loss(self.net, self.to_vn(clouds, traj), enc, generator)

    def subsample(self, clouds: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
        """A random subset of cloud_points points of each cloud (B, M, 3), if M is larger."""
        n = self.config.cloud_points
        if n is None or clouds.shape[1] <= n:
            return clouds
        return subsample_points(clouds, n, generator)

    def encode_repeated(self, cloud: torch.Tensor, n: int, generator=None, up: Any = None):
        """Encode one cloud (N, 3) (subsampled to cloud_points with the generator) with the up
        direction (3,) and repeat its features for n samples."""
        if cloud.dim() != 2:
            raise ValueError(f"cloud must be (N, 3), got {tuple(cloud.shape)}")
        cloud = self.subsample(cloud.unsqueeze(0).to(self.net.position_scale.dtype), generator)
        enc = self.encode(cloud, up)
        return type(enc)(*(t.expand(n, *t.shape[1:]) for t in enc))

    def clip_x0(self, x0: torch.Tensor) -> torch.Tensor:
        """Shorten every predicted 3-vector to at most clip_norm (commutes with rotations)."""
        c = self.config.clip_norm
        if c is None:
            return x0
        norm = torch.linalg.norm(x0, dim=2, keepdim=True)
        return x0 * torch.clamp(c / norm.clamp_min(1e-12), max=1.0)

    def vn_shape(self, n: int) -> tuple[int, int, int, int]:
        return (n, 3, 3, self.horizon)

    def decode(self, x: torch.Tensor, centroid: torch.Tensor) -> PoseTrajectories:
        positions, rotations = vn_to_trajectory(x, centroid, self.net.position_scale)
        return PoseTrajectories(positions, rotations)

    @torch.no_grad()
    def sample(
        self,
        cloud: torch.Tensor,
        n: int,
        generator: torch.Generator | None = None,
        sampling: SamplingConfig | None = None,
        noise_rotation: torch.Tensor | None = None,
        up: Any = None,
    ) -> PoseTrajectories:
        """n trajectories for one cloud (M, 3) and the up direction (3,) (the config's
        world_up by default; cloud, up and trajectories in one frame). The generator draws the
        cloud's point subset first, then the noise. See svip.learning.vn_unet for
        noise_rotation: with the cloud and up transformed by (R, t) and noise_rotation R, the
        same seed gives the transformed trajectories."""
        if n < 1:
            raise ValueError(f"number of samples must be >= 1, got {n}")
        s = sampling or self.config.sampling
        enc = self.encode_repeated(cloud, n, generator, up)
        x = self.diffusion.sample(
            self.net,
            self.vn_shape(n),
            enc,
            generator,
            s.steps,
            s.method,
            s.eta,
            noise_transform=rotation_noise(noise_rotation),
            dtype=enc.vectors.dtype,
            x0_transform=self.clip_x0,
        )
        return self.decode(x, enc.centroid)
