"""Joint sampling of all decision variables V = {q, tau_o1, ..., tau_oM} of a skill by the
combined score of Eq. 2 (paper Section III-B):

    eps_hat(V | C_o1..C_oM) = eps_theta(q, k) + sum_i eps_theta(tau_oi, k | C_oi)

Each term depends on its own variable only (the factorization of Eq. 1), so on the stacked
state [q, tau_o1, ..., tau_oM] the sum is the concatenation of the blocks' noise predictions.
One DDPM/DDIM chain runs over the stacked state, with one torch.Generator: one seed gives the
same N samples of every variable. All generators must share the noise schedule (betas); each
block's network output is turned into its noise estimate (models that predict x_0 included),
and each block's x_0 clip is applied.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import torch

from svip.learning.ddpm import DDPM
from svip.learning.generators import PoseTrajectories, QGenerator, SamplingConfig, TauGenerator
from svip.learning.vector_neurons import rotate


@dataclass(frozen=True)
class JointSample:
    q: torch.Tensor | None  # (N, q_dim) in physical units, None without a q generator
    taus: list[PoseTrajectories]  # one per object, positions (N, H, 3), rotations (N, H, 3, 3)


def _same_schedule(diffusions: list[DDPM]) -> DDPM:
    """A DDPM with the common betas, working on noise estimates (clips come per block)."""
    first = diffusions[0]
    for d in diffusions[1:]:
        if d.config.steps != first.config.steps or not torch.allclose(d.betas, first.betas):
            raise ValueError("joint sampling needs generators with the same diffusion schedule")
    return DDPM(replace(first.config, prediction="epsilon", clip_sample=None))


class JointSampler:
    """Samples V for the clouds C_o1..C_oM of the objects; q_model may be None (no bimanual
    skill) and tau_models may be empty (q only)."""

    def __init__(self, q_model: QGenerator | None, tau_models: Sequence[TauGenerator]) -> None:
        self.q_model = q_model
        self.tau_models = list(tau_models)
        models = ([q_model] if q_model is not None else []) + self.tau_models
        if not models:
            raise ValueError("joint sampler needs at least one generator")
        self.diffusion = _same_schedule([m.diffusion for m in models])
        self.dtype = next(models[0].parameters()).dtype

    def _sizes(self) -> list[int]:
        sizes = [self.q_model.dim] if self.q_model is not None else []
        return sizes + [9 * m.horizon for m in self.tau_models]

    def _split(self, x: torch.Tensor) -> list[torch.Tensor]:
        return list(torch.split(x, self._sizes(), dim=1))

    def _tau_blocks(self, blocks: list[torch.Tensor]) -> list[torch.Tensor]:
        taus = blocks[1:] if self.q_model is not None else blocks
        return [
            b.reshape(m.vn_shape(b.shape[0])) for b, m in zip(taus, self.tau_models, strict=True)
        ]

    @torch.no_grad()
    def sample(
        self,
        clouds: Sequence[torch.Tensor],
        n: int,
        generator: torch.Generator | None = None,
        sampling: SamplingConfig | None = None,
        noise_rotations: Sequence[torch.Tensor | None] | None = None,
        ups: Sequence[Any] | None = None,
    ) -> JointSample:
        """n joint samples; clouds[i] (N_i, 3) conditions tau_models[i]. noise_rotations and
        ups: per object, as TauGenerator.sample's noise_rotation (for same-seed equivariance
        checks) and up direction (None: the model's world_up)."""
        if len(clouds) != len(self.tau_models):
            raise ValueError(f"{len(clouds)} clouds for {len(self.tau_models)} trajectory models")
        if n < 1:
            raise ValueError(f"number of samples must be >= 1, got {n}")
        rotations = list(noise_rotations or [None] * len(clouds))
        if len(rotations) != len(clouds):
            raise ValueError("one noise rotation (or None) per cloud")
        up_list = list(ups or [None] * len(clouds))
        if len(up_list) != len(clouds):
            raise ValueError("one up direction (or None) per cloud")
        encs = [
            m.encode_repeated(c, n, generator, u)
            for m, c, u in zip(self.tau_models, clouds, up_list, strict=True)
        ]
        s = sampling or self._default_sampling()

        def eps(x: torch.Tensor, k: torch.Tensor, _cond: object) -> torch.Tensor:
            blocks = self._split(x)
            out = []
            if self.q_model is not None:
                q = self.q_model
                out.append(q.diffusion.to_eps(q.net(blocks[0], k), blocks[0], k))
            for m, enc, b in zip(self.tau_models, encs, self._tau_blocks(blocks), strict=True):
                out.append(m.diffusion.to_eps(m.net(b, k, enc), b, k).reshape(n, -1))
            return torch.cat(out, dim=1)

        def transform(z: torch.Tensor) -> torch.Tensor:
            blocks = self._split(z)
            head = blocks[:1] if self.q_model is not None else []
            taus = self._tau_blocks(blocks)
            rot = [t if r is None else rotate(t, r) for t, r in zip(taus, rotations, strict=True)]
            return torch.cat(head + [t.reshape(n, -1) for t in rot], dim=1)

        def clip(x0: torch.Tensor) -> torch.Tensor:
            blocks = self._split(x0)
            head = [self.q_model.clip_x0(blocks[0])] if self.q_model is not None else []
            taus = [
                m.clip_x0(t) for m, t in zip(self.tau_models, self._tau_blocks(blocks), strict=True)
            ]
            return torch.cat(head + [t.reshape(n, -1) for t in taus], dim=1)

        shape = (n, sum(self._sizes()))
        x = self.diffusion.sample(
            eps, shape, None, generator, s.steps, s.method, s.eta, transform,
            dtype=self.dtype, x0_transform=clip,
        )  # fmt: skip
        return self._decode(x, encs)

    def _default_sampling(self) -> SamplingConfig:
        first = self.q_model if self.q_model is not None else self.tau_models[0]
        return first.config.sampling

    def _decode(self, x: torch.Tensor, encs) -> JointSample:
        blocks = self._split(x)
        q = self.q_model.net.denormalize(blocks[0]) if self.q_model is not None else None
        taus = [
            m.decode(b, enc.centroid)
            for m, b, enc in zip(self.tau_models, self._tau_blocks(blocks), encs, strict=True)
        ]
        return JointSample(q, taus)
