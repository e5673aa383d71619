"""The baselines' training aids: the cloud augmentation (svip.baselines.augmentation), the
training loop's checkpoint hook (svip.learning.training.train) and the validation rollouts
(svip.baselines.validation) through the evaluation's agent, perception and referee."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from test_baselines import SMALL, tiny_episodes

from svip.baselines.augmentation import CloudAugmentation
from svip.baselines.settings import BaselineSettings
from svip.baselines.training import fit_baseline
from svip.baselines.validation import RolloutValidation, ValidationSettings
from svip.config import ConfigError
from svip.evaluation.referee import RefereeSettings
from svip.learning.training import TrainConfig, train
from svip.perception.settings import load_perception_config


def clouds(b: int = 6, k: int = 2, n: int = 32) -> torch.Tensor:
    g = torch.Generator().manual_seed(1)
    return torch.rand(b, k, n, 3, generator=g) * 0.05 + torch.tensor([0.1, 0.5, 0.02])


# -- augmentation ------------------------------------------------------------------------------
def test_no_augmentation_leaves_the_clouds_as_they_are() -> None:
    x = clouds()
    assert CloudAugmentation()(x, torch.Generator().manual_seed(0)) is x


def test_a_shift_is_rigid_per_window_and_object_within_its_bounds() -> None:
    x = clouds()
    out = CloudAugmentation(shift_xy_m=0.005)(x, torch.Generator().manual_seed(0))
    d = out - x
    assert torch.allclose(d, d[:, :, :1], atol=1e-7)  # one move for all points of a cloud
    assert d[..., :2].abs().max() <= 0.005 and d[..., 2].abs().max() == 0  # none vertical
    assert d[:, 0, 0].sub(d[:, 1, 0]).abs().max() > 1e-4  # each object its own shift
    assert d[0, 0, 0].sub(d[1, 0, 0]).abs().max() > 1e-4  # each window its own
    assert torch.equal(x, clouds())  # the input untouched


def test_dropped_points_become_copies_of_kept_ones() -> None:
    x = clouds(b=20)
    out = CloudAugmentation(dropout=0.5)(x, torch.Generator().manual_seed(0))
    assert out.shape == x.shape
    changed = (out != x).any(-1)  # (b, k, n)
    assert 0.05 < changed.float().mean() < 0.5  # uniform rate in [0, 0.5]: about a quarter
    for b, k in [(0, 0), (3, 1), (19, 0)]:
        same = (out[b, k][:, None] == x[b, k][None]).all(-1)  # (n out, n in)
        assert same.any(1).all()  # every point one of the cloud's own
        kept = ~changed[b, k]
        # a replaced point is a copy of a kept one (clouds of distinct points)
        assert same[changed[b, k]][:, kept].any(1).all()


def test_jitter_is_per_point_noise_of_its_size() -> None:
    x = clouds(b=50)
    out = CloudAugmentation(jitter_m=0.002)(x, torch.Generator().manual_seed(0))
    d = out - x
    assert 0.0017 < d.std() < 0.0022 and d.abs().max() <= 0.006 + 1e-7  # clipped at 3 sigma


def test_bad_augmentation_settings_are_errors() -> None:
    with pytest.raises(ConfigError, match="unknown keys"):
        CloudAugmentation.from_dict({"rotate": 1.0})
    with pytest.raises(ConfigError, match="dropout"):
        CloudAugmentation.from_dict({"dropout": 1.0})
    with pytest.raises(ConfigError, match="jitter_m"):
        CloudAugmentation.from_dict({"jitter_m": -0.1})


def test_augmentation_reaches_the_training_batches() -> None:
    torch.set_num_threads(1)
    section = BaselineSettings.load().section("dp")
    section["model"] = {**section["model"], **SMALL["dp"]}
    section["train"]["quick"] = {
        "steps": 5, "batch_size": 8, "lr": 1e-3, "weight_decay": 0.0, "ema_decay": 0.0,
        "warmup": 1, "seed": 0,
    }  # fmt: skip
    plain = fit_baseline("dp", tiny_episodes(), {**section, "augment": {}}, True, False)
    shifted = {**section, "augment": {"shift_xy_m": 0.05}}
    a = fit_baseline("dp", tiny_episodes(), shifted, True, False)
    b = fit_baseline("dp", tiny_episodes(), shifted, True, False)
    assert a.result.losses == b.result.losses  # seeded
    assert a.result.losses != plain.result.losses


# -- the training loop's checkpoints -------------------------------------------------------------
def _fit(every: int, callback, ema: float = 0.9) -> list[float]:
    torch.manual_seed(0)
    model = torch.nn.Sequential(torch.nn.Linear(3, 8), torch.nn.Dropout(0.2), torch.nn.Linear(8, 1))
    x = torch.linspace(-1, 1, 30).reshape(10, 3)

    def loss(g: torch.Generator) -> torch.Tensor:
        i = torch.randint(0, 10, (4,), generator=g)
        return (model(x[i]) - x[i].sum(1, keepdim=True)).pow(2).mean()

    cfg = TrainConfig(steps=7, batch_size=4, lr=1e-2, ema_decay=ema, warmup=1)
    return train(model, loss, cfg, progress=False, every=every, on_checkpoint=callback), model


def test_checkpoints_see_the_saved_model_and_leave_the_training_as_it_was() -> None:
    seen = []

    def callback(step, model, losses):
        seen.append((step, len(losses), model.training, id(model)))
        torch.rand(100)  # a rollout draws on torch's global RNG (the dropout draws on it too)

    alone, _ = _fit(0, None)
    checked, model = _fit(3, callback)
    assert checked.losses == alone.losses
    assert [s[:3] for s in seen] == [(3, 3, False), (6, 6, False), (7, 7, False)]
    assert all(s[3] != id(model) for s in seen)  # the EMA's averaged copy, not the live model
    seen.clear()
    _, model = _fit(4, callback, ema=0.0)
    assert [s[:3] for s in seen] == [(4, 4, False), (7, 7, False)] and seen[0][3] == id(model)


# -- validation rollouts -----------------------------------------------------------------------
def test_validation_takes_development_seeds_only() -> None:
    with pytest.raises(ConfigError, match="development seeds"):
        ValidationSettings.from_dict({"every": 10, "setups": ["id"], "seeds": [100000]})
    with pytest.raises(ConfigError, match="setups and seeds"):
        ValidationSettings.from_dict({"every": 10, "setups": ["id"]})
    with pytest.raises(ConfigError, match="unknown keys"):
        ValidationSettings.from_dict({"every": 10, "trials": 3})
    assert not ValidationSettings.from_dict(BaselineSettings.load().validation["quick"]).active


def test_validation_rolls_the_model_out_as_eval_does() -> None:
    """A tiny DP rolled out on the cell under the realistic profile, with an episode limit
    so short that the referee ends it unfinished: the point records the referee's verdict."""
    torch.set_num_threads(1)
    settings = BaselineSettings.load()
    section = settings.section("dp")
    section["model"] = {**section["model"], **SMALL["dp"]}
    section["train"]["quick"] = {
        "steps": 4, "batch_size": 4, "lr": 1e-3, "weight_decay": 0.0, "ema_decay": 0.5,
        "warmup": 1, "seed": 0,
    }  # fmt: skip
    referee = dataclasses.replace(RefereeSettings.load(), episode_limit_s=0.2)
    v = ValidationSettings(every=2, setups=("id",), seeds=(7000,), perception="realistic")
    lines: list[str] = []
    validation = RolloutValidation(
        "dp", ("peg", "socket"), settings, referee, v,
        load_perception_config().profile("realistic"), log=lines.append,
    )  # fmt: skip
    fitted = fit_baseline("dp", tiny_episodes(), section, True, False, validation)
    assert [p["step"] for p in validation.points] == [2, 4]
    for p in validation.points:
        assert p["success"] == {"id": 0.0}
        (trial,) = p["trials"]["id"]
        assert trial["seed"] == 7000 and "episode limit of 0.2 s" in trial["message"], trial
        assert np.isclose(p["train_loss"], np.mean(fitted.result.losses[p["step"] - 2 : p["step"]]))
    assert lines[0].startswith("dp step 2: loss ") and "id 0 %" in lines[0]
