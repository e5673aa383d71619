"""config/baselines.yaml: data, episode limit, models and training runs of the baselines."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from svip.baselines import BASELINES
from svip.config import ConfigError, config_loader, load_yaml, require

CONFIG = "baselines.yaml"


@dataclass(frozen=True)
class BaselineSettings:
    demos: str
    out: str
    objects: tuple[str, ...]
    start_step: int
    stored_points: int
    data_seed: int
    camera_period_steps: int
    models: dict[str, dict[str, Any]]  # name -> section (model, train, optional augment)
    validation: dict[str, dict[str, Any]]  # "full" / "quick" -> svip.baselines.validation's

    @classmethod
    @config_loader
    def load(cls, name: str = CONFIG) -> BaselineSettings:
        raw = load_yaml(name)
        data = require(raw, "data", name)
        episode = require(raw, "episode", name)
        models = {b: dict(require(raw, b, name)) for b in BASELINES}
        for b, section in models.items():
            require(section, "model", f"{name}: {b}")
            require(section, "train", f"{name}: {b}")
        out = cls(
            demos=str(require(raw, "demos", name)),
            out=str(require(raw, "out", name)),
            objects=tuple(str(o) for o in require(data, "objects", f"{name}: data")),
            start_step=int(require(data, "start_step", f"{name}: data")),
            stored_points=int(require(data, "stored_points", f"{name}: data")),
            data_seed=int(require(data, "seed", f"{name}: data")),
            camera_period_steps=int(require(episode, "camera_period_steps", f"{name}: episode")),
            models=models,
            validation={
                run: dict(require(require(raw, "validation", name), run, f"{name}: validation"))
                for run in ("full", "quick")
            },
        )
        if out.start_step < 1:
            raise ConfigError(f"{name}: data.start_step must be >= 1 (got {out.start_step})")
        if out.camera_period_steps < 1:
            raise ConfigError(f"{name}: episode.camera_period_steps must be >= 1")
        return out

    def section(self, baseline: str) -> dict[str, Any]:
        check_name(baseline)
        return self.models[baseline]

    def folder(self, baseline: str, root: str | Path | None = None) -> Path:
        """Where a baseline's checkpoint and manifest live: <root or out>/<name>/."""
        check_name(baseline)
        return Path(root if root is not None else self.out) / baseline


def check_name(baseline: str) -> str:
    if baseline not in BASELINES:
        raise ValueError(f"unknown baseline {baseline!r}; choose from {', '.join(BASELINES)}")
    return baseline
