"""Denoising diffusion (DDPM, Ho et al. 2020) generic over the noise-predictor module.

Forward process over K steps: x_k = sqrt(abar_k) x_0 + sqrt(1 - abar_k) eps, eps ~ N(0, I),
with abar_k = prod_{j<=k} (1 - beta_j) and betas from a cosine (Nichol & Dhariwal 2021) or a
linear schedule. Training regresses the noise: loss = E || eps - eps_theta(x_k, k, cond) ||^2
(or, with prediction "sample", the clean x_0 itself; the sampler converts one into the other).

Sampling walks a decreasing sequence of steps with the generalized DDIM update (Song et al.
2021): from the predicted x_0, x_prev = sqrt(abar_prev) x0_hat + sqrt(1 - abar_prev - s^2) eps
+ s z, s = eta sqrt((1-abar_prev)/(1-abar_k)) sqrt(1 - abar_k/abar_prev). With all K steps and
eta = 1 this is exactly DDPM ancestral sampling (s^2 is the posterior variance beta_tilde_k);
with fewer steps and eta = 0 it is deterministic DDIM.

A noise predictor is any callable `model(x_k, k, cond) -> eps` with k a (B,) long tensor.
All randomness of `loss` and `sample` comes from the given torch.Generator, so a seed makes a
call reproducible. `noise_transform` is applied to every Gaussian draw of a sampling run (the
initial x_K and each step's z): equivariant samplers use it to express the noise in a rotated
frame (see svip.learning.vn_unet). `x0_transform` is applied to every predicted x_0 before the
update (default: the elementwise clip of the config, if any). Clipping matters: at the last
steps of the cosine schedule abar_k is tiny, so x0_hat = (x_k - sqrt(1-abar_k) eps)/sqrt(abar_k)
amplifies the network's error by 1/sqrt(abar_k) and a few samples would explode otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch

NoisePredictor = Callable[[torch.Tensor, torch.Tensor, Any], torch.Tensor]
NoiseTransform = Callable[[torch.Tensor], torch.Tensor]
X0Transform = Callable[[torch.Tensor], torch.Tensor]

SCHEDULES = ("cosine", "linear")
PREDICTIONS = ("epsilon", "sample")
METHODS = ("ddpm", "ddim")


@dataclass(frozen=True)
class DiffusionConfig:
    """K steps, the beta schedule, and an optional elementwise clip of the predicted x_0."""

    steps: int = 100
    schedule: str = "cosine"
    beta_start: float = 1e-4  # linear schedule only
    beta_end: float = 0.02
    clip_sample: float | None = None
    prediction: str = "epsilon"  # what the network predicts: the noise, or x_0 ("sample")

    def __post_init__(self) -> None:
        if self.prediction not in PREDICTIONS:
            raise ValueError(f"unknown prediction {self.prediction!r}; known: {PREDICTIONS}")
        if self.steps < 1:
            raise ValueError(f"diffusion steps must be >= 1, got {self.steps}")
        if self.schedule not in SCHEDULES:
            raise ValueError(f"unknown noise schedule {self.schedule!r}; known: {SCHEDULES}")
        if not 0 < self.beta_start < self.beta_end < 1:
            raise ValueError("linear schedule needs 0 < beta_start < beta_end < 1")

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> DiffusionConfig:
        known = {"steps", "schedule", "beta_start", "beta_end", "clip_sample", "prediction"}
        unknown = set(raw) - known
        if unknown:
            raise ValueError(f"diffusion config: unknown keys {sorted(unknown)}")
        return cls(**raw)

    def to_dict(self) -> dict[str, Any]:
        return {
            "steps": self.steps,
            "schedule": self.schedule,
            "beta_start": self.beta_start,
            "beta_end": self.beta_end,
            "clip_sample": self.clip_sample,
            "prediction": self.prediction,
        }


def cosine_betas(steps: int, s: float = 0.008) -> torch.Tensor:
    t = torch.arange(steps + 1, dtype=torch.float64) / steps
    f = torch.cos((t + s) / (1 + s) * math.pi / 2) ** 2
    abar = f / f[0]
    return (1 - abar[1:] / abar[:-1]).clamp(max=0.999)


def linear_betas(steps: int, start: float, end: float) -> torch.Tensor:
    """Ho et al.'s linear betas, given for 1000 steps, rescaled by 1000 / steps so that fewer
    steps still end near pure noise."""
    scale = 1000.0 / steps
    return torch.linspace(start * scale, min(end * scale, 0.999), steps, dtype=torch.float64)


class DDPM:
    """The noise schedule with noise-prediction training and DDPM / DDIM sampling."""

    def __init__(self, config: DiffusionConfig | None = None) -> None:
        self.config = config or DiffusionConfig()
        c = self.config
        if c.schedule == "cosine":
            self.betas = cosine_betas(c.steps)
        else:
            self.betas = linear_betas(c.steps, c.beta_start, c.beta_end)
        self.alpha_bars = torch.cumprod(1 - self.betas, dim=0)

    @property
    def steps(self) -> int:
        return self.config.steps

    def _abar(self, k: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
        a = self.alpha_bars.to(like.device)[k].to(like.dtype)
        return a.reshape(-1, *([1] * (like.dim() - 1)))

    def q_sample(self, x0: torch.Tensor, k: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """x_k given x_0, the steps k (B,) and the noise."""
        a = self._abar(k, x0)
        return a.sqrt() * x0 + (1 - a).sqrt() * noise

    def loss(
        self,
        model: NoisePredictor,
        x0: torch.Tensor,
        cond: Any = None,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """Mean squared error of the predicted noise at uniformly drawn steps."""
        if x0.dim() < 2 or x0.shape[0] == 0:
            raise ValueError(f"loss: x0 must be a non-empty batch (B, ...), got {tuple(x0.shape)}")
        b = x0.shape[0]
        k = torch.randint(0, self.steps, (b,), generator=generator, device=x0.device)
        noise = torch.randn(x0.shape, generator=generator, dtype=x0.dtype, device=x0.device)
        out = model(self.q_sample(x0, k, noise), k, cond)
        if out.shape != x0.shape:
            raise ValueError(f"noise predictor returned {tuple(out.shape)}, expected {x0.shape}")
        target = noise if self.config.prediction == "epsilon" else x0
        return torch.mean((out - target) ** 2)

    def to_eps(self, out: torch.Tensor, x: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
        """The noise estimate implied by a network output at x_k (identity for "epsilon";
        for "sample", eps = (x_k - sqrt(abar_k) x0_hat) / sqrt(1 - abar_k))."""
        if self.config.prediction == "epsilon":
            return out
        a = self._abar(k, x)
        return (x - a.sqrt() * out) / (1 - a).sqrt()

    def timesteps(self, steps: int | None) -> list[int]:
        """The decreasing sequence of steps a sampler visits (all K, or `steps` evenly spaced)."""
        n = self.steps if steps is None else int(steps)
        if not 1 <= n <= self.steps:
            raise ValueError(f"sampling steps must be in 1..{self.steps}, got {n}")
        grid = torch.linspace(0, self.steps - 1, n, dtype=torch.float64).round().long()
        return sorted({int(v) for v in grid}, reverse=True)

    def _draw(self, shape, generator, dtype, device, transform) -> torch.Tensor:
        z = torch.randn(shape, generator=generator, dtype=dtype, device=device)
        return transform(z) if transform is not None else z

    @torch.no_grad()
    def sample(
        self,
        model: NoisePredictor,
        shape: tuple[int, ...],
        cond: Any = None,
        generator: torch.Generator | None = None,
        steps: int | None = None,
        method: str = "ddim",
        eta: float = 0.0,
        noise_transform: NoiseTransform | None = None,
        dtype: torch.dtype = torch.float32,
        device: torch.device | str = "cpu",
        x0_transform: X0Transform | None = None,
    ) -> torch.Tensor:
        """Samples of x_0 (shape `shape`).

        method "ddpm": ancestral sampling over all K steps (`steps` and `eta` ignored);
        method "ddim": `steps` evenly spaced steps (default all), `eta` 0 deterministic.
        """
        if method not in METHODS:
            raise ValueError(f"unknown sampling method {method!r}; known: {METHODS}")
        if method == "ddpm":
            steps, eta = None, 1.0
        seq = self.timesteps(steps)
        clip = x0_transform or self._default_clip()
        x = self._draw(shape, generator, dtype, device, noise_transform)
        for i, k in enumerate(seq):
            k_prev = seq[i + 1] if i + 1 < len(seq) else -1
            kk = torch.full((shape[0],), k, dtype=torch.long, device=device)
            x = self._step(x, model(x, kk, cond), k, k_prev, eta, generator, noise_transform, clip)
        return x

    def _default_clip(self) -> X0Transform | None:
        c = self.config.clip_sample
        return None if c is None else (lambda x0: x0.clamp(-c, c))

    def _step(self, x, out, k, k_prev, eta, generator, noise_transform, clip) -> torch.Tensor:
        a = self.alpha_bars[k].item()
        a_prev = self.alpha_bars[k_prev].item() if k_prev >= 0 else 1.0
        if self.config.prediction == "epsilon":
            eps, x0 = out, (x - math.sqrt(1 - a) * out) / math.sqrt(a)
        else:
            eps, x0 = None, out
        if clip is not None:
            x0 = clip(x0)
        if clip is not None or eps is None:
            eps = (x - math.sqrt(a) * x0) / math.sqrt(1 - a)
        sigma = eta * math.sqrt((1 - a_prev) / (1 - a)) * math.sqrt(max(0.0, 1 - a / a_prev))
        direction = math.sqrt(max(0.0, 1 - a_prev - sigma**2)) * eps
        out = math.sqrt(a_prev) * x0 + direction
        if sigma > 0:
            out = out + sigma * self._draw(x.shape, generator, x.dtype, x.device, noise_transform)
        return out
