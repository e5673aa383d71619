"""svip train --quick on freshly recorded demonstrations, the learned SkillModels over its
checkpoints, and svip eval --skill insert on the cell (real MuJoCo, real perception)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from recorded_demos import record_demos, segmented_skills, svip_ok

from svip.learning.checkpoint import load_model, manifest_path
from svip.learning.skill_models import LearnedSkillModels
from svip.scene_graph.dataset import SkillDataset

pytestmark = pytest.mark.slow

PART_KINDS = {
    "q_generator": "q_generator",
    "tau_socket": "tau_generator",
    "tau_peg": "tau_generator",
    "validator": "validator",
    "policy": "policy",
}


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> dict[str, Path]:
    # the session's demonstrations and their segmentation (shared with the planner's tests;
    # `svip segment` itself is tested by test_segment_cli), read here, never written
    demos = record_demos(tmp_path_factory.getbasetemp(), 2)
    skills = segmented_skills(tmp_path_factory.getbasetemp(), 2)
    models = tmp_path_factory.mktemp("train") / "models"
    done = svip_ok(
        "train", "--quick", "--max-steps", "40", "--demos", str(demos), "--skills", str(skills),
        "--out", str(models),
    )  # fmt: skip
    return {"demos": demos, "skills": skills, "models": models, "stdout": done.stdout}


def test_quick_training_writes_loadable_checkpoints_with_manifests(trained) -> None:
    models = trained["models"]
    manifest = json.loads((models / "manifest.json").read_text())
    for key in ("command", "seed", "data_hash", "metrics", "torch_version", "parts"):
        assert key in manifest, key
    assert manifest["command"].startswith("svip train --quick")
    assert set(manifest["parts"]) == set(PART_KINDS)
    for name, kind in PART_KINDS.items():
        path = models / manifest["parts"][name]["checkpoint"]
        _model, part_manifest = load_model(path, kind)
        assert part_manifest["data_hash"] == manifest["parts"][name]["data_hash"]
        assert json.loads(manifest_path(path).read_text())["kind"] == kind
        assert (models / f"{name}_loss.png").stat().st_size > 1000
        assert np.isfinite(part_manifest["metrics"]["final_loss"])
    held_out = manifest["metrics"]["validator"]["held_out"]
    for key in ("mae", "precision_unsafe", "recall_unsafe"):
        assert 0.0 <= held_out[key] <= 1.0, key
    assert "precision" in trained["stdout"] and "recall" in trained["stdout"]
    for obj in ("socket", "peg"):  # 2 demonstrations: none held out, the training picks scored
        grasp = manifest["metrics"][f"tau_{obj}"]["grasp"]
        assert set(grasp) == {"train"}
        assert grasp["train"]["examples"] == 2 and grasp["train"]["samples"] == 4
        assert 0 <= grasp["train"]["rotation_deg_median"] <= 180
        assert grasp["train"]["position_mm_mean"] >= 0
    assert "grasps (2 picks x 2 samples, symmetry-aware, yaw modulo 360/2 deg)" in trained["stdout"]


def test_learned_skill_models_answer_the_planner_interface(trained) -> None:
    models = LearnedSkillModels.load(trained["models"])
    dataset = SkillDataset.read(trained["skills"])
    for obj in ("socket", "peg"):
        assert models.has_tau(obj)
        cloud = next(p.cloud for p in dataset.picks if p.obj == obj)
        tau = models.sample_tau(obj, cloud, 3, seed=1)
        assert tau.shape == (3, 16, 4, 4)
        rot = tau[..., :3, :3]
        assert np.allclose(np.linalg.det(rot), 1.0)
        assert np.allclose(rot @ np.swapaxes(rot, -1, -2), np.eye(3), atol=1e-9)
        assert np.allclose(tau[..., 3, :], [0, 0, 0, 1])
        assert np.array_equal(tau, models.sample_tau(obj, cloud, 3, seed=1))
    assert not models.has_tau("pole")
    q = models.sample_q("insert", 4, seed=2)
    assert q.shape == (4, 24) and np.all(np.isfinite(q))
    assert np.array_equal(q, models.sample_q("insert", 4, seed=2))
    d = models.biop_distance("insert", q[:, :12], np.array([0.0, 0.5, 0.1]),
                             np.array([0.0, 1.0, 0.02, 0.1, 0.0]))  # fmt: skip
    assert d.shape == (4,) and np.all(d >= 0)
    with pytest.raises(ValueError, match="unknown skill"):
        models.sample_q("stack", 1, 0)
    with pytest.raises(ValueError, match="12"):
        models.biop_distance("insert", np.zeros((2, 14)), np.zeros(3), np.zeros(5))
    runner = models.policy("insert")
    assert runner.objects == ("peg", "socket")
    clouds = [next(p.cloud for p in dataset.picks if p.obj == o) for o in runner.objects]
    action = runner.step(np.zeros(14), clouds)
    assert action.shape == (14,) and np.all(np.isfinite(action))
    # a hidden object keeps its last cloud; one never seen is an error
    assert runner.step(np.zeros(14), [clouds[0], np.zeros((0, 3))]).shape == (14,)
    runner.reset(0)
    with pytest.raises(ValueError, match="no cloud"):
        runner.step(np.zeros(14), [clouds[0], np.zeros((0, 3))])


def test_eval_skill_writes_the_trials(trained, tmp_path) -> None:
    out = tmp_path / "eval.json"
    done = svip_ok(
        "eval", "--skill", "insert", "--trials", "2", "--timeout", "0.5",
        "--models", str(trained["models"]), "--skills", str(trained["skills"]),
        "--json", str(out),
    )  # fmt: skip
    result = json.loads(out.read_text())
    assert result["trials"] == 2 and len(result["records"]) == 2
    assert 0.0 <= result["success_rate"] <= 1.0
    assert result["start_step"] == 139
    assert [r["seed"] for r in result["records"]] == [1000, 1001]
    for r in result["records"]:
        assert r["policy_steps"] == 25 or r["success"]
    assert "successes" in done.stdout
