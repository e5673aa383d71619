"""Training the end-to-end baselines (`svip train --baseline NAME`): the whole-episode dataset
(svip.baselines.episodes) in windows (svip.learning.policy_data.PolicyDataset: the observation
at step t, the chunk of actions from t), the model of baselines.yaml, the generic training loop
(svip.learning.training: seeded, AdamW, warm-up and cosine decay, optional EMA), and the files:
<folder>/<name>.pt with <name>.pt.manifest.json, manifest.json (the same manifest) and
<name>_loss.png."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch

from svip.baselines.act import ACTConfig, ACTPolicy
from svip.baselines.augmentation import CloudAugmentation
from svip.baselines.checkpoints import MANIFEST, checkpoint_path
from svip.baselines.diffusion_policy import build_dp
from svip.baselines.episodes import WholeEpisodes
from svip.baselines.settings import check_name
from svip.baselines.validation import RolloutValidation, plot_validation_curve
from svip.files import write_json_atomic
from svip.learning.checkpoint import make_manifest, manifest_path, save_checkpoint
from svip.learning.fitting import Fitted, train_config
from svip.learning.policy_data import PolicyDataset, PolicyObservation
from svip.learning.training import batch_indices, plot_loss_curve, train


def build_model(name: str, model: dict[str, Any]):
    if check_name(name) == "dp":
        return build_dp(model)
    return ACTPolicy(ACTConfig.from_dict(model))


def fit_baseline(
    name: str,
    whole: WholeEpisodes,
    section: dict[str, Any],
    quick: bool = False,
    progress: bool | None = None,
    validation: RolloutValidation | None = None,
) -> Fitted:
    """Train baseline `name` on the whole episodes; initial weights seeded with the run's seed.
    The clouds of each batch augmented as `section["augment"]` says (none without it); with
    `validation`, its rollouts every validation.validation.every steps."""
    cfg = train_config(section, quick, name)
    augment = CloudAugmentation.from_dict(section.get("augment"), f"{name}.augment")
    torch.manual_seed(cfg.seed)
    model = build_model(name, dict(section["model"]))
    c = model.config
    if c.n_objects != len(whole.objects):
        raise ValueError(f"{name}: the model takes {c.n_objects} clouds, the data {whole.objects}")
    data = PolicyDataset(whole.episodes, c.obs_history, c.horizon, c.cloud_points)
    model.fit_normalization(data)

    def loss(g: torch.Generator) -> torch.Tensor:
        obs, actions = data.batch(batch_indices(len(data), cfg.batch_size, g), g)
        if augment.active:
            obs = PolicyObservation(obs.proprio, augment(obs.clouds, g))
        return model.loss(obs, actions, g)

    every = validation.validation.every if validation is not None else 0
    result = train(model, loss, cfg, f"baseline {name}", progress, every, validation)
    return Fitted(model, result)


def save_baseline(
    name: str,
    fitted: Fitted,
    whole: WholeEpisodes,
    folder: str | Path,
    *,
    command: str,
    seed: int,
    quick: bool,
    section: dict[str, Any],
    demos: str,
    data_seconds: float,
    validation: RolloutValidation | None = None,
) -> Path:
    """The checkpoint, its manifest (also as the folder's manifest.json) and the loss curve."""
    folder = Path(folder)
    result = fitted.result
    metrics = {
        "final_loss": result.final_loss,
        "first_loss": result.losses[0],
        "train_seconds": round(result.seconds, 2),
        "steps": len(result.losses),
        "episodes": len(whole),
        "windows": whole.steps,
        "data_seconds": round(data_seconds, 2),
        "threads": torch.get_num_threads(),
    }
    if validation is not None and validation.points:
        v = validation.validation
        metrics["validation"] = {
            "every": v.every, "setups": list(v.setups), "seeds": list(v.seeds),
            "perception": v.perception, "points": validation.points,
        }  # fmt: skip
    # the loss curve itself, every 50th step's mean of the 50 (the PNG draws every step)
    metrics["loss_curve"] = [
        [i + 50, float(sum(result.losses[i : i + 50]) / len(result.losses[i : i + 50]))]
        for i in range(0, len(result.losses), 50)
    ]
    run = "quick" if quick else "full"
    manifest = make_manifest(
        command, seed, whole.data_hash(), metrics,
        baseline=name, quick=bool(quick), demos=str(demos), episodes=list(whole.names),
        objects=list(whole.objects), start_step=whole.start_step,
        model=section["model"], train=section["train"][run],
        augment=CloudAugmentation.from_dict(section.get("augment")).__dict__,
    )  # fmt: skip
    path = save_checkpoint(checkpoint_path(folder, name), fitted.model, manifest)
    saved = json.loads(manifest_path(path).read_text())  # with the kind and parameter count
    write_json_atomic(folder / MANIFEST, {**saved, "checkpoint": path.name})
    plot_loss_curve(result.losses, folder / f"{name}_loss.png", f"{name} loss")
    if validation is not None and validation.points:
        plot_validation_curve(validation.points, folder / f"{name}_validation.png", name)
    return path
