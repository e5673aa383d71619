"""A generic training loop: fixed seeds, AdamW with warm-up and cosine decay, an exponential
moving average (EMA) of the weights, a tqdm progress bar, the loss history, and a loss-curve
PNG (matplotlib, Agg backend)."""

from __future__ import annotations

import copy
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn
from tqdm import tqdm

from svip.files import write_atomic

LossFn = Callable[[torch.Generator], torch.Tensor]


@dataclass(frozen=True)
class TrainConfig:
    steps: int = 1000
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 1e-6
    ema_decay: float = 0.995  # 0 disables the EMA
    warmup: int = 50
    grad_clip: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.steps < 1 or self.batch_size < 1:
            raise ValueError("training needs steps >= 1 and batch_size >= 1")
        if not 0 <= self.ema_decay < 1:
            raise ValueError(f"ema_decay must be in [0, 1), got {self.ema_decay}")

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> TrainConfig:
        known = set(cls.__dataclass_fields__)
        unknown = set(raw) - known
        if unknown:
            raise ValueError(f"training config: unknown keys {sorted(unknown)}")
        types = {"steps": int, "batch_size": int, "warmup": int, "seed": int}
        return cls(**{k: types.get(k, float)(v) for k, v in raw.items()})

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class TrainResult:
    losses: list[float]
    seconds: float

    @property
    def final_loss(self) -> float:
        """Mean loss over the last tenth of the steps."""
        tail = self.losses[-max(1, len(self.losses) // 10) :]
        return float(sum(tail) / len(tail))


class EMA:
    """Exponential moving average of a module's parameters (buffers are copied as they are)."""

    def __init__(self, model: nn.Module, decay: float) -> None:
        self.decay = decay
        self.shadow = copy.deepcopy(model).eval()
        for p in self.shadow.parameters():
            p.requires_grad_(False)
        self.updates = 0

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        self.updates += 1
        d = min(self.decay, (1 + self.updates) / (10 + self.updates))  # short warm-up
        for s, p in zip(self.shadow.parameters(), model.parameters(), strict=True):
            s.mul_(d).add_(p.detach(), alpha=1 - d)
        for s, b in zip(self.shadow.buffers(), model.buffers(), strict=True):
            s.copy_(b)

    @torch.no_grad()
    def copy_to(self, model: nn.Module) -> None:
        for s, p in zip(self.shadow.parameters(), model.parameters(), strict=True):
            p.copy_(s)


def progress_enabled() -> bool:
    """Progress bars on a terminal, not in CI (CI=true) or when stderr is redirected."""
    ci = os.environ.get("CI", "").lower() in ("1", "true", "yes")
    return sys.stderr.isatty() and not ci


def _lr_factor(step: int, cfg: TrainConfig) -> float:
    if step < cfg.warmup:
        return (step + 1) / cfg.warmup
    span = max(1, cfg.steps - cfg.warmup)
    return 0.5 * (1 + math.cos(math.pi * min(1.0, (step - cfg.warmup) / span)))


def batch_indices(n: int, batch_size: int, generator: torch.Generator) -> torch.Tensor:
    """A random batch (with replacement) of indices into a data set of size n."""
    if n < 1:
        raise ValueError("cannot draw a batch from an empty data set")
    return torch.randint(0, n, (batch_size,), generator=generator)


def train(
    model: nn.Module,
    loss_fn: LossFn,
    cfg: TrainConfig,
    desc: str = "train",
    progress: bool | None = None,
    every: int = 0,
    on_checkpoint: Callable[[int, nn.Module, list[float]], None] | None = None,
) -> TrainResult:
    """Minimize loss_fn(generator) for cfg.steps steps. The generator (seeded with cfg.seed,
    as is torch's global RNG) is for drawing batches and noise. With an EMA, the model ends
    with the averaged weights. Returns the per-step losses.

    With on_checkpoint and every > 0: after every `every` steps (and after the last),
    on_checkpoint(step, model, losses) with the model as it would be saved now (the EMA's
    averaged copy, else the model itself) in eval mode, e.g. to roll it out. It must not change
    the weights; torch's global RNG is restored after it, so that the training's losses are
    those of a run without it."""
    if every < 0:
        raise ValueError(f"checkpoint interval must be >= 0, got {every}")
    torch.manual_seed(cfg.seed)
    generator = torch.Generator().manual_seed(cfg.seed)
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: _lr_factor(s, cfg))
    ema = EMA(model, cfg.ema_decay) if cfg.ema_decay > 0 else None
    losses: list[float] = []
    show = progress_enabled() if progress is None else progress
    start = time.perf_counter()
    model.train()
    with tqdm(total=cfg.steps, desc=desc, disable=not show, dynamic_ncols=True) as bar:
        for _ in range(cfg.steps):
            loss = loss_fn(generator)
            if not torch.isfinite(loss):
                raise FloatingPointError(f"{desc}: loss became {loss.item()} at step {len(losses)}")
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.grad_clip > 0:
                nn.utils.clip_grad_norm_(params, cfg.grad_clip)
            opt.step()
            sched.step()
            if ema is not None:
                ema.update(model)
            losses.append(float(loss.detach()))
            bar.update(1)
            done = len(losses)
            if on_checkpoint is not None and every and (done % every == 0 or done == cfg.steps):
                _checkpoint(on_checkpoint, done, ema.shadow if ema is not None else model, losses)
                model.train()
            if len(losses) % 20 == 0:
                bar.set_postfix(loss=f"{sum(losses[-20:]) / 20:.4f}")
    if ema is not None:
        ema.copy_to(model)
    model.eval()
    return TrainResult(losses, time.perf_counter() - start)


def _checkpoint(callback, step: int, model: nn.Module, losses: list[float]) -> None:
    state = torch.get_rng_state()
    model.eval()
    try:
        with torch.no_grad():
            callback(step, model, losses)
    finally:
        torch.set_rng_state(state)


def plot_loss_curve(losses: list[float], path: str | Path, title: str = "training loss") -> Path:
    """Save the loss history (raw and a moving average, log scale) as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    window = max(1, len(losses) // 50)
    smooth = [
        sum(losses[max(0, i - window + 1) : i + 1]) / len(losses[max(0, i - window + 1) : i + 1])
        for i in range(len(losses))
    ]
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    ax.plot(losses, color="0.75", linewidth=0.6, label="loss")
    ax.plot(smooth, color="C0", linewidth=1.5, label=f"moving average ({window})")
    if min(losses) > 0:
        ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("loss")
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    path = write_atomic(path, fig.savefig)
    plt.close(fig)
    return path
