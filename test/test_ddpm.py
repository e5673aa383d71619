"""The DDPM: schedules, noise-prediction training on a fixed toy distribution (four Gaussian
modes), samples that match it, and reproducibility from a seed."""

from __future__ import annotations

import pytest
import torch

from svip.learning.ddpm import DDPM, DiffusionConfig
from svip.learning.generators import QGenerator, QGeneratorConfig, SamplingConfig
from svip.learning.score_mlp import ScoreMLPConfig
from svip.learning.training import TrainConfig, batch_indices, train

MODES = torch.tensor([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]])
SPREAD = 0.1
INIT_SEED = 0
# The toy distribution's own moments: the modes at (+-1, +-1) with equal weight, each with
# SPREAD's isotropic noise, have mean 0 and covariance (1 + SPREAD^2) I.
TRUE_MEAN = torch.zeros(2)
TRUE_COV = (1.0 + SPREAD**2) * torch.eye(2)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def toy_data(n: int = 4000, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return MODES[torch.randint(0, 4, (n,), generator=g)] + SPREAD * torch.randn(n, 2, generator=g)


@pytest.fixture(scope="module")
def trained() -> tuple[QGenerator, list[float]]:
    data = toy_data()
    cfg = QGeneratorConfig(
        model=ScoreMLPConfig(dim=2, hidden=64, blocks=2, step_dim=32),
        diffusion=DiffusionConfig(steps=100, schedule="cosine", clip_sample=4.0),
    )
    # The initial weights from a seed of their own: drawn from torch's global generator they
    # depended on which tests ran before in the same process (another order under xdist gave
    # another model, whose sample mean then missed the bound).
    with torch.random.fork_rng():
        torch.manual_seed(INIT_SEED)
        model = QGenerator(cfg)
    model.fit_normalization(data)
    tc = TrainConfig(steps=800, batch_size=256, lr=3e-3, ema_decay=0.99, warmup=20, seed=0)
    result = train(
        model, lambda g: model.loss(data[batch_indices(len(data), tc.batch_size, g)], g), tc
    )
    return model, result.losses


def test_schedules_go_from_data_to_noise() -> None:
    for schedule in ("cosine", "linear"):
        d = DDPM(DiffusionConfig(steps=50, schedule=schedule))
        abar = d.alpha_bars
        assert abar.shape == (50,) and torch.all(abar[1:] < abar[:-1])
        assert abar[0] > 0.99 and abar[-1] < 1e-3
    d = DDPM(DiffusionConfig(steps=100))
    assert d.timesteps(None) == list(range(99, -1, -1))
    seq = d.timesteps(10)
    assert len(seq) == 10 and seq[0] == 99 and seq[-1] == 0 and seq == sorted(seq, reverse=True)
    with pytest.raises(ValueError, match=r"1\.\.100"):
        d.timesteps(101)
    with pytest.raises(ValueError, match="unknown noise schedule"):
        DiffusionConfig(schedule="quadratic")


def test_forward_process_matches_its_closed_form() -> None:
    d = DDPM(DiffusionConfig(steps=100))
    x0, noise = torch.randn(3, 4), torch.randn(3, 4)
    k = torch.tensor([0, 50, 99])
    xk = d.q_sample(x0, k, noise)
    a = d.alpha_bars[k].float().unsqueeze(1)
    torch.testing.assert_close(xk, a.sqrt() * x0 + (1 - a).sqrt() * noise)


def test_loss_falls_on_the_toy_distribution(trained) -> None:
    _, losses = trained
    first, last = sum(losses[:50]) / 50, sum(losses[-80:]) / 80
    assert last < 0.5 * first, (first, last)


@pytest.mark.parametrize(
    "sampling",
    [SamplingConfig("ddpm", None, 1.0), SamplingConfig("ddim", 20, 1.0)],
    ids=["ancestral", "ddim20"],
)
def test_samples_match_the_toy_distribution(trained, sampling: SamplingConfig) -> None:
    model, _ = trained
    x = model.sample(2000, torch.Generator().manual_seed(1), sampling)
    dist = torch.cdist(x, MODES)
    nearest, label = dist.min(1)
    share = torch.bincount(label, minlength=4) / len(x)
    assert torch.all((share > 0.18) & (share < 0.32)), share  # every mode covered evenly
    assert (nearest < 3 * SPREAD).float().mean() > 0.93  # samples sit on the modes
    # against the true moments, not a second sample's: the sampling noise of 2000 draws is
    # about 0.022 on the mean and 0.03 on the covariance, well inside the bounds
    assert torch.allclose(x.mean(0), TRUE_MEAN, atol=0.1), x.mean(0)
    assert torch.allclose(torch.cov(x.T), TRUE_COV, atol=0.15), torch.cov(x.T)
    spread = (x - MODES[label])[nearest < 3 * SPREAD].std(0)
    assert torch.all((spread > 0.5 * SPREAD) & (spread < 1.6 * SPREAD)), spread


def test_sampling_is_reproducible_from_a_seed(trained) -> None:
    model, _ = trained
    a = model.sample(8, torch.Generator().manual_seed(4))
    b = model.sample(8, torch.Generator().manual_seed(4))
    c = model.sample(8, torch.Generator().manual_seed(5))
    assert torch.equal(a, b) and not torch.allclose(a, c)
    # ancestral sampling is DDIM over all steps with eta = 1
    d = model.sample(8, torch.Generator().manual_seed(4), SamplingConfig("ddpm", None, 0.0))
    e = model.sample(8, torch.Generator().manual_seed(4), SamplingConfig("ddim", None, 1.0))
    torch.testing.assert_close(d, e)
    deterministic = SamplingConfig("ddim", 10, 0.0)
    f = model.sample(8, torch.Generator().manual_seed(4), deterministic)
    g = model.sample(8, torch.Generator().manual_seed(4), deterministic)
    assert torch.equal(f, g)


def test_bad_inputs_are_refused(trained) -> None:
    model, _ = trained
    with pytest.raises(ValueError, match=r"\(B, 2\)"):
        model.loss(torch.zeros(4, 3))
    with pytest.raises(ValueError, match="NaN"):
        model.loss(torch.full((4, 2), float("nan")))
    with pytest.raises(ValueError, match=">= 1"):
        model.sample(0)
    with pytest.raises(ValueError, match="unknown sampling method"):
        SamplingConfig("euler")
