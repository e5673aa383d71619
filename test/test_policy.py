"""The bimanual policy: shapes, the receding-horizon runner, a tiny policy that overfits a
synthetic episode and is reproduced by the runner, and its checkpoint round trip."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from svip.learning.checkpoint import load_model, save_checkpoint
from svip.learning.fitting import fit_policy
from svip.learning.policy import BimanualPolicy, PolicyConfig, PolicyRunner
from svip.learning.policy_data import (
    PolicyDataset,
    PolicyEpisode,
    PolicyObservation,
    resample_cloud,
)

TINY = {
    "obs_history": 2,
    "horizon": 8,
    "execute": 4,
    "cloud_points": 16,
    "pointnet": [16, 32],
    "feature_dim": 32,
    "unet_channels": [16, 32],
    "step_dim": 16,
    "regression_hidden": 64,
    "diffusion": {"steps": 50, "schedule": "cosine", "clip_sample": 1.0, "prediction": "sample"},
    "sampling": {"method": "ddim", "steps": 8, "eta": 0.0},
}


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def box_cloud(centre: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    return centre + rng.uniform(-1, 1, (n, 3)) * np.array([0.06, 0.01, 0.01])


def synthetic_episode(length: int = 20, seed: int = 0) -> PolicyEpisode:
    """The arms follow a smooth joint path; the commands lead the positions by one step; the
    peg moves toward the socket."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0, 1, length + 1)[:, None]
    path = np.sin(np.pi * s * (1 + np.arange(14) / 7)) * 0.3 + np.linspace(-1, 1, 14) * 0.5
    proprio, actions = path[:-1], path[1:]
    peg = np.array([0.2, 0.5, 0.15]) + s[:-1] * np.array([-0.15, 0.0, 0.0])
    socket = np.array([-0.1, 0.5, 0.15])
    clouds = np.stack([np.stack([box_cloud(p, 24, rng), box_cloud(socket, 24, rng)]) for p in peg])
    return PolicyEpisode(proprio, actions, clouds)


def section(head: str, steps: int) -> dict:
    return {
        "model": {**TINY, "head": head},
        "train": {"full": {"steps": steps, "batch_size": 32, "lr": 3e-3, "warmup": 20}},
    }


def test_windows_shapes_and_padding() -> None:
    ep = synthetic_episode(10)
    data = PolicyDataset([ep], obs_history=2, horizon=8, points=16)
    assert len(data) == 10
    obs, actions = data.batch(torch.tensor([0, 9]), torch.Generator().manual_seed(0))
    assert obs.proprio.shape == (2, 2, 14) and obs.clouds.shape == (2, 2, 16, 3)
    assert actions.shape == (2, 8, 14)
    np.testing.assert_allclose(obs.proprio[0, 0], ep.proprio[0])  # the first step repeated
    np.testing.assert_allclose(actions[1, -1], ep.actions[-1])  # the last action repeated
    np.testing.assert_allclose(actions[0], ep.actions[:8])
    policy = BimanualPolicy(PolicyConfig.from_dict(TINY))
    policy.fit_normalization(data)
    assert policy.loss(obs, actions).shape == ()
    chunk = policy.predict_chunk(obs, torch.Generator().manual_seed(0))
    assert chunk.shape == (2, 8, 14)
    with pytest.raises(ValueError, match="proprio must be"):
        policy.predict_chunk(PolicyObservation(obs.proprio[:, :1], obs.clouds))
    with pytest.raises(ValueError, match="clouds must be"):
        policy.predict_chunk(PolicyObservation(obs.proprio, obs.clouds[:, :1]))
    with pytest.raises(ValueError, match="empty"):
        resample_cloud(np.full((4, 3), np.nan), 8, np.random.default_rng(0))


def test_proprio_noise_moves_a_windows_joints_by_one_shared_offset() -> None:
    ep = synthetic_episode(10)
    idx = torch.arange(10).repeat(50)
    clean = PolicyDataset([ep], obs_history=2, horizon=8, points=16)
    noisy = PolicyDataset([ep], obs_history=2, horizon=8, points=16, proprio_noise=0.01)
    (obs0, act0), (obs1, act1) = (
        d.batch(idx, torch.Generator().manual_seed(0)) for d in (clean, noisy)
    )
    offset = obs1.proprio - obs0.proprio
    # the motion between the history frames is kept
    assert torch.allclose(offset[:, 0], offset[:, 1], atol=1e-6)
    assert 0.008 < float(offset.std()) < 0.012  # about the std asked for
    assert torch.equal(act0, act1)  # the commands to learn are the recorded ones
    with pytest.raises(ValueError, match="proprio_noise must be >= 0"):
        PolicyDataset([ep], obs_history=2, horizon=8, points=16, proprio_noise=-1.0)
    with pytest.raises(ValueError, match=r"unknown keys \['jitter'\]"):
        fit_policy([ep], {**section("regression", 5), "augment": {"jitter": 1.0}})


def test_runner_executes_chunks_receding_horizon() -> None:
    policy = BimanualPolicy(PolicyConfig.from_dict({**TINY, "head": "regression"}))
    policy.fit_normalization(PolicyDataset([synthetic_episode(10)], 2, 8, 16))
    runner = PolicyRunner(policy, seed=0)
    ep = synthetic_episode(10)
    calls = []
    original = policy.predict_chunk

    def spy(obs, generator=None, sampling=None):
        calls.append(obs.proprio.clone())
        return original(obs, generator, sampling)

    policy.predict_chunk = spy  # count the chunk predictions (an instance attribute)
    actions = [runner.step(ep.proprio[t], list(ep.clouds[t])) for t in range(10)]
    assert len(calls) == 3  # at steps 0, 4 and 8 (execute = 4)
    torch.testing.assert_close(calls[0][0, 0], calls[0][0, 1])  # history filled at the start
    torch.testing.assert_close(calls[1][0], torch.from_numpy(ep.proprio[3:5]))  # steps 3, 4
    assert all(a.shape == (14,) for a in actions)
    runner.reset()
    assert runner.chunks == 0 and not runner.queue and not runner.history
    with pytest.raises(ValueError, match="2 object clouds"):
        runner.step(ep.proprio[0], [ep.clouds[0, 0]])
    with pytest.raises(ValueError, match="14 finite numbers"):
        runner.step(ep.proprio[0, :7], list(ep.clouds[0]))


@pytest.mark.parametrize(("head", "steps"), [("regression", 400), ("diffusion", 800)])
def test_tiny_policy_overfits_an_episode_and_the_runner_replays_it(
    head: str, steps: int, tmp_path
) -> None:
    torch.manual_seed(0)
    ep = synthetic_episode(20)
    fitted = fit_policy([ep], section(head, steps), progress=False)
    policy = fitted.model
    assert fitted.result.final_loss < 0.05 * fitted.result.losses[0]
    runner = PolicyRunner(policy, seed=3)
    replay = np.stack([runner.step(ep.proprio[t], list(ep.clouds[t])) for t in range(20)])
    span = ep.actions.max(0) - ep.actions.min(0)
    error = np.abs(replay - ep.actions).max(0) / span
    assert error.max() < 0.1, error
    # the checkpoint gives the same actions (same seed)
    path = save_checkpoint(tmp_path / f"{head}.pt", policy, {"command": "test", "seed": 0})
    loaded, manifest = load_model(path, kind="policy")
    assert manifest["kind"] == "policy" and loaded.config.head == head
    again = PolicyRunner(loaded, seed=3)
    replay2 = np.stack([again.step(ep.proprio[t], list(ep.clouds[t])) for t in range(20)])
    np.testing.assert_allclose(replay2, replay, atol=1e-6)
