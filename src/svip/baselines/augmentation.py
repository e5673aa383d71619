"""Training-time augmentation of the baselines' object clouds (baselines.yaml `<name>.augment`),
in the manner of 3D Diffusion Policy and the point-cloud policies after it: per-point jitter,
random point dropout (the dropped points replaced by copies of kept ones, so that every cloud
keeps its size) and a small random rigid shift of each window's clouds. The joints and the
action labels are left as recorded.

Which shifts are consistent with the labels. The actions are absolute joint commands recorded
for the objects where they really were. Moving a cloud without moving the labels teaches "for
the object here, do what was done for it there", so a shift is only right when it is smaller
than what the demonstrated motion tolerates anyway: the perceived cloud's own error against the
true pose (a few millimetres with the realistic profile) and the grasp's slack (the open fingers
around the peg, the socket's mouth around the peg's tip). Shifts of that size make the policy
insensitive to perception's error, which is what it meets at test time. A shift of the size of
the out-of-distribution placements (centimetres and more) is not consistent: the labels would
say to grasp beside the object; lifting the policy there needs new labels (the trajectory
re-targeted to the shifted pose through IK, or more demonstrations), not augmentation.
- One shift per window and object, the same for all of its points: a rigid move, not a
  deformation (the jitter is the per-point part).
- The peg and the socket are shifted independently: each is grasped by its own arm, and
  perception errs on each on its own.
- No vertical shift by default: both objects rest on the table, whose height the joints imply
  and the clouds agree with; a cloud in the air or under the table is not a state the cell has.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from svip.config import ConfigError


@dataclass(frozen=True)
class CloudAugmentation:
    jitter_m: float = 0.0  # std of the per-point Gaussian noise (m), clipped at 3 std
    dropout: float = 0.0  # at most this fraction of each cloud's points replaced (uniform 0..)
    shift_xy_m: float = 0.0  # rigid shift per window and object, uniform in +-shift_xy_m (m)
    shift_z_m: float = 0.0  # the same, vertically

    def __post_init__(self) -> None:
        for name in ("jitter_m", "shift_xy_m", "shift_z_m"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"augment.{name} must be >= 0, got {getattr(self, name)}")
        if not 0 <= self.dropout < 1:
            raise ValueError(f"augment.dropout must be in [0, 1), got {self.dropout}")

    @classmethod
    def from_dict(cls, raw: dict[str, Any] | None, where: str = "augment") -> CloudAugmentation:
        raw = dict(raw or {})
        unknown = set(raw) - set(cls.__dataclass_fields__)
        if unknown:
            raise ConfigError(f"{where}: unknown keys {sorted(unknown)}")
        try:
            return cls(**{k: float(v) for k, v in raw.items()})
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{where}: {exc}") from exc

    @property
    def active(self) -> bool:
        return any((self.jitter_m, self.dropout, self.shift_xy_m, self.shift_z_m))

    def __call__(self, clouds: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        """clouds (B, n_objects, N, 3) -> the augmented copy (the input is not changed)."""
        if not self.active:
            return clouds
        b, k, n, _ = clouds.shape
        out = clouds
        if self.dropout > 0 and n > 1:
            # each cloud drops a uniform fraction in [0, dropout] of its points; a dropped
            # point becomes a copy of a kept one (a random kept index), as a sparser view
            # resampled to N points would look
            rate = self.dropout * torch.rand(b, k, 1, generator=generator)
            drop = torch.rand(b, k, n, generator=generator) < rate
            drop[..., 0] = False  # at least one point kept
            order = torch.rand(b, k, n, generator=generator).masked_fill(drop, 2.0)
            kept = (~drop).sum(-1, keepdim=True)  # (b, k, 1) >= 1
            ranked = order.argsort(-1)  # kept points first, in random order
            pick = (torch.rand(b, k, n, generator=generator) * kept).long().clamp(max=n - 1)
            source = torch.gather(ranked, -1, pick)
            index = torch.where(drop, source, torch.arange(n).expand(b, k, n))
            out = torch.gather(out, 2, index.unsqueeze(-1).expand(-1, -1, -1, 3))
        if self.jitter_m > 0:
            noise = torch.randn(out.shape, generator=generator, dtype=out.dtype)
            out = out + self.jitter_m * noise.clamp(-3, 3)
        if self.shift_xy_m > 0 or self.shift_z_m > 0:
            xyz = [self.shift_xy_m, self.shift_xy_m, self.shift_z_m]
            scale = torch.tensor(xyz, dtype=out.dtype)
            shift = (2 * torch.rand(b, k, 1, 3, generator=generator, dtype=out.dtype) - 1) * scale
            out = out + shift
        return out
