"""The Vector Neuron 1-D U-Net noise predictor for object-centric trajectories tau_o | C_o.

A trajectory is H gripper poses in the frame of the cloud C_o (both given in the same frame,
e.g. the world). Pose h is three 3-vectors: its position relative to the cloud centroid
(divided by a fixed position scale, a buffer) and the first two columns r1, r2 of its rotation
(the 6-D representation, svip.learning.rotation6d). A batch is the VN tensor (B, 3, 3, H):
channels (p, r1, r2), xyz, time. Under a rigid transform (R, t) of the cloud, the transformed
trajectory has p -> R p + t and r_i -> R r_i, which in this tensor is exactly `rotate(x, R)`
(the translation is absorbed by the centroid).

The network eps_theta(x_k, k | Enc(C_o)) is rotation-equivariant: VN temporal convolutions
(no bias), VN layer norms and VN-LeakyReLUs over the time axis, strided VN convolutions down
and linear interpolation up, skip connections by channel concatenation. It is conditioned on
the cloud by the encoder's outputs: the invariant features and the diffusion step (MLP of a
sinusoidal embedding) and invariant features of the position along the trajectory give a
per-channel, per-time-step scale (FiLM without shift: a scalar times a vector is equivariant),
and a vector shift that combines the encoder's equivariant vectors with coefficients from the
same invariants (it rotates with the cloud). The encoder also takes the world-up direction u
(svip.learning.pointcloud_encoder: a cloud alone cannot tell up from down). Hence
eps_theta(R x, k | R C + t, R u) = R eps_theta(x, k | C, u); for a rotation about u, the cloud
alone moves.

Equivariant sampling. Every DDPM/DDIM step is a linear combination of x_k, eps_theta and a
fresh Gaussian draw z (svip.learning.ddpm). If every draw for the transformed cloud is R z
(the initial x_K included), then by induction every iterate is R x_k, and the final sample is
the transformed trajectory: exactly, for the same seed. The samplers therefore take a
`noise_rotation`: the generator's draws are rotated by it before use. For the same-seed test
pass noise_rotation = R with the cloud transformed by (R, t). In service, the identity is used:
isotropic Gaussian noise has the same law as R z, so the distribution of sampled trajectories
for T C_o is the T-image of the one for C_o (equivariance in distribution) without knowing T.
(A canonical frame estimated from the cloud would give same-seed equivariance without being
told R, but it is undefined for symmetric objects such as the box-shaped peg, whose
equivariant features collapse onto the symmetry axis.) The final Gram-Schmidt that turns
(r1, r2) into a rotation matrix commutes with rotations, and no elementwise clipping is used
(clipping coordinates would break equivariance).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import torch
from torch import nn
from torch.nn import functional

from svip.learning.embeddings import step_mlp
from svip.learning.pointcloud_encoder import EncodedCloud, EncoderConfig, VNPointCloudEncoder
from svip.learning.rotation6d import columns_to_matrix
from svip.learning.vector_neurons import (
    VNConv1d,
    VNLayerNorm,
    VNLeakyReLU,
    VNLinear,
    rotate,
)

POSE_CHANNELS = 3  # position, r1, r2


@dataclass(frozen=True)
class VNUNetConfig:
    channels: tuple[int, ...] = (16, 32)
    kernel: int = 3
    step_dim: int = 32
    cond_dim: int = 64
    time_dim: int = 8
    cross: int = 4  # cloud directions crossed with the features in every block (0: none)

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> VNUNetConfig:
        """A config without `cross` (checkpoints saved before it) has none."""
        raw = {"cross": 0, **raw}
        channels = tuple(int(c) for c in raw.pop("channels", cls.channels))
        return cls(channels=channels, **{k: int(v) for k, v in raw.items()})

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["channels"] = list(self.channels)
        return d


def time_features(length: int, dim: int, dtype: torch.dtype) -> torch.Tensor:
    """Invariant features of the position along the trajectory (length, dim): sin and cos of
    pi f u for u in [0, 1] and f = 1..dim/2 (any length, so every U-Net level has them)."""
    u = torch.linspace(0.0, 1.0, length, dtype=dtype).unsqueeze(1)
    f = torch.arange(1, dim // 2 + 1, dtype=dtype).unsqueeze(0)
    return torch.cat([torch.sin(torch.pi * f * u), torch.cos(torch.pi * f * u)], dim=1)


class VNResBlock(nn.Module):
    """Two VN temporal convolutions with conditioning in between, plus a residual connection.

    The conditioning at time step h: every channel is scaled by an invariant
    1 + a(cond) + b(time_h) (FiLM without a shift), and gets a vector shift
    sum_v M(cond, time_h)[o, v] V_v over the cloud's equivariant vectors V, with invariant
    coefficients M = A(cond) + B(time_h). Scalars times vectors, so it is equivariant.

    Cross products (cross > 0): the features also get a channel mix of h_c x D_j, their cross
    products with `cross` directions D = W V learned from the cloud's vectors (the up direction
    among them). R a x R b = R (a x b) for a rotation R, so this stays rotation-equivariant;
    without it every layer also commutes with reflections, and a mirror-symmetric cloud (a box)
    could not tell a grasp from its mirror image (the wrist turned by pi about the approach
    axis): the handedness of the gripper frame, r2 = r3 x r1, needs a cross product.
    """

    def __init__(
        self,
        c_in: int,
        c_out: int,
        cond_dim: int,
        vec_dim: int,
        kernel: int,
        time_dim: int,
        cross: int = 0,
    ) -> None:
        super().__init__()
        self.c_out, self.vec_dim = c_out, vec_dim
        self.conv1 = VNConv1d(c_in, c_out, kernel)
        self.norm1 = VNLayerNorm(c_out)
        self.act1 = VNLeakyReLU(c_out)
        self.scale = nn.Linear(cond_dim, c_out)
        self.time_scale = nn.Linear(time_dim, c_out, bias=False)
        self.mix = nn.Linear(cond_dim, c_out * vec_dim)
        self.time_mix = nn.Linear(time_dim, c_out * vec_dim, bias=False)
        self.conv2 = VNConv1d(c_out, c_out, kernel)
        self.norm2 = VNLayerNorm(c_out)
        self.act2 = VNLeakyReLU(c_out)
        self.skip = VNLinear(c_in, c_out) if c_in != c_out else nn.Identity()
        self.cross = cross
        if cross:
            self.directions = VNLinear(vec_dim, cross)
            self.cross_mix = VNLinear(c_out * cross, c_out)

    def crossed(self, h: torch.Tensor, vectors: torch.Tensor) -> torch.Tensor:
        """Channel mix of every feature (B, O, 3, H) crossed with every learned direction."""
        d = self.directions(vectors)  # (B, K, 3)
        b, o, _, length = h.shape
        pairs = torch.linalg.cross(
            h.unsqueeze(2).expand(b, o, self.cross, 3, length),
            d[:, None, :, :, None].expand(b, o, self.cross, 3, length),
            dim=3,
        )  # (B, O, K, 3, H)
        return self.cross_mix(pairs.reshape(b, o * self.cross, 3, length))

    def forward(
        self, x: torch.Tensor, cond: torch.Tensor, vectors: torch.Tensor, time: torch.Tensor
    ) -> torch.Tensor:
        b, length = x.shape[0], time.shape[0]
        h = self.act1(self.norm1(self.conv1(x)))  # (B, O, 3, H)
        scale = 1 + self.scale(cond)[:, :, None] + self.time_scale(time).T[None]  # (B, O, H)
        mix = self.mix(cond).reshape(b, self.c_out, self.vec_dim, 1) + self.time_mix(time).reshape(
            length, self.c_out, self.vec_dim
        ).permute(1, 2, 0).unsqueeze(0)
        shift = torch.einsum("bovh,bvd->bodh", mix, vectors)
        h = h * scale[:, :, None, :] + shift
        if self.cross:
            h = h + self.crossed(h, vectors)
        h = self.act2(self.norm2(self.conv2(h)))
        return h + self.skip(x)


def _upsample(x: torch.Tensor, length: int) -> torch.Tensor:
    b, c, d, h = x.shape
    y = functional.interpolate(x.reshape(b, c * d, h), size=length, mode="linear")
    return y.reshape(b, c, d, length)


class VNUNet(nn.Module):
    """(B, in_channels, 3, H) -> (B, in_channels, 3, H) given invariant (B, cond_dim) and
    equivariant (B, vec_dim, 3) conditioning. Any H >= 1."""

    def __init__(self, config: VNUNetConfig, in_channels: int, vec_dim: int) -> None:
        super().__init__()
        c = config
        self.down = nn.ModuleList()
        self.downsample = nn.ModuleList()
        prev = in_channels
        for i, ch in enumerate(c.channels):
            self.down.append(
                VNResBlock(prev, ch, c.cond_dim, vec_dim, c.kernel, c.time_dim, c.cross)
            )
            if i + 1 < len(c.channels):
                self.downsample.append(VNConv1d(ch, ch, 3, stride=2))
            prev = ch
        self.mid = VNResBlock(prev, prev, c.cond_dim, vec_dim, c.kernel, c.time_dim, c.cross)
        self.up = nn.ModuleList()
        for ch in reversed(c.channels[:-1]):
            self.up.append(
                VNResBlock(prev + ch, ch, c.cond_dim, vec_dim, c.kernel, c.time_dim, c.cross)
            )
            prev = ch
        self.out = VNConv1d(prev, in_channels, 1)
        self.time_dim = c.time_dim

    def forward(self, x: torch.Tensor, cond: torch.Tensor, vectors: torch.Tensor) -> torch.Tensor:
        def time(t: torch.Tensor) -> torch.Tensor:
            return time_features(t.shape[-1], self.time_dim, t.dtype)

        skips = []
        for i, block in enumerate(self.down):
            x = block(x, cond, vectors, time(x))
            if i < len(self.downsample):
                skips.append(x)
                x = self.downsample[i](x)
        x = self.mid(x, cond, vectors, time(x))
        for block in self.up:
            skip = skips.pop()
            x = torch.cat([_upsample(x, skip.shape[-1]), skip], dim=1)
            x = block(x, cond, vectors, time(x))
        return self.out(x)


@dataclass(frozen=True)
class TrajectoryModelConfig:
    horizon: int = 16
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    unet: VNUNetConfig = field(default_factory=VNUNetConfig)

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> TrajectoryModelConfig:
        return cls(
            horizon=int(raw.get("horizon", cls.horizon)),
            encoder=EncoderConfig.from_dict(raw.get("encoder", {})),
            unet=VNUNetConfig.from_dict(raw.get("unet", {})),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "horizon": self.horizon,
            "encoder": self.encoder.to_dict(),
            "unet": self.unet.to_dict(),
        }


class TrajectoryDenoiser(nn.Module):
    """eps_theta(x_k, k | C_o): the VN encoder of the cloud and the VN U-Net.

    `cond` is an EncodedCloud (to encode once and reuse it over the sampling steps), a pair
    (clouds (B, N, 3), up (3,) or (B, 3)), or a cloud batch alone for an encoder without the
    up input. x is the normalized VN trajectory (B, 3, 3, H), see `trajectory_to_vn`.
    """

    def __init__(self, config: TrajectoryModelConfig | None = None) -> None:
        super().__init__()
        self.config = config or TrajectoryModelConfig()
        c = self.config
        self.encoder = VNPointCloudEncoder(c.encoder)
        self.step_encoder = step_mlp(c.unet.step_dim, c.unet.cond_dim)
        self.cond = nn.Sequential(
            nn.Linear(c.encoder.invariant_dim + c.unet.cond_dim, c.unet.cond_dim),
            nn.Mish(),
            nn.Linear(c.unet.cond_dim, c.unet.cond_dim),
        )
        self.unet = VNUNet(c.unet, POSE_CHANNELS, c.encoder.out_channels)
        self.register_buffer("position_scale", torch.ones(()))

    def encode(self, cloud: torch.Tensor, up: torch.Tensor | None = None) -> EncodedCloud:
        return self.encoder(cloud, up)

    def forward(self, x: torch.Tensor, k: torch.Tensor, cond: Any) -> torch.Tensor:
        if x.dim() != 4 or x.shape[1:3] != (POSE_CHANNELS, 3):
            raise ValueError(f"trajectory batch must be (B, 3, 3, H), got {tuple(x.shape)}")
        if isinstance(cond, EncodedCloud):
            enc = cond
        elif isinstance(cond, tuple):
            enc = self.encode(*cond)
        else:
            enc = self.encode(cond)
        if enc.vectors.shape[0] != x.shape[0]:
            raise ValueError(f"{enc.vectors.shape[0]} clouds for {x.shape[0]} trajectories")
        c = self.cond(torch.cat([enc.invariant, self.step_encoder(k)], dim=-1))
        return self.unet(x, c, enc.vectors)

    def fit_normalization(self, clouds: torch.Tensor, positions: torch.Tensor) -> None:
        """Cloud scale from clouds (B, N, 3); position scale: RMS distance of the trajectory
        positions (B, H, 3) from their cloud's centroid."""
        self.encoder.fit_normalization(clouds)
        rel = positions - clouds.mean(1, keepdim=True)
        rms = rel.pow(2).sum(-1).mean().sqrt()
        if not rms > 0:
            raise ValueError("trajectory positions coincide with the cloud centroids")
        self.position_scale.copy_(rms)


def trajectory_to_vn(
    positions: torch.Tensor, rotations: torch.Tensor, centroid: torch.Tensor, scale: torch.Tensor
) -> torch.Tensor:
    """Positions (B, H, 3) and rotations (B, H, 3, 3) -> normalized VN tensor (B, 3, 3, H)."""
    if positions.dim() != 3 or positions.shape[-1] != 3:
        raise ValueError(f"positions must be (B, H, 3), got {tuple(positions.shape)}")
    if rotations.shape != (*positions.shape, 3):
        raise ValueError(f"rotations must be (B, H, 3, 3), got {tuple(rotations.shape)}")
    rel = (positions - centroid.unsqueeze(1)) / scale
    x = torch.stack([rel, rotations[..., :, 0], rotations[..., :, 1]], dim=1)  # (B, 3, H, 3)
    return x.permute(0, 1, 3, 2).contiguous()


def vn_to_trajectory(
    x: torch.Tensor, centroid: torch.Tensor, scale: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Normalized VN tensor (B, 3, 3, H) -> positions (B, H, 3), rotations (B, H, 3, 3)."""
    v = x.permute(0, 1, 3, 2)  # (B, 3, H, 3)
    positions = v[:, 0] * scale + centroid.unsqueeze(1)
    return positions, columns_to_matrix(v[:, 1], v[:, 2])


def rotation_noise(rotation: torch.Tensor | None):
    """The noise transform of an equivariant sampling run: z -> R z on the VN axis."""
    if rotation is None:
        return None
    r = torch.as_tensor(rotation)
    if r.shape != (3, 3):
        raise ValueError(f"noise rotation must be (3, 3), got {tuple(r.shape)}")
    return lambda z: rotate(z, r)
