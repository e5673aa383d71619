"""The validation success curve of `svip train --baseline NAME` (baselines.yaml `validation`):
every `every` training steps (and after the last) the model as it would be saved then (the
EMA's averaged weights for DP) is rolled out in the simulated cell on a few fixed development
seeds of a few setups, by the agent `svip eval --agent NAME` runs (BaselineAgent: the same
runner, perception profile, referee and episode limit), and the success rate per setup is
recorded beside the mean training loss since the previous point. The curve goes into the
manifest (metrics.validation) and <name>_validation.png.

Only development seeds: a seed of a held-out block (>= HELD_OUT_FROM) is refused, since a
checkpoint chosen or judged on it would spend the block.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from svip.baselines.agent import BaselineAgent
from svip.baselines.settings import BaselineSettings
from svip.config import ConfigError
from svip.evaluation.harness import run_one
from svip.evaluation.referee import RefereeSettings
from svip.files import write_atomic
from svip.perception.profiles import PerceptionProfile

HELD_OUT_FROM = 100_000  # docs/evaluation.md: seeds from here on are the reported blocks'


@dataclass(frozen=True)
class ValidationSettings:
    every: int = 0  # training steps between points; 0: no validation rollouts
    setups: tuple[str, ...] = ()
    seeds: tuple[int, ...] = ()
    perception: str = "realistic"

    def __post_init__(self) -> None:
        if self.every < 0:
            raise ConfigError(f"validation.every must be >= 0, got {self.every}")
        if self.every and (not self.setups or not self.seeds):
            raise ConfigError("validation: rollouts every N steps need setups and seeds")
        held = [s for s in self.seeds if s >= HELD_OUT_FROM or s < 0]
        if held:
            raise ConfigError(
                f"validation.seeds {held}: only development seeds (0..{HELD_OUT_FROM - 1})"
            )

    @classmethod
    def from_dict(cls, raw: dict[str, Any], where: str = "validation") -> ValidationSettings:
        unknown = set(raw) - set(cls.__dataclass_fields__)
        if unknown:
            raise ConfigError(f"{where}: unknown keys {sorted(unknown)}")
        return cls(
            every=int(raw.get("every", 0)),
            setups=tuple(str(s) for s in raw.get("setups", ())),
            seeds=tuple(int(s) for s in raw.get("seeds", ())),
            perception=str(raw.get("perception", "realistic")),
        )

    @property
    def active(self) -> bool:
        return self.every > 0


@dataclass
class RolloutValidation:
    """on_checkpoint for svip.learning.training.train: one point per call."""

    baseline: str
    objects: tuple[str, ...]
    settings: BaselineSettings
    referee: RefereeSettings
    validation: ValidationSettings
    perception: PerceptionProfile | None
    points: list[dict[str, Any]] = field(default_factory=list)
    log: Any = None  # print-like, one line per point

    def __call__(self, step: int, model: Any, losses: list[float]) -> None:
        started = time.perf_counter()
        agent = BaselineAgent.from_model(
            self.baseline, model, self.objects, self.settings, self.perception, self.referee
        )
        since = self.points[-1]["step"] if self.points else 0
        window = losses[since:step] or losses[-1:]
        point: dict[str, Any] = {
            "step": step,
            "train_loss": float(sum(window) / len(window)),
            "success": {},
            "trials": {},
        }
        for setup in self.validation.setups:
            records = [
                run_one(agent, setup, seed, self.referee.planning_limit_s)
                for seed in self.validation.seeds
            ]
            point["success"][setup] = sum(r.success for r in records) / len(records)
            point["trials"][setup] = [
                {"seed": r.seed, "success": r.success, "message": r.message} for r in records
            ]
        point["seconds"] = round(time.perf_counter() - started, 1)
        self.points.append(point)
        if self.log is not None:
            rates = ", ".join(f"{s} {100 * v:.0f} %" for s, v in point["success"].items())
            self.log(
                f"{self.baseline} step {step}: loss {point['train_loss']:.4g}, "
                f"validation {rates} ({len(self.validation.seeds)} seeds, {point['seconds']} s)"
            )


def plot_validation_curve(points: list[dict[str, Any]], path: str | Path, title: str) -> Path:
    """Success per setup against the training step, the mean training loss on a second axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [p["step"] for p in points]
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    for setup in points[0]["success"] if points else ():
        ax.plot(steps, [100 * p["success"][setup] for p in points], marker="o", label=setup)
    ax.set_ylim(-5, 105)
    ax.set_xlabel("step")
    ax.set_ylabel("validation success %")
    loss_ax = ax.twinx()
    loss_ax.plot(steps, [p["train_loss"] for p in points], color="0.5", ls="--", label="loss")
    if points and min(p["train_loss"] for p in points) > 0:
        loss_ax.set_yscale("log")
    loss_ax.set_ylabel("mean training loss")
    ax.legend(loc="upper left")
    ax.set_title(title)
    fig.tight_layout()
    path = write_atomic(Path(path), fig.savefig)
    plt.close(fig)
    return path
