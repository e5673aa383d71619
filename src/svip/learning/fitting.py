"""Training entry points of the learned models, configured by config/learning.yaml: each takes
the data in plain arrays, builds the model from its section (initial weights seeded with the
run's seed), fits the normalization, trains
(svip.learning.training) and returns the model (EMA weights, eval mode) with the loss history.

The `svip train` command composes these with the demonstration data and saves the results with
svip.learning.checkpoint.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from svip.config import ConfigError, config_loader, load_yaml, require
from svip.learning.generators import (
    PoseTrajectories,
    QGenerator,
    QGeneratorConfig,
    TauGenerator,
    TauGeneratorConfig,
)
from svip.learning.policy import BimanualPolicy, PolicyConfig
from svip.learning.policy_data import PolicyDataset, PolicyEpisode
from svip.learning.training import TrainConfig, TrainResult, batch_indices, train
from svip.learning.validator import FeasibilityValidator, ValidatorConfig
from svip.learning.validator_dataset import ValidatorDataset

SECTIONS = ("q_generator", "tau_generator", "validator", "policy")


@dataclass
class Fitted:
    model: nn.Module
    result: TrainResult


@config_loader
def learning_config(name: str = "learning.yaml") -> dict[str, Any]:
    """learning.yaml, each section's model and training runs parsed once here (what the fits
    parse again), so that a value of the wrong type names the file before any training."""
    raw = load_yaml(name)
    for s in SECTIONS:
        require(raw, s, name)
        for quick in (True, False):
            train_config(raw[s], quick, s)
    QGeneratorConfig.from_dict(raw["q_generator"])
    TauGeneratorConfig.from_dict(raw["tau_generator"])
    ValidatorConfig.from_dict(raw["validator"].get("model", {}))
    PolicyConfig.from_dict(dict(require(raw["policy"], "model", "policy")))
    return raw


def use_configured_threads(name: str = "learning.yaml") -> int:
    """Set torch's intra-op threads to learning.yaml's `threads` (1: on two shared cores, two
    threads make sampling and training several times slower); returns the number set."""
    threads = int(learning_config(name).get("threads", 1))
    torch.set_num_threads(threads)
    return threads


def train_config(section: dict[str, Any], quick: bool, where: str) -> TrainConfig:
    runs = require(section, "train", where)
    mode = "quick" if quick else "full"
    try:
        return TrainConfig.from_dict(require(runs, mode, f"{where}.train"))
    except ValueError as exc:
        raise ConfigError(f"{where}.train.{mode}: {exc}") from exc


def _tensor(x: Any, what: str) -> torch.Tensor:
    t = torch.as_tensor(np.asarray(x), dtype=torch.float32)
    if not torch.isfinite(t).all():
        raise ValueError(f"{what} contains NaN or inf")
    return t


def fit_q_generator(
    q: np.ndarray, section: dict[str, Any], quick: bool = False, progress: bool | None = None
) -> Fitted:
    """q (N, dim): the demonstrations' <q_pre, q_eff>."""
    cfg = train_config(section, quick, "q_generator")
    torch.manual_seed(cfg.seed)  # the initial weights too
    model = QGenerator(QGeneratorConfig.from_dict(section))
    data = _tensor(q, "q data")
    model.fit_normalization(data)

    def loss(g: torch.Generator) -> torch.Tensor:
        return model.loss(data[batch_indices(len(data), cfg.batch_size, g)], g)

    return Fitted(model, train(model, loss, cfg, "q generator", progress))


def fit_tau_generator(
    clouds: np.ndarray,
    positions: np.ndarray,
    rotations: np.ndarray,
    section: dict[str, Any],
    quick: bool = False,
    progress: bool | None = None,
) -> Fitted:
    """clouds (B, M, 3) (each batch takes a random subset of cloud_points of them), trajectory
    positions (B, H, 3) and rotations (B, H, 3, 3), all in one frame per example."""
    cfg = train_config(section, quick, "tau_generator")
    torch.manual_seed(cfg.seed)
    model = TauGenerator(TauGeneratorConfig.from_dict(section))
    c = _tensor(clouds, "clouds")
    traj = PoseTrajectories(_tensor(positions, "positions"), _tensor(rotations, "rotations"))
    model.fit_normalization(c, traj)

    def loss(g: torch.Generator) -> torch.Tensor:
        idx = batch_indices(len(c), cfg.batch_size, g)
        batch = model.subsample(c[idx], g)
        return model.loss(batch, PoseTrajectories(traj.positions[idx], traj.rotations[idx]), g)

    return Fitted(model, train(model, loss, cfg, "tau generator", progress))


def fit_validator(
    data: ValidatorDataset,
    section: dict[str, Any],
    quick: bool = False,
    progress: bool | None = None,
) -> Fitted:
    cfg = train_config(section, quick, "validator")
    torch.manual_seed(cfg.seed)
    model = FeasibilityValidator(ValidatorConfig.from_dict(section.get("model", {})))
    inputs = _tensor(data.inputs(model.config.q_dim), "validator inputs")
    delta = _tensor(data.delta, "validator deltas")
    model.fit_normalization(inputs)

    def loss(g: torch.Generator) -> torch.Tensor:
        idx = batch_indices(len(delta), cfg.batch_size, g)
        return model.loss(inputs[idx], delta[idx])

    return Fitted(model, train(model, loss, cfg, "validator", progress))


def evaluate_validator(
    model: FeasibilityValidator, data: ValidatorDataset, margin: float
) -> dict[str, float]:
    """Held-out error of delta against FCL (both clipped at delta_clip, the model's range) and
    precision / recall of both verdicts at the margin: unsafe (delta <= margin) and safe."""
    pred = model.predict(
        data.inputs(model.config.q_dim)[:, : model.config.q_dim],
        data.positions,
        data.features,
    )
    clip = model.config.delta_clip
    truth = np.clip(data.delta, 0, clip)
    unsafe_true, unsafe_pred = data.delta <= margin, pred <= margin

    def precision_recall(true: np.ndarray, said: np.ndarray) -> tuple[float, float]:
        hits = int(np.sum(true & said))
        return hits / max(1, int(np.sum(said))), hits / max(1, int(np.sum(true)))

    p_unsafe, r_unsafe = precision_recall(unsafe_true, unsafe_pred)
    p_safe, r_safe = precision_recall(~unsafe_true, ~unsafe_pred)
    return {
        "cases": len(truth),
        "margin": float(margin),
        "mae": float(np.mean(np.abs(np.clip(pred, 0, clip) - truth))),
        "mae_constant": float(np.mean(np.abs(np.mean(truth) - truth))),
        "unsafe_fraction": float(np.mean(unsafe_true)),
        "precision_unsafe": p_unsafe,
        "recall_unsafe": r_unsafe,
        "precision_safe": p_safe,
        "recall_safe": r_safe,
        "accuracy": float(np.mean(unsafe_true == unsafe_pred)),
    }


def fit_policy(
    episodes: Sequence[PolicyEpisode],
    section: dict[str, Any],
    quick: bool = False,
    progress: bool | None = None,
    head: str | None = None,
) -> Fitted:
    """Episodes of the contact-rich segment; `head` overrides the configured policy head. The
    policy takes as many object clouds as the episodes hold (the skill's policy_objects: two
    for the insertion, one for the handoff), whatever learning.yaml's n_objects says."""
    raw = dict(require(section, "model", "policy"))
    if head is not None:
        raw["head"] = head
    if not episodes:
        raise ValueError("no policy episodes to train on")
    counts = {int(ep.clouds.shape[1]) for ep in episodes}
    if len(counts) != 1:
        raise ValueError(f"policy episodes with different numbers of object clouds: {counts}")
    raw["n_objects"] = counts.pop()
    cfg = train_config(section, quick, "policy")
    torch.manual_seed(cfg.seed)
    model = BimanualPolicy(PolicyConfig.from_dict(raw))
    c = model.config
    augment = dict(section.get("augment") or {})
    if unknown := sorted(set(augment) - {"proprio_noise"}):
        raise ConfigError(f"policy.augment: unknown keys {unknown} (known: proprio_noise)")
    noise = float(augment.get("proprio_noise", 0.0))
    data = PolicyDataset(episodes, c.obs_history, c.horizon, c.cloud_points, noise)
    model.fit_normalization(data)

    def loss(g: torch.Generator) -> torch.Tensor:
        obs, actions = data.batch(batch_indices(len(data), cfg.batch_size, g), g)
        return model.loss(obs, actions, g)

    return Fitted(model, train(model, loss, cfg, f"policy ({c.head})", progress))
