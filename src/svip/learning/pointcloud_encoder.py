"""An SE(3)-equivariant point-cloud encoder Enc(C_o) from Vector Neuron layers.

Translation: the cloud is centred on its centroid (which is returned, and moves with the
cloud), so the features do not depend on where the cloud is. Rotation: the centred points are
VN features (one 3-vector per point); a k-NN edge layer (features x_j - x_i, x_i and
x_i x x_j of each neighbour j, all rotating with the cloud; the k-NN graph itself depends only
on distances) is averaged over the neighbours, then VN-PointNet layers with a global context
and mean + max pooling give vectors v. With the third moment m = mean |x|^2 x of the centred points
(it points toward the heavier side of an asymmetric object), these and Sigma v, Sigma m
(Sigma the covariance of the centred points; it transforms as R Sigma R^T, so Sigma v rotates
like v, and it hands the network the principal axes) are mixed into C equivariant vectors;
their projections on a learned equivariant frame give D invariant scalars. For a rigid
transform (R, t) of the cloud: centroid -> R c + t, vectors -> R v, invariant -> unchanged.

Gravity. A cloud alone cannot tell up from down: a top camera sees a box's top face and little
of its sides, and the box turned upside down gives the same cloud, so an encoder of the cloud
alone must answer both ways (and a grasp from above cannot be told from one from below). With
`up` (config 1), the encoder also takes the world-up direction u (a unit vector in the cloud's
frame) as an equivariant input: u is a fourth channel of every point's edge features (so the
point layers see each point's height along u and the face it lies on) and a pooled vector of
its own (and Sigma u). The encoder is then equivariant under (R, t) acting on the cloud and u
together: (R C + t, R u) -> (R c + t, R v, invariant). A rotation about u (and any translation)
of the cloud alone is such a joint transform: it leaves u as it is.

A fixed scale (a buffer: the inverse RMS radius of the training clouds) brings the centred
points to unit size; a common scale commutes with rotations.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, NamedTuple

import torch
from torch import nn

from svip.learning.vector_neurons import (
    VNInvariant,
    VNLayerNorm,
    VNLinear,
    VNLinearLeakyReLU,
    VNMaxPool,
)


@dataclass(frozen=True)
class EncoderConfig:
    knn: int = 8
    edge_channels: int = 16
    point_channels: int = 32
    out_channels: int = 16  # equivariant output vectors C
    invariant_dim: int = 64  # invariant output scalars D
    moments: int = 1  # 1: add the cloud's third moment and covariance products (see above)
    up: int = 1  # 1: condition on the world-up direction (see above)

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> EncoderConfig:
        """A config without `up` (checkpoints saved before the up input) has none."""
        return cls(**{"up": 0, **{k: int(v) for k, v in raw.items()}})

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class EncodedCloud(NamedTuple):
    centroid: torch.Tensor  # (B, 3), equivariant (moves with the cloud)
    vectors: torch.Tensor  # (B, C, 3), rotation-equivariant, translation-invariant
    invariant: torch.Tensor  # (B, D), SE(3)-invariant


def check_clouds(cloud: torch.Tensor, min_points: int) -> None:
    if cloud.dim() != 3 or cloud.shape[2] != 3:
        raise ValueError(f"cloud batch must be (B, N, 3), got {tuple(cloud.shape)}")
    if cloud.shape[1] < min_points:
        raise ValueError(f"cloud has {cloud.shape[1]} points, need at least {min_points}")
    if not torch.isfinite(cloud).all():
        raise ValueError("cloud contains NaN or inf")


def subsample_points(
    clouds: torch.Tensor, n: int, generator: torch.Generator | None = None
) -> torch.Tensor:
    """A random subset of n points of every cloud of a batch (B, M, 3), M >= n (training
    augmentation: every batch sees another sampling of the same surfaces)."""
    b, m, _ = clouds.shape
    if m < n:
        raise ValueError(f"clouds have {m} points, need at least {n}")
    if m == n:
        return clouds
    keep = torch.rand(b, m, generator=generator).argsort(-1)[:, :n]
    return torch.gather(clouds, 1, keep.unsqueeze(-1).expand(b, n, 3))


def check_up(up: torch.Tensor, batch: int) -> torch.Tensor:
    """The up direction(s) (3,) or (B, 3) as unit vectors (B, 3)."""
    if up.dim() == 1:
        up = up.unsqueeze(0).expand(batch, 3)
    if up.shape != (batch, 3):
        raise ValueError(f"up must be (3,) or ({batch}, 3), got {tuple(up.shape)}")
    if not torch.isfinite(up).all():
        raise ValueError("up contains NaN or inf")
    norm = torch.linalg.norm(up, dim=-1, keepdim=True)
    if not bool((norm > 1e-6).all()):
        raise ValueError("up must be a non-zero vector")
    return up / norm


def knn_edge_features(points: torch.Tensor, k: int, up: torch.Tensor | None = None) -> torch.Tensor:
    """(B, N, 3) centred points -> VN edge features (B, 3, 3, N, k), or (B, 4, 3, N, k) with
    the up direction (B, 3) as a fourth channel of every edge."""
    dist = torch.cdist(points, points)
    idx = dist.topk(k + 1, dim=-1, largest=False).indices[..., 1:]  # drop the point itself
    b, n, _ = points.shape
    neighbours = torch.gather(
        points.unsqueeze(1).expand(b, n, n, 3), 2, idx.unsqueeze(-1).expand(b, n, k, 3)
    )  # (B, N, k, 3)
    centre = points.unsqueeze(2).expand_as(neighbours)
    cross = torch.linalg.cross(centre, neighbours, dim=-1)
    channels = [neighbours - centre, centre, cross]
    if up is not None:
        channels.append(up[:, None, None, :].expand_as(centre))
    feats = torch.stack(channels, dim=1)  # (B, 3 or 4, N, k, 3)
    return feats.permute(0, 1, 4, 2, 3)


class VNPointCloudEncoder(nn.Module):
    def __init__(self, config: EncoderConfig | None = None) -> None:
        super().__init__()
        self.config = config or EncoderConfig()
        c = self.config
        self.edge = VNLinearLeakyReLU(4 if c.up else 3, c.edge_channels)
        self.point = VNLinearLeakyReLU(c.edge_channels, c.point_channels)
        self.fuse = VNLinearLeakyReLU(2 * c.point_channels, c.point_channels)
        self.norm = VNLayerNorm(c.point_channels)
        self.max_pool = VNMaxPool(c.point_channels)
        pooled = 2 * c.point_channels + (1 if c.up else 0)
        if c.moments:
            pooled = 2 * (pooled + 1)
        self.out = VNLinear(pooled, c.out_channels)
        self.invariant = VNInvariant(c.out_channels)
        self.invariant_mlp = nn.Sequential(
            nn.Linear(3 * c.out_channels, c.invariant_dim),
            nn.Mish(),
            nn.Linear(c.invariant_dim, c.invariant_dim),
        )
        self.register_buffer("cloud_scale", torch.ones(()))

    def fit_normalization(self, clouds: torch.Tensor) -> None:
        """Set the scale to the inverse mean RMS radius of training clouds (B, N, 3)."""
        check_clouds(clouds, 2)
        centred = clouds - clouds.mean(1, keepdim=True)
        rms = centred.pow(2).sum(-1).mean(-1).sqrt().mean()
        if not rms > 0:
            raise ValueError("normalization clouds have zero extent")
        self.cloud_scale.copy_(1.0 / rms)

    def forward(self, cloud: torch.Tensor, up: torch.Tensor | None = None) -> EncodedCloud:
        """Clouds (B, N, 3); up (3,) or (B, 3), the world-up direction in the clouds' frame
        (required when the config conditions on it, refused otherwise)."""
        check_clouds(cloud, self.config.knn + 1)
        if self.config.up and up is None:
            raise ValueError("this encoder is conditioned on the up direction: pass up")
        if not self.config.up and up is not None:
            raise ValueError("this encoder takes no up direction (config up: 0)")
        if up is not None:
            up = check_up(up.to(cloud.dtype), cloud.shape[0])
        centroid = cloud.mean(1)
        points = (cloud - centroid.unsqueeze(1)) * self.cloud_scale
        x = self.edge(knn_edge_features(points, self.config.knn, up)).mean(-1)  # (B, E, 3, N)
        x = self.point(x)
        context = x.mean(-1, keepdim=True).expand_as(x)
        x = self.norm(self.fuse(torch.cat([x, context], dim=1)))
        pooled = torch.cat([x.mean(-1), self.max_pool(x)], dim=1)  # (B, 2P, 3)
        if up is not None:
            pooled = torch.cat([pooled, up.unsqueeze(1)], dim=1)  # (B, 2P + 1, 3)
        if self.config.moments:
            third = (points.pow(2).sum(-1, keepdim=True) * points).mean(1, keepdim=True)
            pooled = torch.cat([pooled, third], dim=1)
            cov = points.transpose(1, 2) @ points / points.shape[1]  # (B, 3, 3), R cov R^T
            pooled = torch.cat([pooled, torch.einsum("bij,bcj->bci", cov, pooled)], dim=1)
        vectors = self.out(pooled)
        invariant = self.invariant_mlp(self.invariant(vectors))
        return EncodedCloud(centroid, vectors, invariant)
