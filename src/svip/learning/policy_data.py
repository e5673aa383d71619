"""Training data of the bimanual visuomotor policy: episodes of the contact-rich segment and
the (observation, action chunk) windows drawn from them.

At step t an observation is the proprioception of the last `obs_history` steps (t-1, t; the
first step repeated before the start) and the segmented object clouds at t; the target is the
chunk of actions a_t .. a_{t+H-1}, the last action repeated past the end.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import torch

from svip.learning.checkpoint import data_hash


class PolicyObservation(NamedTuple):
    proprio: torch.Tensor  # (B, obs_history, proprio_dim)
    clouds: torch.Tensor  # (B, n_objects, N, 3), world frame


@dataclass(frozen=True)
class PolicyEpisode:
    """One demonstration's contact-rich segment: proprio (T, 14) joint positions, actions
    (T, 14) commands, clouds (T, n_objects, N, 3) of the segmented objects in the world frame
    (every step's clouds resampled to the same N, e.g. with `resample_cloud`)."""

    proprio: np.ndarray
    actions: np.ndarray
    clouds: np.ndarray

    def __post_init__(self) -> None:
        p, a, c = (
            np.asarray(v, dtype=np.float32) for v in (self.proprio, self.actions, self.clouds)
        )
        if p.ndim != 2 or a.ndim != 2 or len(p) != len(a) or len(p) < 1:
            raise ValueError(
                f"episode: proprio and actions must be (T, d), got {p.shape}, {a.shape}"
            )
        if c.ndim != 4 or c.shape[0] != len(p) or c.shape[-1] != 3:
            raise ValueError(f"episode: clouds must be (T, n_objects, N, 3), got {c.shape}")
        for name, v in (("proprio", p), ("actions", a), ("clouds", c)):
            if not np.all(np.isfinite(v)):
                raise ValueError(f"episode {name} contains NaN or inf")
        object.__setattr__(self, "proprio", p)
        object.__setattr__(self, "actions", a)
        object.__setattr__(self, "clouds", c)

    def __len__(self) -> int:
        return len(self.actions)


def episodes_data_hash(episodes: Sequence[PolicyEpisode]) -> str:
    """The data hash of policy episodes (proprio, actions, clouds of each, in order), as the
    manifests of the policies and baselines trained on them record it (`svip train --check`
    recomputes it)."""
    return data_hash(*[a for e in episodes for a in (e.proprio, e.actions, e.clouds)])


def resample_cloud(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """n points of a cloud (M, 3): a random subset, or with repetition when M < n."""
    points = np.asarray(points, dtype=np.float32)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"cloud must be (M, 3), got {points.shape}")
    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) == 0:
        raise ValueError("cloud is empty (no finite points)")
    idx = rng.choice(len(points), size=n, replace=len(points) < n)
    return points[idx]


class PolicyDataset:
    """All windows of a set of episodes, as tensors, with random batches."""

    def __init__(
        self,
        episodes: Sequence[PolicyEpisode],
        obs_history: int,
        horizon: int,
        points: int,
        proprio_noise: float = 0.0,
    ) -> None:
        if not episodes:
            raise ValueError("policy dataset: no episodes")
        shapes = {(e.proprio.shape[1], e.actions.shape[1], e.clouds.shape[1:]) for e in episodes}
        if len(shapes) != 1:
            raise ValueError(
                f"policy dataset: episodes differ in layout: {sorted(map(str, shapes))}"
            )
        if episodes[0].clouds.shape[2] < points:
            raise ValueError(f"episodes have {episodes[0].clouds.shape[2]} points, need {points}")
        if not proprio_noise >= 0:
            raise ValueError(f"policy dataset: proprio_noise must be >= 0, got {proprio_noise}")
        self.points = points
        self.proprio_noise = float(proprio_noise)
        prop, acts, clouds = [], [], []
        for e in episodes:
            t = np.arange(len(e))
            hist = np.clip(t[:, None] + np.arange(-obs_history + 1, 1)[None], 0, len(e) - 1)
            fut = np.clip(t[:, None] + np.arange(horizon)[None], 0, len(e) - 1)
            prop.append(e.proprio[hist])
            acts.append(e.actions[fut])
            clouds.append(e.clouds)
        self.proprio = torch.from_numpy(np.concatenate(prop))  # (W, n_obs, d)
        self.actions = torch.from_numpy(np.concatenate(acts))  # (W, H, a)
        self.clouds = torch.from_numpy(np.concatenate(clouds))  # (W, n_obj, N, 3)

    def __len__(self) -> int:
        return len(self.actions)

    def batch(
        self, idx: torch.Tensor, generator: torch.Generator | None = None
    ) -> tuple[PolicyObservation, torch.Tensor]:
        """Observations and target chunks for window indices; clouds with more points than
        needed get a random subset, and the joints an offset of std `proprio_noise`, one per
        window (augmentation). The offset is shared by the window's history frames: the
        joints' motion between them stays as recorded, only where the arms are is blurred,
        so that the policy's map from joints to commands is smooth near the demonstrations'
        states and not a memorised thread through them."""
        clouds = self.clouds[idx]
        proprio = self.proprio[idx]
        if self.proprio_noise > 0:
            shape = (len(idx), 1, proprio.shape[-1])
            proprio = proprio + self.proprio_noise * torch.randn(shape, generator=generator)
        n_all = clouds.shape[2]
        if n_all > self.points:
            keep = torch.rand(len(idx), 1, n_all, generator=generator).argsort(-1)[
                ..., : self.points
            ]
            keep = keep.expand(-1, clouds.shape[1], -1)
            clouds = torch.gather(clouds, 2, keep.unsqueeze(-1).expand(-1, -1, -1, 3))
        return PolicyObservation(proprio, clouds), self.actions[idx]
