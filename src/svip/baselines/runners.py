"""Stepping an end-to-end baseline at the control rate: each call takes the current joints and
the object clouds (an object perception does not see keeps its last cloud) and returns the next
14-number action.

- Diffusion Policy: SViP's SkillPolicyRunner (receding horizon: `execute` actions of each
  sampled chunk, then a new one).
- ACT: a chunk per step with temporal ensembling (the actions every live chunk predicts for
  this step, weighted exp(-k * i), i = 0 for the oldest, as ACT's imitate_episodes), or with
  temporal_ensemble off, `execute` actions of each chunk.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import numpy as np
import torch

from svip.baselines.act import ACTPolicy
from svip.learning.policy import BimanualPolicy
from svip.learning.policy_data import PolicyObservation, resample_cloud
from svip.learning.skill_data import HeldClouds
from svip.learning.skill_models import SkillPolicyRunner


class ACTRunner:
    def __init__(
        self,
        policy: ACTPolicy,
        objects: Sequence[str],
        seed: int = 0,
        temporal_ensemble: bool | None = None,
    ) -> None:
        self.policy = policy.eval()
        c = policy.config
        self.objects = tuple(objects)
        if len(self.objects) != c.n_objects:
            raise ValueError(f"ACT takes {c.n_objects} object clouds, got objects {objects}")
        self.temporal_ensemble = (
            c.temporal_ensemble if temporal_ensemble is None else bool(temporal_ensemble)
        )
        self.seed = int(seed)
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.held = HeldClouds(self.objects)
        self.live: deque[tuple[int, np.ndarray]] = deque()  # (first step, chunk)
        self.queue: deque[np.ndarray] = deque()
        self.t = 0
        self.chunks = 0

    def _chunk(self, proprio: np.ndarray, clouds: list[np.ndarray]) -> np.ndarray:
        c = self.policy.config
        pts = np.stack([resample_cloud(p, c.cloud_points, self.rng) for p in clouds])
        obs = PolicyObservation(torch.from_numpy(proprio)[None, None], torch.from_numpy(pts)[None])
        self.chunks += 1
        return self.policy.predict_chunk(obs)[0].double().numpy()

    def step(self, proprio: np.ndarray, clouds: Sequence[np.ndarray]) -> np.ndarray:
        c = self.policy.config
        proprio = np.asarray(proprio, dtype=np.float32).reshape(-1)
        if proprio.shape != (c.proprio_dim,) or not np.all(np.isfinite(proprio)):
            raise ValueError(f"proprio must be {c.proprio_dim} finite numbers, got {proprio.shape}")
        if len(clouds) != len(self.objects):
            raise ValueError(f"expected clouds of {self.objects}, got {len(clouds)} clouds")
        current = self.held.update(dict(zip(self.objects, clouds, strict=True)))
        missing = [o for o, p in zip(self.objects, current, strict=True) if len(p) == 0]
        if missing:
            raise ValueError(f"no cloud of {missing} seen yet; the policy needs every object")
        t, self.t = self.t, self.t + 1
        if not self.temporal_ensemble:
            if not self.queue:
                self.queue.extend(self._chunk(proprio, current)[: c.execute])
            return self.queue.popleft()
        self.live.append((t, self._chunk(proprio, current)))
        while self.live and self.live[0][0] + c.chunk <= t:
            self.live.popleft()
        actions = np.stack([chunk[t - t0] for t0, chunk in self.live])  # oldest first
        weights = np.exp(-c.ensemble_k * np.arange(len(actions)))
        return (weights[:, None] * actions).sum(0) / weights.sum()


def make_runner(model, objects: Sequence[str], seed: int = 0):
    """The runner of a loaded baseline model (BimanualPolicy for dp, ACTPolicy for act)."""
    if isinstance(model, ACTPolicy):
        return ACTRunner(model, objects, seed)
    if isinstance(model, BimanualPolicy):
        return SkillPolicyRunner(model, objects, seed)
    raise TypeError(f"no runner for {type(model).__name__}")
