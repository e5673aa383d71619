"""`svip eval --ablate validator`: SafeBiOp always holds, so on an unsafe seed whose pole stands
in the insertion's way the plan leaves the pole where it is; with the shipped validator the
plan moves it first. Planned from the perceived scene with the shipped learned models."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from svip.cell.bridge import CellBridge
from svip.execution.cell import InProcessCell
from svip.learning.skill_models import LearnedSkillModels
from svip.planning.ablation import WithoutValidator, ablate, parse_ablations
from svip.planning.tamp import SViPPlanner
from svip.skills.registry import find_skills

# a dev seed whose pole stands where the insertion's sweep runs (FCL: touching) but clear of
# the parts its start holds: since the start keeps what the arms hold clear (e124d5d), the
# starts of dev seeds 1000-1007 hold the socket or peg against the pole, which moves it with
# or without the validator
UNSAFE_SEED = 1008


@pytest.fixture(scope="module")
def learned() -> LearnedSkillModels:
    torch.set_num_threads(1)
    return LearnedSkillModels.load(find_skills().get("insert").models_dir)


def pole_picks(models, seed: int) -> list[str]:
    bridge = CellBridge("unsafe", seed, on_limit="clip")
    try:
        scene, _ = InProcessCell(bridge).observe()
    finally:
        bridge.close()
    result = SViPPlanner.from_config(models, find_skills()).plan(scene, seed=seed, time_limit=60)
    assert result.solved, result.reason
    steps = result.plan.steps
    assert steps[-1].action == "insert"
    return [s.label for s in steps if s.action == "pick" and s.arguments["?o"] == "pole"]


def test_the_validator_moves_the_pole_and_its_ablation_does_not(learned) -> None:
    assert pole_picks(learned, UNSAFE_SEED)  # SafeBiOp failed at the pole's pose
    assert not pole_picks(ablate(learned, ["validator"]), UNSAFE_SEED)


def test_without_validator_every_start_is_safe_and_the_rest_is_the_models(learned) -> None:
    without = WithoutValidator(learned)
    q = learned.sample_q("insert", 3, seed=0)[:, :12]
    pole = np.array([0.0, 0.5, 0.15]), np.array([0.0, 1.0, 0.0225, 0.155, 0.0])
    assert np.isinf(without.biop_distance("insert", q, *pole)).all()
    assert np.all(learned.biop_distance("insert", q, *pole) < np.inf)
    np.testing.assert_allclose(
        without.sample_q("insert", 3, seed=0), learned.sample_q("insert", 3, seed=0)
    )
    assert parse_ablations(["validator", "validator"]) == ("validator",)
    assert ablate(learned, []) is learned
    with pytest.raises(ValueError, match="unknown"):
        parse_ablations(["policy"])
