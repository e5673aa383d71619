"""The end-to-end baselines (svip.baselines): the whole-episode dataset from recorded
demonstrations, Diffusion Policy and ACT learning a tiny batch, the ACT runner's chunking and
temporal ensembling, `svip train --baseline` (quick) and `svip eval --agent dp|act` through the
harness on the cell, and the missing-checkpoint error."""

from __future__ import annotations

import dataclasses
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import svip_main
from recorded_demos import record_demos, run_svip

from svip.bags import read_episode
from svip.baselines.act import ACTConfig, ACTPolicy
from svip.baselines.checkpoints import load_baseline
from svip.baselines.episodes import EpisodeDataError, WholeEpisodes, read_whole_episodes
from svip.baselines.runners import ACTRunner
from svip.baselines.settings import BaselineSettings
from svip.baselines.training import fit_baseline
from svip.learning.checkpoint import CheckpointError
from svip.learning.policy import BimanualPolicy
from svip.learning.policy_data import PolicyEpisode

OBJECTS = ["peg", "socket"]


def svip(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return run_svip(*args, timeout=timeout)


@pytest.fixture(scope="module")
def demos(tmp_path_factory) -> Path:
    return record_demos(tmp_path_factory.getbasetemp(), 2)


# -- the dataset ------------------------------------------------------------------------------
@pytest.mark.slow
def test_whole_episodes_are_aligned_with_the_recording(demos) -> None:
    whole = read_whole_episodes(demos, OBJECTS, 32, seed=0, start_step=1)
    assert len(whole) == 2 and whole.objects == tuple(OBJECTS)
    recordings = {name: read_episode(demos / name) for name in whole.names}
    for name, ep in zip(whole.names, whole.episodes, strict=True):
        rec = recordings[name]
        T = rec.num_steps
        assert ep.proprio.shape == (T - 1, 14) and ep.actions.shape == (T - 1, 14)
        assert ep.clouds.shape == (T - 1, 2, 32, 3)
        # step k of the data: the joints before command k+1, and that command
        np.testing.assert_allclose(ep.proprio, rec.qpos[:-1].astype(np.float32))
        np.testing.assert_allclose(ep.actions, rec.commands[1:].astype(np.float32))
        # the first clouds lie on the objects where they start (centroid within 3 cm in xy)
        for i, obj in enumerate(OBJECTS):
            centre = np.nanmean(rec.objects[obj][:5], axis=0)
            assert np.linalg.norm(ep.clouds[0, i].mean(0)[:2] - centre[:2]) < 0.03, obj
        # the whole episode: from the start pose through the insertion (reward 4)
        assert rec.reward.max() >= 4
    assert whole.steps == sum(rec.num_steps - 1 for rec in recordings.values())
    # reproducible and seeded, shown on the first episode alone (each read perceives every
    # recorded frame again, the test's cost): the same seed gives the same data and hash as the
    # whole read's first episode, another seed other clouds
    first = read_whole_episodes(demos, OBJECTS, 32, seed=0, limit=1)
    assert first.names == whole.names[:1]
    head = dataclasses.replace(whole, episodes=whole.episodes[:1], names=first.names,
                               seeds=whole.seeds[:1])  # fmt: skip
    np.testing.assert_array_equal(first.episodes[0].clouds, whole.episodes[0].clouds)
    assert first.data_hash() == head.data_hash()
    assert first.data_hash() != read_whole_episodes(demos, OBJECTS, 32, seed=1, limit=1).data_hash()


@pytest.mark.slow
def test_missing_failed_and_broken_episodes_are_clear_errors(demos, tmp_path) -> None:
    with pytest.raises(EpisodeDataError, match="svip demos"):
        read_whole_episodes(tmp_path / "nowhere", OBJECTS, 32)
    index = json.loads((demos / "index.json").read_text())
    first = index["episodes"][0]["file"]

    def folder(name: str, entries: list[dict], bags: dict[str, Path | None]) -> Path:
        out = tmp_path / name
        out.mkdir()
        for bag, source in bags.items():
            if source is None:
                (out / bag).mkdir()  # a folder that holds no bag
            else:
                (out / bag).symlink_to(source, target_is_directory=True)
        (out / "index.json").write_text(json.dumps({**index, "episodes": entries}))
        return out

    missing = folder("missing", index["episodes"][:1], {})
    with pytest.raises(EpisodeDataError, match=first):
        read_whole_episodes(missing, OBJECTS, 32)
    failed = folder("failed", [{**index["episodes"][0], "success": False}], {first: demos / first})
    with pytest.raises(EpisodeDataError, match=f"{first}: a failed demonstration"):
        read_whole_episodes(failed, OBJECTS, 32)
    broken = folder("broken", index["episodes"][:1], {first: None})
    with pytest.raises(EpisodeDataError, match=f"{first}: not a readable episode bag"):
        read_whole_episodes(broken, OBJECTS, 32)
    with pytest.raises(EpisodeDataError, match=r"no perceived|never seen|pole"):
        read_whole_episodes(demos, ["peg", "pole"], 32, limit=1)


# -- the models -------------------------------------------------------------------------------
def tiny_episodes(n: int = 2, steps: int = 24) -> WholeEpisodes:
    """Episodes whose actions follow the joints and the peg's position (learnable)."""
    rng = np.random.default_rng(0)
    eps = []
    for _ in range(n):
        t = np.linspace(0, 1, steps)[:, None]
        proprio = np.sin(3 * t + rng.normal(size=(1, 14))).astype(np.float32)
        actions = np.roll(proprio, -1, axis=0)
        clouds = rng.normal(scale=0.01, size=(steps, 2, 16, 3)) + np.array([[0.1, 0.5, 0.05]])
        eps.append(PolicyEpisode(proprio, actions, clouds.astype(np.float32)))
    return WholeEpisodes(tuple(eps), ("a", "b")[:n], tuple(range(n)), ("peg", "socket"), 1)


SMALL = {
    "dp": {"unet_channels": [16, 32], "pointnet": [16, 32], "feature_dim": 32, "cloud_points": 8},
    "act": {"d_model": 32, "heads": 2, "feedforward": 64, "chunk": 8, "pointnet": [16, 32],
            "cloud_points": 8, "latent_dim": 8, "dropout": 0.0, "execute": 4},
}  # fmt: skip


@pytest.mark.parametrize("name", ["dp", "act"])
def test_each_baseline_learns_a_tiny_batch(name) -> None:
    torch.set_num_threads(1)
    section = BaselineSettings.load().section(name)
    section["model"] = {**section["model"], **SMALL[name]}
    section["train"]["quick"] = {
        "steps": 100, "batch_size": 16, "lr": 2e-3, "weight_decay": 0.0, "ema_decay": 0.0,
        "warmup": 10, "seed": 0,
    }  # fmt: skip
    fitted = fit_baseline(name, tiny_episodes(), section, quick=True, progress=False)
    losses = fitted.result.losses
    assert np.mean(losses[-15:]) < 0.5 * np.mean(losses[:5]), (losses[:5], losses[-15:])
    assert isinstance(fitted.model, BimanualPolicy if name == "dp" else ACTPolicy)
    again = fit_baseline(name, tiny_episodes(), section, quick=True, progress=False)
    assert again.result.losses == losses  # seeded


def test_act_runner_executes_chunks_or_ensembles_them() -> None:
    torch.manual_seed(0)
    config = ACTConfig(d_model=32, heads=2, feedforward=64, chunk=6, execute=4, pointnet=(16,),
                       cloud_points=8, latent_dim=4, dropout=0.0, ensemble_k=0.5)  # fmt: skip
    model = ACTPolicy(config).eval()
    clouds = [np.random.default_rng(1).normal(size=(20, 3)) for _ in OBJECTS]
    chunked = ACTRunner(model, OBJECTS, seed=0, temporal_ensemble=False)
    for _ in range(9):
        a = chunked.step(np.zeros(14), clouds)
        assert a.shape == (14,) and np.all(np.isfinite(a))
    assert chunked.chunks == 3  # ceil(9 / 4)
    ensembled = ACTRunner(model, OBJECTS, seed=0, temporal_ensemble=True)
    proprio = [np.full(14, 0.1 * k) for k in range(8)]
    out = [ensembled.step(p, clouds) for p in proprio]
    assert ensembled.chunks == 8 and len(ensembled.live) == config.chunk
    # the ensemble of step 7: chunks of steps 2..7, oldest weighted most
    rerun = ACTRunner(model, OBJECTS, seed=0, temporal_ensemble=False)
    preds = []
    for p in proprio:
        rerun.queue.clear()
        preds.append(rerun._chunk(np.asarray(p, dtype=np.float32), clouds))
    t = 7
    ages = [(t0, preds[t0][t - t0]) for t0 in range(t - config.chunk + 1, t + 1)]
    w = np.exp(-0.5 * np.arange(len(ages)))
    expected = sum(wi * a for wi, (_, a) in zip(w, ages, strict=True)) / w.sum()
    np.testing.assert_allclose(out[t], expected, rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="no cloud"):
        ACTRunner(model, OBJECTS).step(np.zeros(14), [clouds[0], np.zeros((0, 3))])


# -- the commands -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def trained(demos, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("baselines")
    done = svip("train", "--baseline", "dp,act", "--quick", "--demos", str(demos),
                "--out", str(out))  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    assert "dp: loss" in done.stdout and "act: loss" in done.stdout
    return out


@pytest.mark.slow
def test_quick_training_writes_small_checkpoints_with_manifests(trained, demos) -> None:
    for name in ("dp", "act"):
        folder = trained / name
        manifest = json.loads((folder / "manifest.json").read_text())
        assert manifest["command"].startswith("svip train --baseline dp,act --quick")
        assert manifest["baseline"] == name and manifest["seed"] == 0 and manifest["quick"]
        assert manifest["demos"] == str(demos) and len(manifest["episodes"]) == 2
        assert len(manifest["data_hash"]) == 16 and manifest["checkpoint"] == f"{name}.pt"
        assert (folder / f"{name}.pt").stat().st_size < 10e6
        assert (folder / f"{name}_loss.png").stat().st_size > 1000
        model, saved = load_baseline(folder, name)
        assert saved["data_hash"] == manifest["data_hash"]
        assert isinstance(model, BimanualPolicy if name == "dp" else ACTPolicy)
    with pytest.raises(CheckpointError, match="svip train --baseline dp"):
        load_baseline(trained / "act", "dp")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["dp", "act"])
def test_eval_runs_a_baseline_through_the_harness(trained, tmp_path, name) -> None:
    out = tmp_path / f"{name}.json"
    done = svip("eval", "--agent", name, "--setup", "id", "--trials", "2", "--episode-limit",
                "0.6", "--baselines", str(trained), "--json", str(out))  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    result = json.loads(out.read_text())
    for key in ("agent", "setup", "trials", "success_rate", "mean_sequence_length",
                "mean_planning_time_s", "records", "agent_info"):  # fmt: skip
        assert key in result, key
    assert result["agent"] == {"dp": "DP", "act": "ACT"}[name] and result["setup"] == "id"
    assert [r["seed"] for r in result["records"]] == [0, 1]  # SViP's seeds
    assert all("in 30 steps" in r["message"] for r in result["records"])  # none reaches reward 4
    assert all(r["control_steps"] == 31 and not r["success"] for r in result["records"])
    assert all("episode limit of 0.6 s" in r["message"] for r in result["records"])
    assert result["agent_info"]["episode_limit_s"] == result["episode_limit_s"] == 0.6
    assert result["perception"] == "realistic"  # the default profile, as SViP's
    assert f"| {result['agent']} | id | 2 |" in done.stdout
    assert out.with_suffix(".md").read_text().startswith("| agent |")


def test_missing_checkpoint_names_the_training_command(tmp_path) -> None:
    done = svip_main("eval", "--agent", "act", "--setup", "id", "--trials", "1",
                     "--baselines", str(tmp_path / "none"))  # fmt: skip
    assert done.returncode == 2
    assert "svip train --baseline act" in done.stdout + done.stderr


def _eval_parser():
    import argparse

    from svip.commands.eval_skill import add_arguments

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return parser


def test_eval_defaults_to_svip() -> None:
    parser = _eval_parser()
    assert parser.parse_args(["--setup", "id"]).agent == "svip"
    assert parser.parse_args(["--setup", "id", "--agent", "dp"]).agent == "dp"
    with pytest.raises(SystemExit):
        parser.parse_args(["--setup", "id", "--agent", "bc"])


def test_eval_perception_defaults_to_realistic() -> None:
    parser = _eval_parser()
    assert parser.parse_args(["--setup", "id"]).perception == "realistic"
    assert parser.parse_args(["--setup", "id", "--perception", "ideal"]).perception == "ideal"
    with pytest.raises(SystemExit):
        parser.parse_args(["--setup", "id", "--perception", "perfect"])
