"""The handoff, a second learned skill, from freshly recorded handoff demonstrations (real
MuJoCo, real perception): its validator's trajectories carry the cube on the arm skill.yaml
says holds it, `svip train --skill handoff --quick` trains every part (q, tau_cube, validator,
policy), and `svip eval --skill handoff` runs its policy in the handoff's cell."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from recorded_demos import record_handoff_demos, segmented_handoff, svip_ok

from svip.learning.checkpoint import load_model
from svip.learning.skill_data import read_skill_episodes, skill_samples, skill_trajectories
from svip.scene_graph.dataset import SkillDataset
from svip.skills.registry import find_skills

pytestmark = pytest.mark.slow

PART_KINDS = {
    "q_generator": "q_generator",
    "tau_cube": "tau_generator",
    "validator": "validator",
    "policy": "policy",
}


@pytest.fixture(scope="module")
def handoff_data(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.getbasetemp()
    return {"demos": record_handoff_demos(base, 2), "skills": segmented_handoff(base, 2)}


@pytest.fixture(scope="module")
def trained(handoff_data, tmp_path_factory) -> dict:
    models = tmp_path_factory.mktemp("train-handoff") / "models"
    done = svip_ok(
        "train", "--skill", "handoff", "--quick", "--max-steps", "40",
        "--demos", str(handoff_data["demos"]), "--skills", str(handoff_data["skills"]),
        "--out", str(models),
    )  # fmt: skip
    return {**handoff_data, "models": models, "stdout": done.stdout}


def test_the_validators_trajectories_hold_the_cube_on_the_skills_holder(handoff_data) -> None:
    """Two arms and one object: the cube rides on the right gripper (skill.yaml holders, the
    G_pre grasp), the left holds nothing at the start."""
    dataset = SkillDataset.read(handoff_data["skills"])
    samples = skill_samples(dataset, "handoff")
    assert samples[0].arms == ("left", "right") and samples[0].objects == ("cube",)
    episodes = read_skill_episodes(handoff_data["demos"], samples)
    holders = find_skills().get("handoff").holders
    assert dict(holders) == {"cube": "right"}
    trajectories = skill_trajectories(samples, episodes, holders)
    assert len(trajectories) == len(samples) == 2
    for t, b, e in zip(trajectories, samples, episodes, strict=True):
        assert [h.arm for h in t.held] == ["right"]
        assert t.held[0].shape.kind == "box"
        assert len(t.q) == e.num_steps - b.t_mid[0]
    with pytest.raises(ValueError, match=r"objects \['cube'\] have no arm in the skill's holders"):
        skill_trajectories(samples, episodes, {"peg": "right"})


def test_an_unknown_skill_is_named_with_the_known_ones(capsys) -> None:
    """The command's own main, in this process (two interpreters started for an argument
    check cost seconds of imports each)."""
    from svip.cli import main

    assert main(["train", "--skill", "stack", "--quick"]) == 2
    err = capsys.readouterr().err
    assert "unknown skill 'stack'" in err
    assert "handoff" in err and "insert" in err
    with pytest.raises(SystemExit) as exited:
        main(["train", "--help"])
    assert exited.value.code == 0
    assert "--skill NAME" in capsys.readouterr().out


def test_quick_training_of_the_handoff_writes_every_part(trained) -> None:
    models = trained["models"]
    manifest = json.loads((models / "manifest.json").read_text())
    assert manifest["skill"] == "handoff"
    assert manifest["command"].startswith("svip train --skill handoff --quick")
    assert set(manifest["parts"]) == set(PART_KINDS)
    for name, kind in PART_KINDS.items():
        _, part = load_model(models / manifest["parts"][name]["checkpoint"], kind)
        assert part["skill"] == "handoff" and part["seed"] == 0
        assert part["data_hash"] == manifest["parts"][name]["data_hash"]
    grasp = manifest["metrics"]["tau_cube"]["grasp"]["train"]
    assert grasp["yaw_symmetry"] == 4  # the cube's quarter turns (objects.yaml)
    assert "yaw modulo 360/4 deg" in trained["stdout"]
    assert manifest["metrics"]["policy"]["objects"] == ["cube"]
    assert manifest["metrics"]["validator"]["demonstrations"] == 2
    assert "skill 'handoff'" in trained["stdout"]


def test_eval_runs_the_handoff_policy_in_the_handoff_cell(trained, tmp_path) -> None:
    out = tmp_path / "eval.json"
    done = svip_ok(
        "eval", "--skill", "handoff", "--trials", "1", "--timeout", "0.5",
        "--models", str(trained["models"]), "--skills", str(trained["skills"]),
        "--json", str(out),
    )  # fmt: skip
    result = json.loads(out.read_text())
    assert result["task"] == "handoff" and result["objects"] == ["cube"]
    assert result["trials"] == 1 and 0.0 <= result["success_rate"] <= 1.0
    (record,) = result["records"]
    # G_pre (T_pre's start, step 139 in the recorded handoffs): the right gripper closing on
    # the cube on the table; the left has not touched it (reward 3 and 4 need that)
    assert result["start_step"] == 139
    assert record["g_pre_reward"] < 3
    # it ran to the 0.5 s deadline (25 steps at 50 Hz; a step or two held until perception
    # first saw the cube in the closing gripper) unless it succeeded before
    assert 20 <= record["policy_steps"] <= 25 or record["success"]
    assert "handoff: " in done.stdout and "successes" in done.stdout
