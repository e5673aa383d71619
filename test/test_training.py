"""The training loop: seeded and reproducible, EMA weights at the end, progress bars off in CI,
and the loss-curve PNG."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from svip.learning.training import (
    EMA,
    TrainConfig,
    batch_indices,
    plot_loss_curve,
    progress_enabled,
    train,
)


def regression_problem():
    g = torch.Generator().manual_seed(0)
    x = torch.randn(256, 3, generator=g)
    y = x @ torch.tensor([1.0, -2.0, 0.5]) + 0.3
    return x, y


def run(seed: int, ema_decay: float = 0.9) -> tuple[nn.Module, list[float]]:
    x, y = regression_problem()
    torch.manual_seed(seed)
    model = nn.Linear(3, 1)
    cfg = TrainConfig(steps=150, batch_size=32, lr=0.05, ema_decay=ema_decay, warmup=5, seed=seed)

    def loss(g: torch.Generator) -> torch.Tensor:
        idx = batch_indices(len(x), cfg.batch_size, g)
        return ((model(x[idx]).squeeze(-1) - y[idx]) ** 2).mean()

    return model, train(model, loss, cfg, progress=False).losses


def test_training_is_reproducible_and_learns() -> None:
    a, losses_a = run(seed=3)
    b, losses_b = run(seed=3)
    _, losses_c = run(seed=4)
    assert losses_a == losses_b and losses_a != losses_c
    assert torch.equal(a.weight, b.weight)
    assert sum(losses_a[-10:]) / 10 < 0.01 * sum(losses_a[:10]) / 10
    torch.testing.assert_close(
        a.weight.detach(), torch.tensor([[1.0, -2.0, 0.5]]), atol=0.05, rtol=0
    )
    assert not a.training  # left in eval mode


def test_ema_averages_the_weights() -> None:
    model = nn.Linear(1, 1, bias=False)
    ema = EMA(model, decay=0.5)
    ema.updates = 100  # past the warm-up
    with torch.no_grad():
        start = model.weight.item()
        model.weight.fill_(start + 2.0)
    ema.update(model)
    assert ema.shadow.weight.item() == pytest.approx(start + 1.0)
    ema.copy_to(model)
    assert model.weight.item() == pytest.approx(start + 1.0)


def test_progress_is_off_in_ci(monkeypatch) -> None:
    monkeypatch.setenv("CI", "true")
    assert not progress_enabled()


def test_loss_curve_png(tmp_path) -> None:
    _, losses = run(seed=0)
    path = plot_loss_curve(losses, tmp_path / "curves" / "q.png", "q generator")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000


def test_bad_configs_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown keys"):
        TrainConfig.from_dict({"steps": 10, "epochs": 3})
    with pytest.raises(ValueError, match="ema_decay"):
        TrainConfig(ema_decay=1.0)
    x = torch.zeros(3)
    with pytest.raises(FloatingPointError, match="loss became nan"):
        train(nn.Linear(3, 1), lambda g: (x / 0).sum() * 0 + float("nan"), TrainConfig(steps=2))


def test_learning_benchmark_times_every_part_against_its_baseline() -> None:
    """`svip bench learning` on fresh models (short diffusion chains, small batches): every
    figure present and positive, and the printed lines name each one (no speed asserted)."""
    import copy

    from svip.learning.benchmark import benchmark, fresh_models, report
    from svip.learning.fitting import learning_config

    learning = copy.deepcopy(learning_config())
    for section in (
        learning["q_generator"],
        learning["tau_generator"],
        learning["policy"]["model"],
    ):
        section["diffusion"] = {**section["diffusion"], "steps": 4}
        section["sampling"] = {**section["sampling"], "steps": 2}
    result = benchmark(
        fresh_models(learning), learning, samples=2, validator_batch=64, fcl_obstacles=3,
        skill_steps=12, repeats=1,
    )  # fmt: skip
    for key in ("q", "q_ancestral", "tau", "tau_ancestral", "joint", "separate"):
        assert result["generators"][key]["median_s"] > 0, key
    assert result["diffusion_steps"] == {"q": 4, "tau": 4}
    assert result["validator"]["queries_per_s"] > 0 and result["fcl"]["queries_per_s"] > 0
    assert set(result["policy"]) | set(result["policy_baseline"]) == {"diffusion", "regression"}
    text = "\n".join(report(result))
    for words in ("q generator, 2 samples", "tau generator", "ancestral", "queries/s", "FCL",
                  "per action chunk"):  # fmt: skip
        assert words in text, words
